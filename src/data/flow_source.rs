//! Where one pair of a flow dataset comes from, and reading it: each flow dataset implements
//! [`PairSource`] for its own kind of pair (an HPLFlowNet pair folder, two consecutive lidar
//! sweeps whose ground-truth flow comes from the poses). Nothing is read until a batch or an
//! evaluation asks.

use std::fmt::Debug;
use std::path::PathBuf;
use std::sync::Arc;

use super::flow_pair::FlowPair;
use crate::config::CropBox;
use crate::error::{PccnError, Result};

/// The coordinate frame a flow dataset's points are in, for pictures from above.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorFrame {
    /// x right, y down, z depth (HPLFlowNet's FlyingThings3D and KITTI scene flow).
    Camera,
    /// x forward, y left, z up (velodyne sweeps).
    Lidar,
}

impl SensorFrame {
    /// `[n, 3]` points with the two ground-plane axes first and the height last, as the
    /// bird's-eye-view pictures take them.
    pub fn top_down(self, points: &[f32]) -> Vec<f32> {
        match self {
            SensorFrame::Camera => points.chunks_exact(3).flat_map(|p| [p[0], p[2], -p[1]]).collect(),
            SensorFrame::Lidar => points.to_vec(),
        }
    }
}

/// One pair of frames of a dataset, readable on demand.
pub trait PairSource: Debug + Send + Sync {
    /// Both frames and the true flow of every first-frame point, uncropped: `[n, 3]` source,
    /// `[m, 3]` target, `[n, 3]` flow. Errors name the file.
    fn read_frames(&self) -> Result<[Vec<f32>; 3]>;

    /// The file that errors about the pair name.
    fn file(&self) -> PathBuf;
}

/// One pair of a flow dataset split.
#[derive(Clone, Debug)]
pub struct FlowEntry {
    /// A name for reports and prediction files.
    pub name: String,
    /// Where it comes from.
    pub source: Arc<dyn PairSource>,
    /// Only the points inside this box, in both frames.
    pub crop: Option<CropBox>,
}

impl FlowEntry {
    /// Reads both frames and the true flow of every first-frame point, cropped.
    ///
    /// # Errors
    /// An unreadable file (named), a crop that leaves either frame empty, or a NaN or infinite
    /// coordinate or flow (naming the point).
    pub fn read(&self) -> Result<FlowPair> {
        let [source, target, flow] = self.source.read_frames()?;
        let file = self.source.file();
        let Some(crop) = self.crop else {
            return finite_pair(FlowPair { name: self.name.clone(), source, target, flow }, &file);
        };
        let inside = |p: &[f32]| crop.contains(p);
        let (mut kept_source, mut kept_flow) = (Vec::new(), Vec::new());
        for (p, f) in source.chunks_exact(3).zip(flow.chunks_exact(3)) {
            if inside(p) {
                kept_source.extend_from_slice(p);
                kept_flow.extend_from_slice(f);
            }
        }
        let kept_target: Vec<f32> = target.chunks_exact(3).filter(|p| inside(p)).flatten().copied().collect();
        if kept_source.is_empty() || kept_target.is_empty() {
            return Err(PccnError::format(&file, "no point of one of the two frames lies inside the crop"));
        }
        finite_pair(FlowPair { name: self.name.clone(), source: kept_source, target: kept_target, flow: kept_flow }, &file)
    }
}

/// `pair`, unless a frame or the flow holds a NaN or an infinity: then an error naming `file`,
/// the pair and the point (counted among the points kept by the crop).
fn finite_pair(pair: FlowPair, file: &std::path::Path) -> Result<FlowPair> {
    for (what, values) in [("frame 1", &pair.source), ("frame 2", &pair.target), ("the flow of frame 1", &pair.flow)] {
        if let Some(found) = super::finite_values::first_non_finite_xyz(values) {
            let message = format!("pair {}, {what}: {found}; {}", pair.name, super::finite_values::FINITE_ONLY);
            return Err(PccnError::format(file, message));
        }
    }
    Ok(pair)
}
