//! A folder of scene-flow pairs (`<root>/<id>/pc1.npy`, `pc2.npy`).

use std::path::{Path, PathBuf};

use super::scene_flow::{FlowPair, read_flow_pair};
use crate::error::{PccnError, Result};

/// Every pair under `root`, in folder-name order.
///
/// # Errors
/// A root without pairs, or the first unreadable pair (naming the file).
pub fn load_flow_pairs(root: &Path) -> Result<Vec<FlowPair>> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| PccnError::io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("pc1.npy").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(PccnError::format(root, "holds no pair folder (<id>/pc1.npy and <id>/pc2.npy)"));
    }
    dirs.iter().map(|d| read_flow_pair(d)).collect()
}
