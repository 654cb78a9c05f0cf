//! `pccn-bench layer`: one continuous convolution, forward and backward, on a random cloud
//! shaped like the PyTorch reference's (points uniform in a 10 m cube, normal features).

use std::path::PathBuf;
use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use serde_json::json;

use super::conv_path::ConvPath;
use super::layer_dump::dump_layer_evaluation;
use super::{median_ms, peak_rss_mb, round2, round4};
use crate::device::DeviceChoice;
use crate::error::Result;
use crate::geometry::{CloudBatch, NeighborWindow, permute_rows, search_neighbors, spatial_order};
use crate::nn::{ContinuousConv, ContinuousConvConfig, NeighborTensors, conv_flops, fused_conv_flops};
use crate::rng::SplitMix64;

/// Options of one layer measurement.
#[derive(Clone, Debug)]
pub struct LayerBench {
    /// Points (support and output points are the same set).
    pub points: usize,
    /// K nearest neighbours per point.
    pub neighbors: usize,
    /// Input and output features.
    pub channels: usize,
    /// Hidden width of the kernel MLP (one hidden layer, like the reference).
    pub kernel_hidden: usize,
    /// Timed repetitions (after one warm-up).
    pub reps: usize,
    /// Seed of the cloud, the features and the weights.
    pub seed: u64,
    /// Where to run.
    pub device: DeviceChoice,
    /// Fused kernel or reference.
    pub path: ConvPath,
    /// Write a self-describing record of one evaluation here.
    pub dump: Option<PathBuf>,
    /// Sort the cloud into Morton order before the search (timed with it), so that the rows of
    /// one point's neighbours lie close in memory.
    pub reorder: bool,
}

/// The inputs of a layer run: `[n, 3]` positions and `[n, c]` features.
pub(crate) fn synthetic_cloud(points: usize, channels: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = SplitMix64::new(seed);
    let coords = rng.uniform_vec(points * 3, 0.0, 10.0);
    let features = rng.normal_vec(points * channels);
    (coords, features)
}

/// A cloud's `[n, 3]` positions and `[n, c]` features, both rows sorted into the positions'
/// Morton order (so that the rows of one point's neighbours lie close in memory).
pub(crate) fn morton_ordered(coords: Vec<f32>, features: Vec<f32>, c: usize) -> (Vec<f32>, Vec<f32>) {
    let order = spatial_order(&coords, 3);
    (permute_rows(&coords, 3, &order), permute_rows(&features, c, &order))
}

/// The reference's layer: separable, one hidden kernel layer, no normalisation, no output bias.
pub(crate) fn reference_layer(opts: &LayerBench, device: &burn::tensor::Device) -> ContinuousConv {
    ContinuousConvConfig::new(opts.channels, opts.channels)
        .with_kernel_hidden(vec![opts.kernel_hidden])
        .with_normalize(false)
        .with_bias(false)
        .init(device)
}

/// Times forward and backward (`mean(h^2)`, as the reference) and reports peak memory.
pub fn run_layer_bench(opts: &LayerBench) -> Result<serde_json::Value> {
    let (n, c) = (opts.points, opts.channels);
    let (coords, features) = synthetic_cloud(n, c, opts.seed);
    let t = Instant::now();
    let (coords, features) = if opts.reorder { morton_ordered(coords, features, c) } else { (coords, features) };
    let cloud = CloudBatch::single(coords.clone(), 3);
    let neighborhood = search_neighbors(&cloud, &cloud, NeighborWindow::Knn { k: opts.neighbors })?;
    let knn_ms = t.elapsed().as_secs_f64() * 1e3;

    let device = opts.device.try_autodiff_device()?;
    device.seed(opts.seed);
    let layer = reference_layer(opts, &device);
    let neighbors = NeighborTensors::new(&neighborhood, &device);
    let positions = Tensor::<2>::from_data(TensorData::new(coords, [n, 3]), &device);

    let (mut forward, mut backward) = (vec![], vec![]);
    for rep in 0..=opts.reps {
        if rep == 1 {
            crate::profile::reset_phases();
        }
        let input = Tensor::<2>::from_data(TensorData::new(features.clone(), [n, c]), &device).require_grad();
        device.sync().ok();
        let t0 = Instant::now();
        let output = opts.path.forward(&layer, input.clone(), positions.clone(), positions.clone(), &neighbors);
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
    if let Some(dir) = &opts.dump {
        dump_layer_evaluation(dir, &layer, &features, &positions, &neighborhood, &neighbors, opts)?;
    }
    let (forward_ms, backward_ms) = (median_ms(forward), median_ms(backward));
    // The layer's forward operations as defined (eq. 3-4), and as the fused path executes them.
    let gflop = conv_flops(&layer, n, n, opts.neighbors) as f64 / 1e9;
    let fused_gflop = fused_conv_flops(&layer, n, n, opts.neighbors) as f64 / 1e9;
    Ok(json!({
        "phases_per_rep": crate::profile::phase_totals_json_per(opts.reps.max(1) as f64),
        "bench": "layer",
        "impl": "pccn",
        "path": opts.path.name(),
        "device": opts.device.to_string(),
        "points": n,
        "neighbors": opts.neighbors,
        "channels": c,
        "kernel_hidden": opts.kernel_hidden,
        "threads": rayon::current_num_threads(),
        "morton_order": opts.reorder,
        "knn_ms": round2(knn_ms),
        "forward_ms": round2(forward_ms),
        "backward_ms": round2(backward_ms),
        "total_ms": round2(forward_ms + backward_ms),
        "forward_gflop": round4(gflop),
        "forward_gflop_executed": round4(fused_gflop),
        "forward_gflop_per_s": round2(gflop / (forward_ms / 1e3)),
        "peak_rss_mb": peak_rss_mb().map(round2),
    }))
}
