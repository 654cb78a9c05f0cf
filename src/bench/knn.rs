//! `pccn-bench knn`: search structure build and K-nearest-neighbour query of a real scan.

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use super::{elapsed_ms, median_ms, peak_rss_mb, round2};
use crate::device::DeviceChoice;
use crate::error::Result;
use crate::geometry::{CloudBatch, NeighborWindow, SupportIndex, permute_rows, spatial_order};
use crate::io::{read_velodyne_bin, write_npy_i64};
use crate::nn::NeighborTensors;

/// Options of one KNN measurement.
#[derive(Clone, Debug)]
pub struct KnnBench {
    /// A velodyne `.bin` scan (float32 x, y, z, intensity).
    pub input: PathBuf,
    /// Neighbours per point.
    pub k: usize,
    /// Timed repetitions (after one warm-up).
    pub reps: usize,
    /// Device the neighbour table is uploaded to (the search itself runs on the CPU).
    pub device: DeviceChoice,
    /// Write the `[n, k]` neighbour indices here as `neighbors.npy`.
    pub dump: Option<PathBuf>,
    /// Sort the points into Morton order first (timed as part of the build).
    pub reorder: bool,
}

/// Builds the tree over every point of the scan and queries every point's `k` nearest.
pub fn run_knn_bench(opts: &KnnBench) -> Result<serde_json::Value> {
    let scan = read_velodyne_bin(&opts.input)?;
    let xyz: Vec<f32> = scan.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let cloud = CloudBatch::single(xyz, 3);
    let window = NeighborWindow::Knn { k: opts.k };
    let device = opts.device.try_device()?;

    let (mut build, mut query, mut upload) = (vec![], vec![], vec![]);
    let mut last = None;
    for rep in 0..=opts.reps {
        let t0 = Instant::now();
        let sorted;
        let cloud = if opts.reorder {
            sorted = CloudBatch::single(permute_rows(&cloud.coords, 3, &spatial_order(&cloud.coords, 3)), 3);
            &sorted
        } else {
            &cloud
        };
        let index = SupportIndex::build(cloud)?;
        let t1 = Instant::now();
        let neighborhood = index.query(cloud, window)?;
        let t2 = Instant::now();
        let tensors = NeighborTensors::from_owned(neighborhood, &device);
        let _ = tensors.indices.clone().slice([0..1, 0..1]).into_data();
        if rep > 0 {
            build.push((t1 - t0).as_secs_f64() * 1e3);
            query.push((t2 - t1).as_secs_f64() * 1e3);
            upload.push(elapsed_ms(t2));
        }
        last = Some(tensors);
    }
    let tensors = last.expect("at least one repetition");
    if let Some(dir) = &opts.dump {
        std::fs::create_dir_all(dir).map_err(|e| crate::PccnError::io(dir, e))?;
        let indices = tensors.indices.clone().into_data().convert::<i64>().try_to_vec::<i64>().expect("converted to i64");
        write_npy_i64(&dir.join("neighbors.npy"), &tensors.dims(), &indices)?;
    }
    let (build_ms, query_ms) = (median_ms(build), median_ms(query));
    Ok(json!({
        "bench": "knn",
        "impl": "pccn",
        "device": opts.device.to_string(),
        "input": opts.input.display().to_string(),
        "points": cloud.len(),
        "neighbors": opts.k,
        "morton_order": opts.reorder,
        "threads": rayon::current_num_threads(),
        "build_ms": round2(build_ms),
        "query_ms": round2(query_ms),
        "knn_ms": round2(build_ms + query_ms),
        "upload_ms": round2(median_ms(upload)),
        "peak_rss_mb": peak_rss_mb().map(round2),
    }))
}
