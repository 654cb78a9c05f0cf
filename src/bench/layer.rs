//! `pccn-bench layer`: one continuous convolution, forward and backward, on a random cloud
//! shaped like the PyTorch reference's (points uniform in a 10 m cube, normal features).

use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use serde_json::json;

use super::conv_path::ConvPath;
use super::kernel_choice::run_with_kernel;
use super::layer_case::{LayerBench, LayerCase, bench_layer, check_layer_options, draw_layer_case, path_taken};
use super::layer_dump::dump_layer_evaluation;
use super::{median_ms, peak_rss_mb, round2, round4};
use crate::error::Result;
use crate::nn::{ContinuousConv, HostKernel, KernelActivation, conv_flops, fused_conv_flops};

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
