//! `SceneFlow(...)`: frame pairs with ground-truth flow as preprocessed by HPLFlowNet
//! (FlyingThings3D or KITTI scene flow), `<id>/pc1.npy` and `<id>/pc2.npy`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod pair_folder;

use std::sync::Arc;

pub use pair_folder::{FLOW_DEPTH_LIMIT, HplPair, load_flow_pairs, read_flow_pair};

use crate::config::{ConfigCheck, ConfigError};
use crate::data::flow_source::{FlowEntry, SensorFrame};
use crate::data::flow_splits::FlowSplits;
use crate::data::task_data::{DatasetConfig, FlowData, TaskData};
use crate::error::{PccnError, Result};
use crate::geometry::NeighborWindow;
use crate::io::sorted_entries;

/// `SceneFlow(root: ".../train", test: ".../val", points_per_frame: 8192)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFlowDataset {
    /// The folder holding one subfolder per pair (HPLFlowNet's `train`).
    pub root: PathBuf,
    /// The folder of held-out pairs (HPLFlowNet's `val`); default: `val` beside `root`.
    #[serde(default)]
    pub test: Option<PathBuf>,
    /// Instead of a test folder, hold out the last this many pairs of `root` (in name order).
    #[serde(default)]
    pub test_pairs: Option<usize>,
    /// Points drawn from each frame, independently in the two frames (as HPLFlowNet does), so
    /// no point of the second frame is the exact image of one of the first.
    #[serde(default = "default_points_per_frame")]
    pub points_per_frame: usize,
}

fn default_points_per_frame() -> usize {
    16384
}

impl DatasetConfig for SceneFlowDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Flow(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        check.require(self.points_per_frame >= 64, &["dataset", "points_per_frame"], || {
            format!("must be at least 64, got {}", self.points_per_frame)
        })?;
        check.require(self.test.is_none() || self.test_pairs.is_none(), &["dataset", "test_pairs"], || {
            "give either a test folder or test_pairs, not both".to_string()
        })?;
        check
            .require(self.test_pairs.is_none_or(|n| n >= 1), &["dataset", "test_pairs"], || "must hold out at least 1 pair".to_string())?;
        check.data_folder(
            &self.root,
            |r| std::fs::read_dir(r).map(|mut d| d.any(|e| e.is_ok_and(|e| e.path().join("pc1.npy").is_file()))).unwrap_or(false),
            "one folder per pair holding pc1.npy and pc2.npy (float32 [N, 3])",
            "HPLFlowNet's preprocessing scripts run on FlyingThings3D or KITTI scene flow",
        )
    }

    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String> {
        self.root = root;
        Ok(())
    }
}

impl FlowData for SceneFlowDataset {
    fn list(&self, window: NeighborWindow, seed: u64) -> Result<FlowSplits> {
        let root = &self.root;
        let mut train = pair_folders(root)?;
        let test = match (&self.test, self.test_pairs) {
            (_, Some(n)) => {
                if n >= train.len() {
                    return Err(PccnError::format(root, format!("holds {} pairs: cannot hold out {n} and train on the rest", train.len())));
                }
                train.split_off(train.len() - n)
            }
            (Some(dir), None) => pair_folders(dir)?,
            (None, None) => pair_folders(&root.parent().map(|p| p.join("val")).unwrap_or_else(|| "val".into()))?,
        };
        // FlyingThings3D is scored on drawn points, as HPLFlowNet's protocol does.
        let points = self.points_per_frame;
        Ok(FlowSplits { train, test, points_per_frame: points, test_points: Some(points), window, seed, frame: SensorFrame::Camera })
    }

    fn describe(&self) -> Result<String> {
        let (mut pairs, mut points) = (0usize, 0usize);
        for dir in sorted_entries(&self.root)?.into_iter().filter(|p| p.join("pc1.npy").is_file()) {
            points += read_flow_pair(&dir)?.len();
            pairs += 1;
        }
        Ok(format!("{pairs} pairs, {points} points within {FLOW_DEPTH_LIMIT} m\n"))
    }
}

/// The pair folders under `root` (those holding `pc1.npy`), in name order, as entries.
fn pair_folders(root: &Path) -> Result<Vec<FlowEntry>> {
    let entries: Vec<FlowEntry> = sorted_entries(root)?
        .into_iter()
        .filter(|p| p.join("pc1.npy").is_file())
        .map(|dir| FlowEntry {
            name: dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            source: Arc::new(HplPair(dir)),
            crop: None,
        })
        .collect();
    if entries.is_empty() {
        return Err(PccnError::format(root, "holds no pair folder (<id>/pc1.npy and <id>/pc2.npy)"));
    }
    Ok(entries)
}
