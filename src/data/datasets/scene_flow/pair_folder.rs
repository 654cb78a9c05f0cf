//! Scene-flow pairs as preprocessed by HPLFlowNet (`<id>/pc1.npy`, `<id>/pc2.npy`, float32
//! `[N, 3]`, point for point, so the true flow is `pc2 - pc1`), read the way HPLFlowNet's loader
//! reads them: x and z negated (z becomes depth in front of the camera), points 35 m deep or
//! more in either frame dropped.

use std::path::{Path, PathBuf};

use crate::data::flow_pair::FlowPair;
use crate::data::flow_source::PairSource;
use crate::error::{PccnError, Result};
use crate::io::{read_npy, sorted_entries};

/// HPLFlowNet's depth cut, metres.
pub const FLOW_DEPTH_LIMIT: f32 = 35.0;

/// Reads the pair in `dir`.
///
/// # Errors
/// Names the file: a missing or unreadable `.npy`, an array that is not `[N, 3]`, or two frames
/// of different sizes.
pub fn read_flow_pair(dir: &Path) -> Result<FlowPair> {
    let frame = |name: &str| -> Result<Vec<f32>> {
        let path = dir.join(name);
        let array = read_npy(&path)?;
        if array.shape.len() != 2 || array.shape[1] != 3 {
            return Err(PccnError::format(&path, format!("expected an [N, 3] array, found shape {:?}", array.shape)));
        }
        Ok(array.to_f32())
    };
    let (pc1, pc2) = (frame("pc1.npy")?, frame("pc2.npy")?);
    if pc1.len() != pc2.len() {
        return Err(PccnError::format(
            dir.join("pc2.npy"),
            format!(
                "holds {} points but {} holds {}: the frames must correspond point for point",
                pc2.len() / 3,
                dir.join("pc1.npy").display(),
                pc1.len() / 3
            ),
        ));
    }
    let (mut source, mut target, mut flow) = (Vec::new(), Vec::new(), Vec::new());
    for (a, b) in pc1.chunks_exact(3).zip(pc2.chunks_exact(3)) {
        let a = [-a[0], a[1], -a[2]];
        let b = [-b[0], b[1], -b[2]];
        if a[2] < FLOW_DEPTH_LIMIT && b[2] < FLOW_DEPTH_LIMIT {
            source.extend(a);
            target.extend(b);
            flow.extend([b[0] - a[0], b[1] - a[1], b[2] - a[2]]);
        }
    }
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(FlowPair { name, source, target, flow })
}

/// An HPLFlowNet pair folder (`pc1.npy`, `pc2.npy`).
#[derive(Clone, Debug, PartialEq)]
pub struct HplPair(pub PathBuf);

impl PairSource for HplPair {
    fn read_frames(&self) -> Result<[Vec<f32>; 3]> {
        let pair = read_flow_pair(&self.0)?;
        Ok([pair.source, pair.target, pair.flow])
    }

    fn file(&self) -> PathBuf {
        self.0.clone()
    }
}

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
