//! Ground-truth lidar flow from a KITTI tracking sequence, the paper's kind of ground truth: static
//! points move with the ego-motion (from the `oxts` GPS/IMU poses), points inside a tracked
//! object's 3D box (`label_02`) move with that object's rigid motion between the two frames.
//!
//! Conventions: velodyne coordinates of frame 0 in, velodyne coordinates of frame 1 out; the
//! flow of a point is where its surface point is seen in frame 1 minus where it was in frame 0.

use std::path::Path;

use super::kitti_poses::RigidTransform;
use crate::error::{PccnError, Result};

/// The calibration of a tracking sequence (`calib/NNNN.txt`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingCalib {
    /// Velodyne to rectified camera 0: `R_rect * Tr_velo_cam`.
    pub velo_to_rect: RigidTransform,
    /// IMU to velodyne, `Tr_imu_velo`.
    pub imu_to_velo: RigidTransform,
}

/// One tracked object in one frame (`label_02`), box in rectified camera coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Tracklet {
    /// Frame number.
    pub frame: usize,
    /// Track id, the same for the same object in every frame.
    pub track_id: i64,
    /// `Car`, `Pedestrian`, `Cyclist`, ...
    pub kind: String,
    /// Height, width, length in metres.
    pub size: [f64; 3],
    /// Bottom centre of the box.
    pub location: [f64; 3],
    /// Rotation about the camera's y axis.
    pub rotation_y: f64,
}

impl Tracklet {
    /// Object to rectified camera: `x -> R_y(ry) x + location`.
    pub fn pose(&self) -> RigidTransform {
        let (c, s) = (self.rotation_y.cos(), self.rotation_y.sin());
        RigidTransform { rotation: [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], translation: self.location }
    }

    /// Whether a point in object coordinates lies in the box grown by `margin` on every side but
    /// the bottom (y points down in KITTI's camera frame; the box spans `y in [-h, 0]`).
    fn contains(&self, p: [f64; 3], margin: f64) -> bool {
        let [h, w, l] = self.size;
        p[0].abs() <= l / 2.0 + margin && p[2].abs() <= w / 2.0 + margin && p[1] <= 0.0 && p[1] >= -h - margin
    }
}

fn numbers(path: &Path, line: usize, tokens: &[&str]) -> Result<Vec<f64>> {
    tokens.iter().map(|t| t.parse().map_err(|_| PccnError::format(path, format!("line {line}: `{t}` is not a number")))).collect()
}

/// Reads a tracking `calib/NNNN.txt` (keys with or without a colon; `R_rect`/`R0_rect`,
/// `Tr_velo_cam`/`Tr_velo_to_cam`, `Tr_imu_velo`/`Tr_imu_to_velo`).
pub fn read_tracking_calib(path: &Path) -> Result<TrackingCalib> {
    let text = crate::io::read_text(path)?;
    let (mut rect, mut velo, mut imu) = (None, None, None);
    for (i, line) in text.lines().enumerate() {
        let tokens: Vec<&str> = line.split_whitespace().collect();
        let Some((key, values)) = tokens.split_first() else { continue };
        let key = key.trim_end_matches(':');
        let slot = match key {
            "R_rect" | "R0_rect" => &mut rect,
            "Tr_velo_cam" | "Tr_velo_to_cam" => &mut velo,
            "Tr_imu_velo" | "Tr_imu_to_velo" => &mut imu,
            _ => continue,
        };
        *slot = Some((i + 1, numbers(path, i + 1, values)?));
    }
    let take = |found: Option<(usize, Vec<f64>)>, name: &str, len: usize| -> Result<Vec<f64>> {
        let (line, v) = found.ok_or_else(|| PccnError::format(path, format!("no `{name}` line")))?;
        if v.len() != len {
            return Err(PccnError::format(path, format!("line {line}: `{name}` needs {len} numbers, found {}", v.len())));
        }
        Ok(v)
    };
    let r = take(rect, "R_rect", 9)?;
    let rect = RigidTransform { rotation: [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]], translation: [0.0; 3] };
    let velo: [f64; 12] = take(velo, "Tr_velo_cam", 12)?.try_into().expect("12 numbers");
    let imu: [f64; 12] = take(imu, "Tr_imu_velo", 12)?.try_into().expect("12 numbers");
    Ok(TrackingCalib { velo_to_rect: rect.after(&RigidTransform::from_3x4(&velo)), imu_to_velo: RigidTransform::from_3x4(&imu) })
}

/// Reads `oxts/NNNN.txt` into IMU-to-world poses, one per frame (KITTI's devkit convention:
/// Mercator coordinates scaled by the first frame's latitude, rotation `Rz(yaw) Ry(pitch) Rx(roll)`).
pub fn read_oxts_poses(path: &Path) -> Result<Vec<RigidTransform>> {
    const EARTH_RADIUS: f64 = 6_378_137.0;
    let text = crate::io::read_text(path)?;
    let mut poses = Vec::new();
    let mut scale = None;
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let tokens: Vec<&str> = line.split_whitespace().collect();
        if tokens.len() < 6 {
            return Err(PccnError::format(path, format!("line {}: an oxts packet has 30 values, found {}", i + 1, tokens.len())));
        }
        let v = numbers(path, i + 1, &tokens[..6])?;
        let (lat, lon, alt, roll, pitch, yaw) = (v[0], v[1], v[2], v[3], v[4], v[5]);
        let s = *scale.get_or_insert((lat * std::f64::consts::PI / 180.0).cos());
        let x = s * lon * std::f64::consts::PI * EARTH_RADIUS / 180.0;
        let y = s * EARTH_RADIUS * ((90.0 + lat) * std::f64::consts::PI / 360.0).tan().ln();
        let (cr, sr, cp, sp, cy, sy) = (roll.cos(), roll.sin(), pitch.cos(), pitch.sin(), yaw.cos(), yaw.sin());
        let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
        let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
        let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
        let rot = |m| RigidTransform { rotation: m, translation: [0.0; 3] };
        let rotation = rot(rz).after(&rot(ry).after(&rot(rx))).rotation;
        poses.push(RigidTransform { rotation, translation: [x, y, alt] });
    }
    Ok(poses)
}

/// Reads `label_02/NNNN.txt`, leaving out `DontCare` entries (track id -1).
pub fn read_tracklets(path: &Path) -> Result<Vec<Tracklet>> {
    let text = crate::io::read_text(path)?;
    let mut tracklets = Vec::new();
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.len() < 17 {
            return Err(PccnError::format(path, format!("line {}: a tracklet has 17 fields, found {}", i + 1, t.len())));
        }
        let bad = |what: &str| PccnError::format(path, format!("line {}: bad {what}", i + 1));
        let frame = t[0].parse().map_err(|_| bad("frame"))?;
        let track_id: i64 = t[1].parse().map_err(|_| bad("track id"))?;
        if track_id < 0 || t[2] == "DontCare" {
            continue;
        }
        let v = numbers(path, i + 1, &t[10..17])?;
        tracklets.push(Tracklet {
            frame,
            track_id,
            kind: t[2].to_string(),
            size: [v[0], v[1], v[2]],
            location: [v[3], v[4], v[5]],
            rotation_y: v[6],
        });
    }
    Ok(tracklets)
}

/// The velodyne motion of the ego vehicle from frame `from` to frame `to`.
pub fn ego_motion(calib: &TrackingCalib, poses: &[RigidTransform], from: usize, to: usize) -> RigidTransform {
    let velo_to_imu = calib.imu_to_velo.inverse();
    calib.imu_to_velo.after(&poses[to].inverse().after(&poses[from].after(&velo_to_imu)))
}

/// Ground-truth flow of the `[n, stride]` points of frame `from` (velodyne coordinates) to frame
/// `to`: ego-motion for static points, each tracked object's own rigid motion for the points in
/// its box (grown by `margin` metres). Returns the `[n, 3]` flow and, per point, the track id of
/// the box it fell in (-1 for static points).
// The sequence's parts are passed one by one, as the tests and the lidar flow source hold them.
#[allow(clippy::too_many_arguments)]
pub fn tracking_flow(
    points: &[f32],
    stride: usize,
    calib: &TrackingCalib,
    poses: &[RigidTransform],
    tracklets: &[Tracklet],
    from: usize,
    to: usize,
    margin: f64,
) -> (Vec<f32>, Vec<i64>) {
    let ego = ego_motion(calib, poses, from, to);
    let rect_to_velo = calib.velo_to_rect.inverse();
    // Objects seen in both frames, as (box in frame `from`, its pose there, object motion in velodyne coordinates).
    let moving: Vec<(&Tracklet, RigidTransform, RigidTransform)> = tracklets
        .iter()
        .filter(|a| a.frame == from)
        .filter_map(|a| {
            let b = tracklets.iter().find(|b| b.frame == to && b.track_id == a.track_id)?;
            let to_object = a.pose().inverse().after(&calib.velo_to_rect);
            let motion = rect_to_velo.after(&b.pose().after(&to_object));
            Some((a, to_object, motion))
        })
        .collect();
    let mut flow = Vec::with_capacity(points.len() / stride * 3);
    let mut owner = Vec::with_capacity(points.len() / stride);
    for p in points.chunks_exact(stride) {
        let x = [p[0] as f64, p[1] as f64, p[2] as f64];
        let hit = moving.iter().find(|(t, to_object, _)| t.contains(to_object.apply(x), margin));
        let (y, id) = match hit {
            Some((t, _, motion)) => (motion.apply(x), t.track_id),
            None => (ego.apply(x), -1),
        };
        flow.extend([(y[0] - x[0]) as f32, (y[1] - x[1]) as f32, (y[2] - x[2]) as f32]);
        owner.push(id);
    }
    (flow, owner)
}
