//! `LidarFlow(...)`: pairs of consecutive lidar sweeps with ground-truth flow, the paper's lidar
//! flow data as public data allows. KITTI tracking sequences give ego-motion (oxts) and every
//! tracked object's own rigid motion (tracklets), as the paper's ground truth does; SemanticKITTI
//! sequences give ego-motion only (poses), so their moving objects' flow is wrong by the
//! objects' own motion.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

mod kitti_poses;
mod kitti_tracking;
mod sweep_pairs;

pub use kitti_poses::{RigidTransform, read_poses, read_velodyne_to_camera, static_flow, velodyne_motion};
pub use kitti_tracking::{TrackingCalib, Tracklet, ego_motion, read_oxts_poses, read_tracking_calib, read_tracklets, tracking_flow};
pub use sweep_pairs::{PosedSweeps, TrackingSequence, TrackingSweeps};

use crate::config::{ConfigCheck, ConfigError, CropBox};
use crate::data::flow_source::{FlowEntry, SensorFrame};
use crate::data::flow_splits::FlowSplits;
use crate::data::task_data::{DatasetConfig, FlowData, TaskData};
use crate::error::{PccnError, Result};
use crate::geometry::NeighborWindow;
use crate::io::sorted_entries;

/// `LidarFlow(kitti_tracking: ".../training", train: [(source: KittiTracking, sequence: "0000")],
/// test: [...])`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarFlowDataset {
    /// KITTI tracking's `training/` folder: `velodyne/<seq>/`, `calib/`, `oxts/`, `label_02/`.
    #[serde(default)]
    pub kitti_tracking: Option<PathBuf>,
    /// SemanticKITTI's folder holding `sequences/<seq>/{velodyne, poses.txt, calib.txt}`.
    #[serde(default)]
    pub semantic_kitti: Option<PathBuf>,
    /// Sweep ranges to train on: every consecutive pair of frames in each.
    pub train: Vec<SweepRange>,
    /// Sweep ranges held out for `pccn-eval`.
    pub test: Vec<SweepRange>,
    /// Only the points inside this box, in both sweeps (default: the 160 m x 80 m x 6.4 m box of
    /// the paper's 3D-FCN grid, as for driving segmentation; applying it to the points is ours).
    #[serde(default = "paper_crop")]
    pub crop: Option<CropBox>,
    /// Points drawn from each training sweep, independently (the occupancy grid is built from
    /// every point of both sweeps).
    #[serde(default = "default_points_per_frame")]
    pub points_per_frame: usize,
    /// Points drawn from each test sweep; `None` (the default) scores the flow of every point of
    /// the first sweep, as the paper estimates "the 3D motion field for each point".
    #[serde(default)]
    pub test_points_per_frame: Option<usize>,
    /// Metres added to every side of a tracked box when finding the object's points (ours: the
    /// boxes are tight and the sweeps' points on an object's surface fall just outside).
    #[serde(default = "default_box_margin")]
    pub box_margin: f32,
}

fn paper_crop() -> Option<CropBox> {
    Some(CropBox::PaperCrop)
}

fn default_points_per_frame() -> usize {
    16384
}

fn default_box_margin() -> f32 {
    0.1
}

/// Frames `first..=last` of one sequence, paired consecutively: `(first, first + 1)`, ...
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepRange {
    /// Which dataset the sequence is from.
    pub source: SweepSource,
    /// The sequence folder name (`"0001"` for KITTI tracking, `"00"` for SemanticKITTI).
    pub sequence: String,
    /// First frame (default: the first).
    #[serde(default)]
    pub first: Option<usize>,
    /// Last frame, inclusive (default: the last).
    #[serde(default)]
    pub last: Option<usize>,
}

/// The dataset a sweep sequence is read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SweepSource {
    /// KITTI tracking: ego-motion and object motion.
    KittiTracking,
    /// SemanticKITTI (KITTI odometry): ego-motion only.
    SemanticKitti,
}

impl LidarFlowDataset {
    fn root(&self, source: SweepSource) -> Option<&Path> {
        match source {
            SweepSource::KittiTracking => self.kitti_tracking.as_deref(),
            SweepSource::SemanticKitti => self.semantic_kitti.as_deref(),
        }
    }

    /// Every consecutive pair of the ranges, in order.
    fn pairs(&self, ranges: &[SweepRange]) -> Result<Vec<FlowEntry>> {
        let mut entries = Vec::new();
        for range in ranges {
            let root = self.root(range.source).expect("checked: every range's dataset folder is set");
            let frames = |velodyne: &Path| -> Result<Vec<(usize, PathBuf)>> {
                if !velodyne.is_dir() {
                    return Err(PccnError::format(velodyne, format!("missing: sequence {} has no velodyne folder", range.sequence)));
                }
                let mut frames = Vec::new();
                for file in sorted_entries(velodyne)? {
                    let Some(frame) = file.file_stem().and_then(|s| s.to_str()).and_then(|s| s.parse::<usize>().ok()) else { continue };
                    let wanted = range.first.is_none_or(|f| frame >= f) && range.last.is_none_or(|l| frame <= l);
                    if wanted && file.extension().is_some_and(|e| e == "bin") {
                        frames.push((frame, file));
                    }
                }
                Ok(frames)
            };
            let before = entries.len();
            match range.source {
                SweepSource::KittiTracking => {
                    let velodyne = root.join("velodyne").join(&range.sequence);
                    let frames = frames(&velodyne)?;
                    let sequence = Arc::new(TrackingSequence {
                        calib: read_tracking_calib(&root.join("calib").join(format!("{}.txt", range.sequence)))?,
                        poses: read_oxts_poses(&root.join("oxts").join(format!("{}.txt", range.sequence)))?,
                        tracklets: read_tracklets(&root.join("label_02").join(format!("{}.txt", range.sequence)))?,
                        box_margin: self.box_margin as f64,
                        velodyne,
                    });
                    for pair in frames.windows(2).filter(|w| w[1].0 == w[0].0 + 1) {
                        let (from, to) = (pair[0].0, pair[1].0);
                        if to >= sequence.poses.len() {
                            return Err(PccnError::format(
                                root.join("oxts").join(format!("{}.txt", range.sequence)),
                                format!("holds {} poses, none for frame {to}", sequence.poses.len()),
                            ));
                        }
                        let source = Arc::new(TrackingSweeps { sequence: sequence.clone(), from, to });
                        entries.push(FlowEntry { name: format!("tracking{}_{from:06}", range.sequence), source, crop: self.crop });
                    }
                }
                SweepSource::SemanticKitti => {
                    let sequence = root.join("sequences").join(&range.sequence);
                    let frames = frames(&sequence.join("velodyne"))?;
                    let poses_file = sequence.join("poses.txt");
                    let poses = read_poses(&poses_file)?;
                    let velo_to_cam = read_velodyne_to_camera(&sequence.join("calib.txt"))?;
                    for pair in frames.windows(2).filter(|w| w[1].0 == w[0].0 + 1) {
                        let (from, to) = (pair[0].0, pair[1].0);
                        if to >= poses.len() {
                            return Err(PccnError::format(&poses_file, format!("holds {} poses, none for frame {to}", poses.len())));
                        }
                        let motion = velodyne_motion(&poses, &velo_to_cam, from, to);
                        let source = Arc::new(PosedSweeps { first: pair[0].1.clone(), second: pair[1].1.clone(), motion });
                        entries.push(FlowEntry { name: format!("seq{}_{from:06}", range.sequence), source, crop: self.crop });
                    }
                }
            }
            if entries.len() == before {
                return Err(PccnError::format(root, format!("sequence {} holds no two consecutive sweeps in {range:?}", range.sequence)));
            }
        }
        Ok(entries)
    }
}

impl DatasetConfig for LidarFlowDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Flow(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        check.require(self.points_per_frame >= 64, &["dataset", "points_per_frame"], || {
            format!("must be at least 64, got {}", self.points_per_frame)
        })?;
        check.require(self.test_points_per_frame.is_none_or(|n| n >= 64), &["dataset", "test_points_per_frame"], || {
            format!("must be at least 64 (or None: every point), got {:?}", self.test_points_per_frame)
        })?;
        check.require(self.box_margin.is_finite() && self.box_margin >= 0.0, &["dataset", "box_margin"], || {
            format!("must be zero or positive metres, got {}", self.box_margin)
        })?;
        for (split, ranges) in [("train", &self.train), ("test", &self.test)] {
            check.require(!ranges.is_empty(), &["dataset", split], || "lists no sweep range".to_string())?;
            for range in ranges {
                check.require(self.root(range.source).is_some(), &["dataset", split], || {
                    let field = match range.source {
                        SweepSource::KittiTracking => "kitti_tracking",
                        SweepSource::SemanticKitti => "semantic_kitti",
                    };
                    format!("names a {:?} sequence ({}) but dataset.{field} is not set", range.source, range.sequence)
                })?;
            }
        }
        if let Some(root) = &self.kitti_tracking {
            check.data_folder_at(
                "kitti_tracking",
                root,
                |r| r.join("velodyne").is_dir() && r.join("oxts").is_dir(),
                "KITTI tracking training/: velodyne/<seq>/*.bin, calib/<seq>.txt, oxts/<seq>.txt, label_02/<seq>.txt",
                "the KITTI tracking benchmark (velodyne point clouds, GPS/IMU data, camera calibration, training labels)",
            )?;
        }
        if let Some(root) = &self.semantic_kitti {
            check.data_folder_at(
                "semantic_kitti",
                root,
                |r| r.join("sequences").is_dir(),
                "sequences/NN/velodyne/*.bin with sequences/NN/poses.txt and calib.txt",
                "the KITTI odometry benchmark (velodyne, calibration, ground-truth poses)",
            )?;
        }
        Ok(())
    }

    fn set_root(&mut self, _root: PathBuf) -> std::result::Result<(), String> {
        Err("--data-root was given but LidarFlow reads two folders: set them with --set dataset.kitti_tracking=\"...\" or --set dataset.semantic_kitti=\"...\"".to_string())
    }
}

impl FlowData for LidarFlowDataset {
    fn list(&self, window: NeighborWindow, seed: u64) -> Result<FlowSplits> {
        Ok(FlowSplits {
            train: self.pairs(&self.train)?,
            test: self.pairs(&self.test)?,
            points_per_frame: self.points_per_frame,
            test_points: self.test_points_per_frame,
            window,
            seed,
            frame: SensorFrame::Lidar,
        })
    }

    fn describe(&self) -> Result<String> {
        let mut out = String::new();
        for (split, ranges) in [("train", &self.train), ("test", &self.test)] {
            let (mut pairs, mut points) = (0usize, 0usize);
            for entry in self.pairs(ranges)? {
                points += entry.read()?.len();
                pairs += 1;
            }
            out += &format!("{split}: {pairs} pairs, {points} first-sweep points inside the crop\n");
        }
        Ok(out)
    }
}
