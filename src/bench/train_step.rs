//! `pccn-bench train-step`: one Adam step of the baseline's 8-layer network (cross entropy over
//! 13 random labels) on a random cloud shaped like the baseline's.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Int, Tensor, TensorData};
use serde_json::json;

use super::bench_net::BenchNet;
use super::conv_path::ConvPath;
use super::kernel_choice::run_with_kernel;
use super::layer_case::{morton_ordered, synthetic_cloud};
use super::{elapsed_ms, median_ms, peak_rss_mb, round2};
use crate::device::DeviceChoice;
use crate::error::Result;
use crate::geometry::{CloudBatch, NeighborWindow, search_neighbors};
use crate::nn::{HostKernel, NeighborTensors};
use crate::rng::SplitMix64;
use crate::train::cross_entropy;

/// Options of one training-step measurement.
#[derive(Clone, Debug)]
pub struct TrainStepBench {
    /// Points (uniform in a 10 m cube).
    pub points: usize,
    /// K nearest neighbours per point.
    pub neighbors: usize,
    /// Input and hidden features.
    pub channels: usize,
    /// Convolution layers.
    pub layers: usize,
    /// Hidden width of every kernel MLP.
    pub kernel_hidden: usize,
    /// Timed steps (after one warm-up).
    pub reps: usize,
    /// Fused kernel or reference.
    pub path: ConvPath,
    /// The host kernel of the fused path.
    pub kernel: HostKernel,
    /// Seed of the cloud, features, labels and weights.
    pub seed: u64,
    /// Where to run (with autodiff).
    pub device: DeviceChoice,
    /// Sort the cloud into Morton order before the search (timed with it), so that the rows of
    /// one point's neighbours lie close in memory.
    pub reorder: bool,
}

/// Classes of the random labels (as the baseline).
const CLASSES: usize = 13;

/// Times full steps: forward, loss, backward, Adam update.
pub fn run_train_step_bench(opts: &TrainStepBench) -> Result<serde_json::Value> {
    run_with_kernel(opts.kernel, opts.device, &[(opts.channels, opts.kernel_hidden, false)], || train_step(opts))
}

fn train_step(opts: &TrainStepBench) -> Result<serde_json::Value> {
    let (n, c) = (opts.points, opts.channels);
    let (coords, features) = synthetic_cloud(n, c, opts.seed);
    let t = Instant::now();
    let (coords, features) = if opts.reorder { morton_ordered(coords, features, c) } else { (coords, features) };
    let cloud = CloudBatch::single(coords.clone(), 3);
    let found = search_neighbors(&cloud, &cloud, NeighborWindow::Knn { k: opts.neighbors })?;
    let knn_ms = elapsed_ms(t);

    let device = opts.device.try_autodiff_device()?;
    device.seed(opts.seed);
    let neighbors = NeighborTensors::from_owned(found, &device);
    let positions = Tensor::<2>::from_data(TensorData::new(coords, [n, 3]), &device);
    let features = Tensor::<2>::from_data(TensorData::new(features, [n, c]), &device);
    let mut rng = SplitMix64::new(opts.seed ^ 0x1abe1);
    let labels: Vec<i64> = (0..n).map(|_| rng.below(CLASSES) as i64).collect();
    let labels = Tensor::<1, Int>::from_data(TensorData::new(labels, [n]), &device);

    let mut model = BenchNet::new(c, c, opts.layers, opts.kernel_hidden, CLASSES, &device);
    let mut optimizer = AdamConfig::new().init();
    let mut times = vec![];
    let mut last_loss = f32::NAN;
    for rep in 0..=opts.reps {
        if rep == 1 {
            crate::profile::reset_phases();
        }
        let t0 = Instant::now();
        let logits = model.forward(features.clone(), positions.clone(), &neighbors, opts.path);
        let loss = cross_entropy(logits, labels.clone(), None, None);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optimizer.step(1e-3, model, grads);
        // Wait for the updated weights (lazy backends) before stopping the clock.
        let _ = model.head.weight.val().slice([0..1, 0..1]).into_data();
        if rep > 0 {
            times.push(elapsed_ms(t0));
        }
        last_loss = loss.into_scalar::<f32>();
    }
    let step_ms = median_ms(times);
    Ok(json!({
        "phases_per_rep": crate::profile::phase_totals_json_per(opts.reps.max(1) as f64),
        "bench": "train-step",
        "impl": "pccn",
        "path": opts.path.name(),
        "device": opts.device.to_string(),
        "points": n,
        "neighbors": opts.neighbors,
        "channels": c,
        "layers": opts.layers,
        "threads": rayon::current_num_threads(),
        "morton_order": opts.reorder,
        "knn_ms": round2(knn_ms),
        "step_ms": round2(step_ms),
        "points_per_s": round2(n as f64 / (step_ms / 1e3)),
        "last_loss": round2(last_loss as f64),
        "peak_rss_mb": peak_rss_mb().map(round2),
    }))
}
