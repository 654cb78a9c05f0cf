//! KITTI odometry poses (`poses.txt`: a row-major 3x4 camera-to-world matrix per frame) and
//! calibration (`calib.txt`, line `Tr:` velodyne-to-camera), and the flow of static points
//! between two frames that they imply.

use std::path::Path;

use crate::error::{PccnError, Result};

/// A rigid transform `x -> R x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidTransform {
    /// Rotation, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Translation.
    pub translation: [f64; 3],
}

impl RigidTransform {
    /// From a row-major 3x4 matrix `[R | t]`.
    pub fn from_3x4(m: &[f64; 12]) -> Self {
        RigidTransform { rotation: [[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]], translation: [m[3], m[7], m[11]] }
    }

    /// `x -> R x + t`.
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + self.translation[i])
    }

    /// The inverse, `x -> R^T (x - t)`.
    pub fn inverse(&self) -> Self {
        let r = &self.rotation;
        let rotation = [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [r[0][2], r[1][2], r[2][2]]];
        let t = self.translation;
        let translation = [0, 1, 2].map(|i| -(rotation[i][0] * t[0] + rotation[i][1] * t[1] + rotation[i][2] * t[2]));
        RigidTransform { rotation, translation }
    }

    /// `self` after `first`: `x -> self(first(x))`.
    pub fn after(&self, first: &RigidTransform) -> Self {
        let (a, b) = (&self.rotation, &first.rotation);
        let rotation = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()));
        RigidTransform { rotation, translation: self.apply(first.translation) }
    }
}

fn parse_numbers(path: &Path, line_no: usize, text: &str) -> Result<[f64; 12]> {
    let values: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse().map_err(|_| PccnError::format(path, format!("line {line_no}: `{t}` is not a number"))))
        .collect::<Result<_>>()?;
    values
        .try_into()
        .map_err(|v: Vec<f64>| PccnError::format(path, format!("line {line_no}: expected 12 numbers (a 3x4 matrix), found {}", v.len())))
}

/// Reads `poses.txt`: one camera-to-world pose per frame.
pub fn read_poses(path: &Path) -> Result<Vec<RigidTransform>> {
    let text = crate::io::read_text(path)?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| parse_numbers(path, i + 1, l).map(|m| RigidTransform::from_3x4(&m)))
        .collect()
}

/// Reads the `Tr:` (velodyne to camera) line of a KITTI odometry `calib.txt`.
pub fn read_velodyne_to_camera(path: &Path) -> Result<RigidTransform> {
    let text = crate::io::read_text(path)?;
    for (i, line) in text.lines().enumerate() {
        if let Some(rest) = line.strip_prefix("Tr:") {
            return Ok(RigidTransform::from_3x4(&parse_numbers(path, i + 1, rest)?));
        }
    }
    Err(PccnError::format(path, "no `Tr:` line (the velodyne-to-camera calibration)"))
}

/// The transform taking velodyne coordinates of frame `from` to those of frame `to`:
/// `Tr^-1 * P_to^-1 * P_from * Tr`.
pub fn velodyne_motion(poses: &[RigidTransform], velo_to_cam: &RigidTransform, from: usize, to: usize) -> RigidTransform {
    let cam_to_velo = velo_to_cam.inverse();
    cam_to_velo.after(&poses[to].inverse().after(&poses[from].after(velo_to_cam)))
}

/// Flow of static points: where each point of frame `from` (`[n, 4]` scan rows or `[n, 3]`)
/// is seen in frame `to`'s velodyne coordinates, minus where it was. `[n, 3]`.
pub fn static_flow(points: &[f32], stride: usize, motion: &RigidTransform) -> Vec<f32> {
    points
        .chunks_exact(stride)
        .flat_map(|p| {
            let x = [p[0] as f64, p[1] as f64, p[2] as f64];
            let y = motion.apply(x);
            [(y[0] - x[0]) as f32, (y[1] - x[1]) as f32, (y[2] - x[2]) as f32]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_composition() {
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let t = RigidTransform::from_3x4(&[c, -s, 0.0, 1.0, s, c, 0.0, -2.0, 0.0, 0.0, 1.0, 0.5]);
        let x = [0.7, -1.1, 2.0];
        let back = t.inverse().apply(t.apply(x));
        assert!((0..3).all(|i| (back[i] - x[i]).abs() < 1e-12));
        let twice = t.after(&t).apply(x);
        let expected = t.apply(t.apply(x));
        assert!((0..3).all(|i| (twice[i] - expected[i]).abs() < 1e-12));
    }
}
