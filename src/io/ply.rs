//! Coloured point clouds as binary little-endian PLY (MeshLab, CloudCompare and Open3D read it).

use std::path::Path;

use super::atomic::write_atomically;
use crate::error::{PccnError, Result};

/// Writes `[n, 3]` positions with one RGB colour per point.
pub fn write_ply(path: &Path, positions: &[f32], colours: &[[u8; 3]]) -> Result<()> {
    let n = colours.len();
    if positions.len() != n * 3 {
        return Err(PccnError::format(path, format!("{} coordinates for {n} colours", positions.len())));
    }
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by pccn\nelement vertex {n}\n\
         property float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    );
    let mut bytes = Vec::with_capacity(header.len() + n * 15);
    bytes.extend(header.as_bytes());
    for (p, c) in positions.chunks_exact(3).zip(colours) {
        for v in p {
            bytes.extend(v.to_le_bytes());
        }
        bytes.extend(c);
    }
    write_atomically(path, &bytes)
}
