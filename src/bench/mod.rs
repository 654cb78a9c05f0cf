//! Measurements behind `pccn-bench`: each run returns one JSON object.

mod bench_net;
mod conv_path;
mod infer;
mod kernel_choice;
mod knn;
mod layer;
mod layer_case;
mod layer_dump;
mod network;
mod network_dump;
mod s3dis_parse;
mod synth;
mod train_step;

pub use bench_net::BenchNet;
pub use conv_path::ConvPath;
pub use infer::{InferBench, run_infer_bench};
pub use knn::{KnnBench, run_knn_bench};
pub use layer::run_layer_bench;
pub use layer_case::LayerBench;
pub use network::{NetworkBench, run_network_bench};
pub use network_dump::{DumpModel, NetworkDump, run_network_dump};
pub use s3dis_parse::{S3disParseBench, run_s3dis_parse_bench};
pub use synth::{SynthBench, SynthDataset, run_synth_bench};
pub use train_step::{TrainStepBench, run_train_step_bench};

use std::time::Instant;

use burn::tensor::Tensor;

/// Median of a non-empty list of milliseconds.
pub(crate) fn median_ms(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    let mid = samples.len() / 2;
    if samples.len() % 2 == 1 { samples[mid] } else { (samples[mid - 1] + samples[mid]) / 2.0 }
}

/// Milliseconds since `start`.
pub(crate) fn elapsed_ms(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// Peak resident set size of this process in MB (`VmHWM`), if the OS reports it.
pub fn peak_rss_mb() -> Option<f64> {
    crate::memory::peak_resident_bytes().map(|bytes| bytes as f64 / (1024.0 * 1024.0))
}

/// Reads a tensor back to the host as f32 (also waits for lazy backends to finish it).
pub fn to_vec(tensor: Tensor<2>) -> Vec<f32> {
    tensor.into_data().convert::<f32>().try_to_vec::<f32>().expect("f32 data")
}

/// Rounds to two decimals for the JSON line.
pub(crate) fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// Rounds to four decimals for the JSON line.
pub(crate) fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}
