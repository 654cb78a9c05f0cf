//! A folder of scene-flow pairs (`<root>/<id>/pc1.npy`, `pc2.npy`).

use std::path::{Path, PathBuf};

use super::scene_flow::{FlowPair, read_flow_pair};
use crate::error::{PccnError, Result};
use crate::io::sorted_entries;

/// Every pair under `root`, in folder-name order.
///
/// # Errors
/// A root without pairs, or the first unreadable pair (naming the file).
pub fn load_flow_pairs(root: &Path) -> Result<Vec<FlowPair>> {
    let dirs: Vec<PathBuf> = sorted_entries(root)?.into_iter().filter(|p| p.join("pc1.npy").is_file()).collect();
    if dirs.is_empty() {
        return Err(PccnError::format(root, "holds no pair folder (<id>/pc1.npy and <id>/pc2.npy)"));
    }
    dirs.iter().map(|d| read_flow_pair(d)).collect()
}
