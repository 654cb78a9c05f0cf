//! `pccn-bench layer`: one continuous convolution, forward and backward, on a random cloud
//! shaped like the PyTorch reference's (points uniform in a 10 m cube, normal features).

use std::path::PathBuf;
use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use serde_json::json;

use super::conv_path::ConvPath;
use super::kernel_choice::run_with_kernel;
use super::layer_case::{LayerCase, bench_layer, check_layer_options, draw_layer_case};
use super::layer_dump::dump_layer_evaluation;
use super::{median_ms, peak_rss_mb, round2, round4};
use crate::device::DeviceChoice;
use crate::error::Result;
use crate::nn::{ContinuousConv, HostKernel, KernelActivation, KernelForm, conv_flops, fused_conv_flops};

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

/// Times forward and backward (`mean(h^2)`, as the reference) and reports peak memory; with
/// `dump`, writes one more evaluation's record.
///
/// # Errors
/// Options that cannot run as asked (see `--kernel`), a failed search or a failed write.
pub fn run_layer_bench(opts: &LayerBench) -> Result<serde_json::Value> {
    check_layer_options(opts)?;
    let layers = [(opts.channels, opts.kernel_hidden, opts.activation == KernelActivation::Tanh)];
    let kernel = if opts.path == ConvPath::Fused { opts.kernel } else { HostKernel::Auto };
    run_with_kernel(kernel, opts.device, &layers, || {
        let device = opts.device.try_autodiff_device()?;
        device.seed(opts.seed);
        let case = draw_layer_case(opts, &device)?;
        let layer = bench_layer(opts, &device);
        let line = time_layer(opts, &case, &layer);
        if let Some(dir) = &opts.dump {
            dump_layer_evaluation(dir, &layer, &case, opts)?;
        }
        Ok(line)
    })
}

/// The timed repetitions and the JSON line.
fn time_layer(opts: &LayerBench, case: &LayerCase, layer: &ContinuousConv) -> serde_json::Value {
    let (n, m, c) = (case.n(), case.m(), opts.channels);
    let device = case.support_tensor.device();
    let (mut forward, mut backward) = (vec![], vec![]);
    for rep in 0..=opts.reps {
        if rep == 1 {
            crate::profile::reset_phases();
        }
        let input = Tensor::<2>::from_data(TensorData::new(case.features.clone(), [n, c]), &device).require_grad();
        device.sync().ok();
        let t0 = Instant::now();
        let output = opts.path.forward(layer, input.clone(), case.support_tensor.clone(), case.query_tensor.clone(), &case.neighbors);
        // Reading a value back is the one wait that every backend honours (lazy ones included).
        let _ = output.clone().slice([0..1, 0..1]).into_data();
        device.sync().ok();
        let t1 = Instant::now();
        let grads = output.square().mean().backward();
        let grad = input.grad(&grads).expect("the input requires a gradient");
        let _ = grad.into_data();
        device.sync().ok();
        let t2 = Instant::now();
        if rep > 0 {
            forward.push((t1 - t0).as_secs_f64() * 1e3);
            backward.push((t2 - t1).as_secs_f64() * 1e3);
        }
    }
    let (forward_ms, backward_ms) = (median_ms(forward), median_ms(backward));
    let k = case.neighborhood.k;
    // The layer's forward operations as defined (eq. 3-4), and as the fused path executes them.
    let gflop = conv_flops(layer, m, n, k) as f64 / 1e9;
    let fused_gflop = fused_conv_flops(layer, m, n, k) as f64 / 1e9;
    json!({
        "phases_per_rep": crate::profile::phase_totals_json_per(opts.reps.max(1) as f64),
        "bench": "layer",
        "impl": "pccn",
        "path": opts.path.name(),
        "path_taken": path_taken(opts.path, layer, &device),
        "device": opts.device.to_string(),
        "points": n,
        "queries": m,
        "neighbors": k,
        "window": if opts.radius.is_some() { "radius" } else { "knn" },
        "channels": c,
        "kernel_hidden": opts.kernel_hidden,
        "threads": rayon::current_num_threads(),
        "morton_order": opts.reorder,
        "knn_ms": round2(case.knn_ms),
        "forward_ms": round2(forward_ms),
        "backward_ms": round2(backward_ms),
        "total_ms": round2(forward_ms + backward_ms),
        "forward_gflop": round4(gflop),
        "forward_gflop_executed": round4(fused_gflop),
        "forward_gflop_per_s": round2(gflop / (forward_ms / 1e3)),
        "peak_rss_mb": peak_rss_mb().map(round2),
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
