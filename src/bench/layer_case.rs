//! The case `pccn-bench layer` runs: clouds, query points, neighbours and a layer, drawn from a
//! seed, with the options that reach what the fast paths special-case (padded slots, queries
//! apart from the support points, per-slot or per-row weights, the full form, `1/|S|`).

use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};

use std::path::PathBuf;

use super::conv_path::ConvPath;
use crate::device::DeviceChoice;
use crate::error::{PccnError, Result};
use crate::geometry::{CloudBatch, NeighborWindow, Neighborhood, permute_rows, search_neighbors, spatial_order};
use crate::nn::{ContinuousConv, ContinuousConvConfig, HostKernel, KernelActivation, KernelForm, NeighborTensors};
use crate::rng::SplitMix64;

/// Side of the cube the points are drawn in (metres), as the PyTorch reference's.
const CUBE: f32 = 10.0;

/// Options of one layer measurement.
#[derive(Clone, Debug)]
pub struct LayerBench {
    /// Points of the (first) cloud.
    pub points: usize,
    /// K nearest neighbours per query point, or the most kept within `radius`.
    pub neighbors: usize,
    /// Input and output features.
    pub channels: usize,
    /// Hidden width of the kernel MLP.
    pub kernel_hidden: usize,
    /// Hidden layers of the kernel MLP (the fused path runs one; more take the reference ops).
    pub kernel_layers: usize,
    /// The kernel MLP's non-linearity.
    pub activation: KernelActivation,
    /// Separable (fused) or full form (always the reference ops).
    pub form: KernelForm,
    /// Divide by the number of real neighbours (`1/|S_i|`).
    pub normalize: bool,
    /// A learned output bias.
    pub bias: bool,
    /// Support points within this radius (at most `neighbors` of them; padded slots where fewer)
    /// instead of the K nearest.
    pub radius: Option<f32>,
    /// Query points per cloud drawn apart from the support points (`None`: the support points).
    pub queries: Option<usize>,
    /// Points of a second cloud batched beside the first (0: none); with fewer points than
    /// `neighbors` its KNN rows are padded.
    pub second_cloud: usize,
    /// Keep a mask on every slot even when all are real, so the fused kernel gets one weight
    /// per slot instead of one per row.
    pub slot_weights: bool,
    /// Timed repetitions (after one warm-up).
    pub reps: usize,
    /// Seed of the cloud, the features and the weights.
    pub seed: u64,
    /// Where to run.
    pub device: DeviceChoice,
    /// Fused kernel or reference.
    pub path: ConvPath,
    /// The host kernel of the fused path.
    pub kernel: HostKernel,
    /// Write a self-describing record of one evaluation here.
    pub dump: Option<PathBuf>,
    /// Sort the cloud into Morton order before the search (timed with it), so that the rows of
    /// one point's neighbours lie close in memory.
    pub reorder: bool,
}

impl Default for LayerBench {
    /// `pccn-bench layer`'s defaults: the PyTorch reference's layer (16,384 points, K = 32, 32
    /// channels, 32 hidden kernel units, no `1/|S|`, no bias) on flex, fused, automatic kernel.
    fn default() -> Self {
        LayerBench {
            points: 16384,
            neighbors: 32,
            channels: 32,
            kernel_hidden: 32,
            kernel_layers: 1,
            activation: KernelActivation::Relu,
            form: KernelForm::Separable,
            normalize: false,
            bias: false,
            radius: None,
            queries: None,
            second_cloud: 0,
            slot_weights: false,
            reps: 5,
            seed: 0,
            device: DeviceChoice::FLEX,
            path: ConvPath::Fused,
            kernel: HostKernel::Auto,
            dump: None,
            reorder: false,
        }
    }
}

/// One drawn case, on the host and uploaded.
pub(crate) struct LayerCase {
    /// Support positions `[n, 3]`, every cloud's rows in turn.
    pub support: Vec<f32>,
    /// Query positions `[m, 3]` (the support positions unless `--queries`).
    pub queries: Vec<f32>,
    /// Input features `[n, f]`.
    pub features: Vec<f32>,
    /// Where each cloud's support rows start (`clouds + 1` entries).
    pub support_offsets: Vec<usize>,
    /// Where each cloud's query rows start.
    pub query_offsets: Vec<usize>,
    /// The neighbour table on the host.
    pub neighborhood: Neighborhood,
    /// The same, uploaded (with a mask on every slot when `--slot-weights`).
    pub neighbors: NeighborTensors,
    /// Support and query positions, uploaded.
    pub support_tensor: Tensor<2>,
    /// `[m, 3]`.
    pub query_tensor: Tensor<2>,
    /// Milliseconds spent ordering and searching.
    pub knn_ms: f64,
}

impl LayerCase {
    /// Support points `n`.
    pub fn n(&self) -> usize {
        self.support_offsets.last().copied().unwrap_or(0)
    }

    /// Query points `m`.
    pub fn m(&self) -> usize {
        self.query_offsets.last().copied().unwrap_or(0)
    }
}

/// The inputs of a layer run: `[n, 3]` positions and `[n, c]` features.
pub(crate) fn synthetic_cloud(points: usize, channels: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = SplitMix64::new(seed);
    let coords = rng.uniform_vec(points * 3, 0.0, CUBE);
    let features = rng.normal_vec(points * channels);
    (coords, features)
}

/// A cloud's `[n, 3]` positions and `[n, c]` features, both rows sorted into the positions'
/// Morton order (so that the rows of one point's neighbours lie close in memory).
pub(crate) fn morton_ordered(coords: Vec<f32>, features: Vec<f32>, c: usize) -> (Vec<f32>, Vec<f32>) {
    let order = spatial_order(&coords, 3);
    (permute_rows(&coords, 3, &order), permute_rows(&features, c, &order))
}

/// The layer of `opts`: `f = o = channels`, one hidden kernel layer of `kernel_hidden` units (or
/// `kernel_layers` of them), no normalisation and no output bias unless asked for (as the
/// PyTorch reference). Its parameters are drawn from `opts.seed` on the host, not from the
/// device's generator, so that every backend and path gets the same layer (and tests running
/// at once cannot draw from each other's generator): each `[in, out]` weight and its bias
/// uniform in `±1/sqrt(in)` (burn's and PyTorch's default bound), the output bias in `±0.5`.
pub(crate) fn bench_layer(opts: &LayerBench, device: &Device) -> ContinuousConv {
    let mut layer = ContinuousConvConfig::new(opts.channels, opts.channels)
        .with_kernel_hidden(vec![opts.kernel_hidden; opts.kernel_layers])
        .with_kernel_activation(opts.activation)
        .with_form(opts.form)
        .with_normalize(opts.normalize)
        .with_bias(opts.bias)
        .init(device);
    let mut rng = SplitMix64::new(opts.seed ^ 0x7061_7261_6d73);
    let matrix = |rng: &mut SplitMix64, linear: &mut Linear| {
        let [fan_in, out] = linear.weight.dims();
        let bound = 1.0 / (fan_in as f32).sqrt();
        linear.weight =
            Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(fan_in * out, -bound, bound), [fan_in, out]), device));
        if let Some(bias) = linear.bias.as_mut() {
            *bias = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(out, -bound, bound), [out]), device));
        }
    };
    for linear in layer.kernel.layers.iter_mut().chain(layer.weight.as_mut()) {
        matrix(&mut rng, linear);
    }
    if let Some(bias) = layer.bias.as_mut() {
        let o = opts.channels;
        *bias = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(o, -0.5, 0.5), [o]), device));
    }
    layer
}

/// Refuses option combinations that cannot run as asked, before anything is drawn.
pub(crate) fn check_layer_options(opts: &LayerBench) -> Result<()> {
    let bad = |message: String| Err(PccnError::Unsupported(message));
    if opts.points == 0 || opts.neighbors == 0 || opts.channels == 0 || opts.kernel_hidden == 0 || opts.kernel_layers == 0 {
        return bad("--points, --neighbors, --channels, --kernel-hidden and --kernel-layers must be at least 1".into());
    }
    if opts.radius.is_some_and(|r| !(r > 0.0 && r.is_finite())) {
        return bad(format!("--radius must be a positive number of metres, got {}", opts.radius.unwrap_or_default()));
    }
    if opts.queries == Some(0) {
        return bad("--queries must be at least 1".into());
    }
    if opts.kernel == HostKernel::Auto {
        return Ok(());
    }
    if !opts.device.backend.is_host() {
        return bad(format!(
            "--kernel {} names a host kernel; on {} the fused convolution runs the CubeCL kernels (leave --kernel auto)",
            opts.kernel, opts.device
        ));
    }
    if opts.path != ConvPath::Fused {
        return bad(format!("--kernel {} applies to the fused path (--path fused), not to --path {}", opts.kernel, opts.path.name()));
    }
    if opts.form == KernelForm::Full || opts.kernel_layers != 1 {
        return bad(format!(
            "--kernel {}: only the separable form with one hidden kernel layer is fused; this layer runs the reference ops",
            opts.kernel
        ));
    }
    opts.kernel.check_fits(opts.channels, opts.kernel_hidden, opts.activation == KernelActivation::Tanh).map_err(PccnError::Unsupported)
}

/// Draws the clouds (the first of `points`, a second of `second_cloud` beside it), the queries,
/// and searches the neighbours; uploads to `device`.
pub(crate) fn draw_layer_case(opts: &LayerBench, device: &Device) -> Result<LayerCase> {
    let c = opts.channels;
    let sizes: Vec<usize> = std::iter::once(opts.points).chain((opts.second_cloud > 0).then_some(opts.second_cloud)).collect();
    let mut queries_rng = SplitMix64::new(opts.seed ^ 0x5175_6572_6965_7321);
    let started = std::time::Instant::now();
    let (mut support, mut features, mut queries) = (Vec::new(), Vec::new(), Vec::new());
    let (mut support_offsets, mut query_offsets) = (vec![0], vec![0]);
    for (cloud, &size) in sizes.iter().enumerate() {
        // The second cloud is drawn from its own seed and moved beside the first.
        let (mut coords, cloud_features) = synthetic_cloud(size, c, opts.seed + cloud as u64);
        let (coords_sorted, cloud_features) =
            if opts.reorder { morton_ordered(coords, cloud_features, c) } else { (coords, cloud_features) };
        coords = coords_sorted;
        let shift = 2.0 * CUBE * cloud as f32;
        coords.iter_mut().step_by(3).for_each(|x| *x += shift);
        let mut cloud_queries = match opts.queries {
            Some(q) => queries_rng.uniform_vec(q * 3, 0.0, CUBE),
            None => coords.clone(),
        };
        if opts.queries.is_some() {
            cloud_queries.iter_mut().step_by(3).for_each(|x| *x += shift);
        }
        support.extend_from_slice(&coords);
        features.extend_from_slice(&cloud_features);
        queries.extend_from_slice(&cloud_queries);
        support_offsets.push(support.len() / 3);
        query_offsets.push(queries.len() / 3);
    }
    let window = match opts.radius {
        Some(radius) => NeighborWindow::Radius { radius, max_neighbors: opts.neighbors },
        None => NeighborWindow::Knn { k: opts.neighbors },
    };
    let support_batch = CloudBatch { coords: support.clone(), dim: 3, offsets: support_offsets.clone() };
    let query_batch = CloudBatch { coords: queries.clone(), dim: 3, offsets: query_offsets.clone() };
    let neighborhood = search_neighbors(&support_batch, &query_batch, window)?;
    let knn_ms = started.elapsed().as_secs_f64() * 1e3;

    let neighbors = NeighborTensors::new(&neighborhood, device);
    let neighbors = if opts.slot_weights { neighbors.with_slot_mask() } else { neighbors };
    let (n, m) = (support.len() / 3, queries.len() / 3);
    let support_tensor = Tensor::<2>::from_data(TensorData::new(support.clone(), [n, 3]), device);
    let query_tensor = Tensor::<2>::from_data(TensorData::new(queries.clone(), [m, 3]), device);
    Ok(LayerCase {
        support,
        queries,
        features,
        support_offsets,
        query_offsets,
        neighborhood,
        neighbors,
        support_tensor,
        query_tensor,
        knn_ms,
    })
}

/// The path that actually runs: `--path fused` takes the reference ops for a layer that does not
/// fuse (the full form, more than one hidden kernel layer).
pub(crate) fn path_taken(path: ConvPath, layer: &ContinuousConv, device: &burn::tensor::Device) -> &'static str {
    match path {
        ConvPath::Fused if layer.fuses_on(device) => "fused",
        _ => "reference",
    }
}
