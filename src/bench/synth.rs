//! `pccn-bench synth`: writes a synthetic dataset in its original on-disk layout and reports
//! what it wrote and how fast, as one JSON line.

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use super::round2;
use crate::data::{
    AerialSynth, DEFAULT_SCAN_POINTS, KITTI_SEQUENCES, KittiSynth, MODELNET40_CLASSES, ModelNetSynth, S3disSynth, TRACKING_SEQUENCES,
    TrackingSynth, write_synthetic_aerial_las, write_synthetic_kitti, write_synthetic_modelnet, write_synthetic_s3dis,
    write_synthetic_tracking,
};
use crate::error::Result;

/// Which layout `synth` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SynthDataset {
    /// S3DIS (Stanford3dDataset_v1.2_Aligned_Version): rooms of annotated text files.
    S3dis,
    /// SemanticKITTI: velodyne scans with per-point labels.
    SemanticKitti,
    /// KITTI tracking (`training/`): sweeps, oxts poses, tracklets and calibration.
    KittiTracking,
    /// ModelNet40: `.off` meshes of the 40 classes.
    Modelnet40,
    /// Aerial-lidar-like LAS tiles (`tile_000.las`, ...): ground, buildings and trees with
    /// colour, intensity and ASPRS classes; any size, written as they are generated.
    AerialLas,
}

/// Points per aerial LAS tile when `--points` is not given.
pub const DEFAULT_AERIAL_POINTS: usize = 10_000_000;

impl SynthDataset {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SynthDataset::S3dis => "s3dis",
            SynthDataset::SemanticKitti => "semantic-kitti",
            SynthDataset::KittiTracking => "kitti-tracking",
            SynthDataset::Modelnet40 => "modelnet40",
            SynthDataset::AerialLas => "aerial-las",
        }
    }

    /// The sequences written when none are given: SemanticKITTI's 00-10, KITTI tracking's
    /// 0000-0020; none for the others.
    pub fn default_sequences(self) -> Vec<String> {
        let names: &[&str] = match self {
            SynthDataset::SemanticKitti => &KITTI_SEQUENCES,
            SynthDataset::KittiTracking => &TRACKING_SEQUENCES,
            SynthDataset::S3dis | SynthDataset::Modelnet40 | SynthDataset::AerialLas => &[],
        };
        names.iter().map(|s| s.to_string()).collect()
    }
}

/// Options of one `synth` run.
#[derive(Clone, Debug)]
pub struct SynthBench {
    /// The layout to write.
    pub dataset: SynthDataset,
    /// An empty or new folder.
    pub out: PathBuf,
    /// SemanticKITTI: scans in all; S3DIS: rooms; KITTI tracking: frames per sequence;
    /// ModelNet40: meshes per class in each split.
    pub clouds: usize,
    /// Points per cloud (vertices per mesh); by default [`DEFAULT_SCAN_POINTS`] per scan or
    /// sweep, drawn in `DEFAULT_ROOM_POINTS` per room, drawn per mesh.
    pub points: Option<usize>,
    /// Seed of everything generated.
    pub seed: u64,
    /// SemanticKITTI or KITTI tracking sequences (ignored for the others); `None`:
    /// [`SynthDataset::default_sequences`].
    pub sequences: Option<Vec<String>>,
}

impl SynthBench {
    /// The clouds (scans, rooms, sweeps or meshes) the run writes: what its progress counts.
    pub fn total_clouds(&self) -> usize {
        let sequences = self.sequences.as_ref().map_or_else(|| self.dataset.default_sequences().len(), Vec::len);
        match self.dataset {
            SynthDataset::S3dis | SynthDataset::SemanticKitti | SynthDataset::AerialLas => self.clouds,
            SynthDataset::KittiTracking => self.clouds * sequences,
            SynthDataset::Modelnet40 => self.clouds * 2 * MODELNET40_CLASSES.len(),
        }
    }
}

/// Writes the dataset `opts` asks for, calling `progress` after each cloud, and returns the
/// JSON line of the run.
pub fn run_synth_bench(opts: &SynthBench, progress: &(dyn Fn() + Sync)) -> Result<serde_json::Value> {
    let start = Instant::now();
    let sequences = opts.sequences.clone().unwrap_or_else(|| opts.dataset.default_sequences());
    let summary = match opts.dataset {
        SynthDataset::SemanticKitti => {
            let points_per_scan = opts.points.unwrap_or(DEFAULT_SCAN_POINTS);
            let spec = KittiSynth { scans: opts.clouds, points_per_scan, sequences, seed: opts.seed };
            write_synthetic_kitti(&opts.out, &spec, progress)?
        }
        SynthDataset::S3dis => {
            let spec = S3disSynth { rooms: opts.clouds, points_per_room: opts.points, seed: opts.seed };
            write_synthetic_s3dis(&opts.out, &spec, progress)?
        }
        SynthDataset::KittiTracking => {
            let points_per_sweep = opts.points.unwrap_or(DEFAULT_SCAN_POINTS);
            let spec = TrackingSynth { frames: opts.clouds, points_per_sweep, sequences, seed: opts.seed };
            write_synthetic_tracking(&opts.out, &spec, progress)?
        }
        SynthDataset::Modelnet40 => {
            let spec = ModelNetSynth { meshes_per_split: opts.clouds, vertices: opts.points, seed: opts.seed };
            write_synthetic_modelnet(&opts.out, &spec, progress)?
        }
        SynthDataset::AerialLas => {
            let spec = AerialSynth { tiles: opts.clouds, points_per_tile: opts.points.unwrap_or(DEFAULT_AERIAL_POINTS), seed: opts.seed };
            write_synthetic_aerial_las(&opts.out, &spec, progress)?
        }
    };
    let seconds = start.elapsed().as_secs_f64();
    let folders: serde_json::Map<String, serde_json::Value> = summary.folders.iter().map(|(f, n)| (f.clone(), json!(n))).collect();
    Ok(json!({
        "bench": "synth",
        "dataset": opts.dataset.name(),
        "out": opts.out.display().to_string(),
        "seed": opts.seed,
        "clouds": summary.clouds,
        "points": summary.points,
        "files": summary.files,
        "bytes": summary.bytes,
        "seconds": round2(seconds),
        "mb_per_s": round2(summary.bytes as f64 / 1e6 / seconds.max(1e-9)),
        "clouds_per_folder": folders,
        "threads": rayon::current_num_threads(),
    }))
}
