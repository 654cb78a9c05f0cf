//! Pairs of lidar sweeps with ground-truth flow from the poses: two frames of a KITTI tracking
//! sequence (static points move with the ego motion, points in a tracked box with the object's
//! own motion) or two sweeps of a SemanticKITTI sequence (ego motion only).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::kitti_poses::{RigidTransform, static_flow};
use super::kitti_tracking::{TrackingCalib, Tracklet, tracking_flow};
use crate::data::flow_source::PairSource;
use crate::error::Result;
use crate::io::read_velodyne_bin;

/// One KITTI tracking sequence's calibration, ego poses (one per frame, from oxts) and
/// tracklets, shared by all its pairs.
#[derive(Debug, PartialEq)]
pub struct TrackingSequence {
    /// `velodyne/<sequence>/`.
    pub velodyne: PathBuf,
    /// `calib/<sequence>.txt`.
    pub calib: TrackingCalib,
    /// Ego poses from `oxts/<sequence>.txt`.
    pub poses: Vec<RigidTransform>,
    /// `label_02/<sequence>.txt`.
    pub tracklets: Vec<Tracklet>,
    /// Metres added to every side of a tracked box when finding its points.
    pub box_margin: f64,
}

/// Frames `from` and `to` of a KITTI tracking sequence: static points move with the ego motion,
/// points in a tracked box with the object's own motion.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingSweeps {
    /// The sequence.
    pub sequence: Arc<TrackingSequence>,
    /// First frame.
    pub from: usize,
    /// Second frame.
    pub to: usize,
}

impl TrackingSweeps {
    fn frame(&self, f: usize) -> PathBuf {
        self.sequence.velodyne.join(format!("{f:06}.bin"))
    }
}

impl PairSource for TrackingSweeps {
    fn read_frames(&self) -> Result<[Vec<f32>; 3]> {
        let (source, target) = (xyz(&self.frame(self.from))?, xyz(&self.frame(self.to))?);
        let sequence = &self.sequence;
        let (flow, _) =
            tracking_flow(&source, 3, &sequence.calib, &sequence.poses, &sequence.tracklets, self.from, self.to, sequence.box_margin);
        Ok([source, target, flow])
    }

    fn file(&self) -> PathBuf {
        self.frame(self.from)
    }
}

/// Two sweeps of a SemanticKITTI sequence: every point moves with the ego motion (moving
/// objects' own motion is not in the ground truth).
#[derive(Clone, Debug, PartialEq)]
pub struct PosedSweeps {
    /// First sweep's `.bin`.
    pub first: PathBuf,
    /// Second sweep's `.bin`.
    pub second: PathBuf,
    /// The velodyne motion from the first sweep to the second, from `poses.txt` and `calib.txt`.
    pub motion: RigidTransform,
}

impl PairSource for PosedSweeps {
    fn read_frames(&self) -> Result<[Vec<f32>; 3]> {
        let (source, target) = (xyz(&self.first)?, xyz(&self.second)?);
        let flow = static_flow(&source, 3, &self.motion);
        Ok([source, target, flow])
    }

    fn file(&self) -> PathBuf {
        self.first.clone()
    }
}

/// The `[n, 3]` positions of a velodyne sweep.
fn xyz(path: &Path) -> Result<Vec<f32>> {
    Ok(read_velodyne_bin(path)?.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect())
}
