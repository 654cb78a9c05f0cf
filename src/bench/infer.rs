//! `pccn-bench infer`: the baseline's 8-layer network over a real lidar scan, neighbour search
//! included and reported separately.

use std::path::PathBuf;
use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use serde_json::json;

use super::bench_net::BenchNet;
use super::conv_path::ConvPath;
use super::kernel_choice::run_with_kernel;
use super::{elapsed_ms, median_ms, peak_rss_mb, round2, round4, to_vec};
use crate::device::DeviceChoice;
use crate::error::Result;
use crate::geometry::{CloudBatch, NeighborWindow, SupportIndex, permute_rows, spatial_order};
use crate::io::read_velodyne_bin;
use crate::nn::{HostKernel, NeighborTensors};

/// Options of one inference measurement.
#[derive(Clone, Debug)]
pub struct InferBench {
    /// A velodyne `.bin` scan (float32 x, y, z, intensity); the features are all four values.
    pub frame: PathBuf,
    /// K nearest neighbours per point.
    pub neighbors: usize,
    /// Features of every hidden layer.
    pub channels: usize,
    /// Convolution layers.
    pub layers: usize,
    /// Hidden width of every kernel MLP.
    pub kernel_hidden: usize,
    /// Timed repetitions (after one warm-up).
    pub reps: usize,
    /// Fold every batch norm into its convolution first.
    pub fold: bool,
    /// Fused kernel or reference.
    pub path: ConvPath,
    /// The host kernel of the fused path.
    pub kernel: HostKernel,
    /// Sort the scan into Morton order first (timed with the neighbour search).
    pub reorder: bool,
    /// Seed of the weights.
    pub seed: u64,
    /// Where to run.
    pub device: DeviceChoice,
}

/// Times neighbour search (tree build, 50-NN query, upload) and the network's forward pass.
pub fn run_infer_bench(opts: &InferBench) -> Result<serde_json::Value> {
    run_with_kernel(opts.kernel, opts.device, &[(opts.channels, opts.kernel_hidden, false)], || infer(opts))
}

fn infer(opts: &InferBench) -> Result<serde_json::Value> {
    let scan = read_velodyne_bin(&opts.frame)?;
    let n = scan.len() / 4;
    let device = opts.device.try_device()?;
    device.seed(opts.seed);

    let t = Instant::now();
    // The network's outputs come out in this order; `order[new] = old` maps them back.
    let scan = if opts.reorder { permute_rows(&scan, 4, &spatial_order(&scan, 4)) } else { scan };
    let xyz: Vec<f32> = scan.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let cloud = CloudBatch::single(xyz.clone(), 3);
    let index = SupportIndex::build(&cloud)?;
    let found = index.query(&cloud, NeighborWindow::Knn { k: opts.neighbors })?;
    let neighbors = NeighborTensors::from_owned(found, &device);
    let _ = neighbors.indices.clone().slice([0..1, 0..1]).into_data();
    let knn_ms = elapsed_ms(t);

    let positions = Tensor::<2>::from_data(TensorData::new(xyz, [n, 3]), &device);
    let features = Tensor::<2>::from_data(TensorData::new(scan, [n, 4]), &device);
    let net = BenchNet::new(4, opts.channels, opts.layers, opts.kernel_hidden, 13, &device);
    let net = if opts.fold { net.fold_batch_norm() } else { net };

    let mut times = vec![];
    for rep in 0..=opts.reps {
        if rep == 1 {
            crate::profile::reset_phases();
        }
        let t0 = Instant::now();
        let logits = net.forward(features.clone(), positions.clone(), &neighbors, opts.path);
        let _ = to_vec(logits.slice([0..1, 0..1]));
        if rep > 0 {
            times.push(elapsed_ms(t0));
        }
    }
    let forward_ms = median_ms(times);
    // Operations as the layers are defined, and as the fused path executes them.
    let gflop = net.flops(n, opts.neighbors, false) as f64 / 1e9;
    let executed = net.flops(n, opts.neighbors, true) as f64 / 1e9;
    let layer_gflop = crate::nn::conv_flops(&net.blocks[net.blocks.len() - 1].conv, n, n, opts.neighbors) as f64 / 1e9;
    Ok(json!({
        "phases_per_rep": crate::profile::phase_totals_json_per(opts.reps.max(1) as f64),
        "bench": "infer",
        "impl": "pccn",
        "path": opts.path.name(),
        "device": opts.device.to_string(),
        "points": n,
        "neighbors": opts.neighbors,
        "channels": opts.channels,
        "layers": opts.layers,
        "folded_batch_norm": opts.fold,
        "morton_order": opts.reorder,
        "threads": rayon::current_num_threads(),
        "knn_ms": round2(knn_ms),
        "forward_ms": round2(forward_ms),
        "total_ms": round2(knn_ms + forward_ms),
        "layer_gflop": round4(layer_gflop),
        "forward_gflop": round4(gflop),
        "forward_gflop_executed": round4(executed),
        "forward_gflop_per_s": round2(gflop / (forward_ms / 1e3)),
        "peak_rss_mb": peak_rss_mb().map(round2),
    }))
}
