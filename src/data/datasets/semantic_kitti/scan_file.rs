//! SemanticKITTI / KITTI lidar scans: `sequences/NN/velodyne/*.bin` (float32 x, y, z,
//! intensity) with `sequences/NN/labels/*.label` (uint32: lower 16 bits semantic id, upper 16
//! instance id).

use std::path::Path;

use crate::error::{PccnError, Result};
use crate::io::read_velodyne_bin;

/// One scan: `[n, 4]` points and, when a label file exists, a raw semantic id per point.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarScan {
    /// Row-major `x, y, z, intensity`.
    pub points: Vec<f32>,
    /// Raw SemanticKITTI semantic ids (lower 16 bits of the label), one per point.
    pub semantic: Option<Vec<u16>>,
    /// Instance ids (upper 16 bits), one per point.
    pub instance: Option<Vec<u16>>,
}

impl LidarScan {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len() / 4
    }

    /// True when the scan holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Reads a scan and, if `label` is given, its labels.
///
/// # Errors
/// A file that cannot be read, a scan whose size is not a whole number of points, a label file
/// whose size is not a whole number of uint32, or a label count that differs from the point
/// count (naming both files and both counts).
pub fn read_scan(velodyne: &Path, label: Option<&Path>) -> Result<LidarScan> {
    let points = read_velodyne_bin(velodyne)?;
    let Some(label) = label else { return Ok(LidarScan { points, semantic: None, instance: None }) };
    let bytes = std::fs::read(label).map_err(|e| PccnError::io(label, e))?;
    if bytes.len() % 4 != 0 {
        return Err(PccnError::format(label, format!("{} bytes is not a whole number of uint32 labels", bytes.len())));
    }
    let raw: Vec<u32> = bytes.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
    let n = points.len() / 4;
    if raw.len() != n {
        return Err(PccnError::format(label, format!("holds {} labels but the scan {} holds {n} points", raw.len(), velodyne.display())));
    }
    Ok(LidarScan {
        points,
        semantic: Some(raw.iter().map(|&l| (l & 0xFFFF) as u16).collect()),
        instance: Some(raw.iter().map(|&l| (l >> 16) as u16).collect()),
    })
}
