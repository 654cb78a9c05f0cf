//! `pccn-bench network`: an experiment file's segmentation network over a real lidar scan, as
//! `pccn-eval` runs it, with its batch norms kept and folded, in the same run.

use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use serde_json::json;

use super::kernel_choice::run_with_kernel;
use super::{elapsed_ms, median_ms, peak_rss_mb, round2, round4, to_vec};
use crate::data::{PointFeature, RawPoints};
use crate::device::DeviceChoice;
use crate::error::{PccnError, Result};
use crate::experiment::{Experiment, Overrides};
use crate::geometry::{permute_rows, spatial_order};
use crate::io::read_velodyne_bin;
use crate::models::{build_segmentation_model, model_grid};
use crate::nn::HostKernel;

/// Options of one measurement.
#[derive(Clone, Debug)]
pub struct NetworkBench {
    /// The experiment file whose network runs (its dataset need not be on this machine).
    pub config: PathBuf,
    /// A velodyne `.bin` scan (float32 x, y, z, intensity), cut by the experiment's crop.
    pub frame: PathBuf,
    /// Timed repetitions of each variant, interleaved (after one warm-up of each).
    pub reps: usize,
    /// Sort the scan into Morton order first (`pccn-eval` keeps the file's order).
    pub reorder: bool,
    /// Seed of the weights (freshly initialised: the time does not depend on trained values).
    pub seed: u64,
    /// Where to run.
    pub device: DeviceChoice,
    /// The host kernel of the fused path (checked against what ran afterwards).
    pub kernel: HostKernel,
}

/// Times the network's forward pass with its batch norms (evaluation mode) and folded, one
/// after the other in each repetition, and compares their logits.
pub fn run_network_bench(opts: &NetworkBench) -> Result<serde_json::Value> {
    run_with_kernel(opts.kernel, opts.device, &[], || time_network(opts))
}

fn time_network(opts: &NetworkBench) -> Result<serde_json::Value> {
    let overrides = Overrides { device: Some(opts.device), ..Overrides::default() };
    let experiment = Experiment::load_without_data(&opts.config, &overrides)?;
    let spec = experiment.spec();
    let recipe =
        spec.dataset.recipe().ok_or_else(|| PccnError::Unsupported(format!("{}: not a segmentation experiment", opts.config.display())))?;
    if recipe.features.contains(&PointFeature::Rgb) {
        return Err(PccnError::Unsupported(format!("{}: the network reads colours, a velodyne scan has none", opts.config.display())));
    }
    let scan = read_velodyne_bin(&opts.frame)?;
    let scan = if opts.reorder { permute_rows(&scan, 4, &spatial_order(&scan, 4)) } else { scan };
    let positions: Vec<f32> = scan.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let intensity: Vec<f32> = scan.chunks_exact(4).map(|p| p[3]).collect();
    let read = intensity.len();
    let raw = RawPoints { positions, colours: None, intensity: Some(&intensity) };
    let (cloud, _) = recipe.cloud("scan", raw, vec![0; read]);
    let t = Instant::now();
    let neighborhood = cloud.neighborhood(spec.neighbors).map_err(|e| PccnError::format(&opts.frame, e.to_string()))?;
    let knn_ms = elapsed_ms(t);

    let device = spec.device.try_device()?;
    device.seed(opts.seed);
    let classes = experiment.classes();
    let kept = build_segmentation_model(&spec.model, recipe.feature_dim(), classes, &device)?;
    let folded = kept.fold_batch_norm();
    let grid = model_grid(&spec.model);
    let batch = kept.batch(&[(&cloud, &neighborhood)], classes, grid.as_ref(), &device);

    let (mut kept_ms, mut folded_ms) = (vec![], vec![]);
    let (mut kept_logits, mut folded_logits) = (vec![], vec![]);
    for rep in 0..=opts.reps {
        for (net, times, logits) in [(&kept, &mut kept_ms, &mut kept_logits), (&folded, &mut folded_ms, &mut folded_logits)] {
            let t0 = Instant::now();
            let out = to_vec(net.forward(&batch));
            if rep > 0 {
                times.push(elapsed_ms(t0));
            } else {
                *logits = out;
            }
        }
    }
    let (kept_ms, folded_ms) = (median_ms(kept_ms), median_ms(folded_ms));
    let scale = kept_logits.iter().fold(1.0f32, |s, x| s.max(x.abs()));
    let max_difference = kept_logits.iter().zip(&folded_logits).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    let argmax = |row: &[f32]| row.iter().enumerate().fold(0, |best, (i, v)| if *v > row[best] { i } else { best });
    let same = kept_logits.chunks_exact(classes).zip(folded_logits.chunks_exact(classes)).filter(|(a, b)| argmax(a) == argmax(b)).count();

    let points = cloud.len();
    let k = neighborhood.k;
    let gflop = |net: &crate::models::SegmentationNet, fused| net.flops(points, k, fused).map(|f| f as f64 / 1e9);
    let per_s = |g: Option<f64>, ms: f64| g.map(|g| round2(g / (ms / 1e3)));
    Ok(json!({
        "bench": "network",
        "config": opts.config.display().to_string(),
        "model": spec.model.name(),
        "parameters": kept.num_params(),
        "device": opts.device.to_string(),
        "points_read": read,
        "points": points,
        "neighbors": k,
        "morton_order": opts.reorder,
        "threads": rayon::current_num_threads(),
        "knn_ms": round2(knn_ms),
        "batch_norm_ms": round2(kept_ms),
        "folded_ms": round2(folded_ms),
        "speedup": round4(kept_ms / folded_ms),
        "max_logit_difference": max_difference,
        "max_logit": scale,
        "same_class": same,
        "gflop_batch_norm": gflop(&kept, false).map(round4),
        "gflop_folded": gflop(&folded, false).map(round4),
        "gflop_folded_executed": gflop(&folded, true).map(round4),
        "gflop_per_s_batch_norm": per_s(gflop(&kept, false), kept_ms),
        "gflop_per_s_folded": per_s(gflop(&folded, false), folded_ms),
        "peak_rss_mb": peak_rss_mb().map(round2),
    }))
}
