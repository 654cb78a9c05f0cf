//! `pccn-bench synth --dataset kitti-tracking`: KITTI tracking's `training/` folder, written
//! from the streets of [`ScanGenerator`], with the files the lidar flow reader needs:
//!
//! - `velodyne/SSSS/FFFFFF.bin`: float32 x, y, z, intensity per point, about 120,000 points
//!   per sweep by default; the car drives along its street at about 10 m/s, cars, cyclists and
//!   pedestrians move at their own speeds.
//! - `oxts/SSSS.txt`: one GPS/IMU packet per frame, the 30 values of KITTI's devkit (latitude,
//!   longitude, altitude, roll, pitch, yaw, velocities, accelerations, angular rates, accuracies,
//!   navigation status); the car drives straight at a constant speed on a heading drawn per
//!   sequence, near Karlsruhe, so the poses carry exactly the ego-motion of the sweeps.
//! - `label_02/SSSS.txt`: a tracklet per thing and frame (`frame track_id type truncated occluded
//!   alpha left top right bottom height width length x y z rotation_y`, the box in rectified
//!   camera coordinates, bottom centre), each box the one around the thing's parts, so the
//!   points inside a box move as the box does and the reader's ground-truth flow holds.
//! - `calib/SSSS.txt`: the camera matrices (`P0:`-`P3:`), `R_rect`, `Tr_velo_cam`, `Tr_imu_velo`.
//!
//! Where it differs from the real data, on purpose: every car, pedestrian and cyclist within
//! [`TRACKING_LABEL_RANGE`] is labelled, all around the car (KITTI labels what the front camera
//! sees), so the flow of every moving point is known; a thing outside the image gets the 2D box
//! `-1 -1 -1 -1` and truncation 2; occlusion is not computed (3, unknown); parked bicycles are
//! not labelled (KITTI tracking has no class for them; they do not move); `R_rect` is the
//! identity and the velodyne, camera and IMU axes are exact permutations of each other (real
//! calibrations are off by fractions of a degree), so the boxes fit their points exactly.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;

use super::layout_output::{SynthSummary, create_dir, prepare_out, sci};
use super::street_scan::{FRAME_SECONDS, ScanGenerator, SceneThing, ThingKind};
use crate::error::{PccnError, Result};
use crate::io::write_atomically;
use crate::rng::SplitMix64;

/// KITTI tracking's training sequences, 0000-0020 (the configs train on 0000-0016 and hold out
/// 0017-0020).
pub const TRACKING_SEQUENCES: [&str; 21] = [
    "0000", "0001", "0002", "0003", "0004", "0005", "0006", "0007", "0008", "0009", "0010", "0011", "0012", "0013", "0014", "0015", "0016",
    "0017", "0018", "0019", "0020",
];
/// Things whose box comes this close to the sensor (metres) are labelled: beyond the farthest
/// return, so a thing seen in one frame is labelled in the frames next to it too.
pub const TRACKING_LABEL_RANGE: f32 = 85.0;

/// Mixed into the seed so that a tracking sequence is not the SemanticKITTI synth's street of
/// the same number.
const TRACKING_SEED: u64 = 0x7EAC_1000_0000_0001;
/// KITTI's image size (columns, rows) and left colour camera (sequence 0001's intrinsics).
const IMAGE: (f64, f64) = (1242.0, 375.0);
const CAMERA: (f64, f64, f64) = (721.5377, 609.5593, 172.854);
/// The camera's origin in velodyne coordinates, as KITTI's `Tr_velo_cam` translation (metres,
/// camera axes).
const VELO_TO_CAMERA: [f64; 3] = [-0.004_069_766, -0.076_316_18, -0.271_780_6];
/// The velodyne's origin in IMU coordinates, as KITTI's `Tr_imu_velo` translation.
const IMU_TO_VELO: [f64; 3] = [-0.808_675_9, 0.319_555_9, -0.799_723_1];
/// The earth radius of KITTI's devkit (`latToScale`, `latlonToMercator`).
const EARTH_RADIUS: f64 = 6_378_137.0;

/// A synthetic KITTI tracking `training/` folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrackingSynth {
    /// Frames (sweeps) per sequence, numbered from 000000.
    pub frames: usize,
    /// Target points per sweep (see [`ScanGenerator::new`]).
    pub points_per_sweep: usize,
    /// Sequence folder names, four digits each (`0017`).
    pub sequences: Vec<String>,
    /// Seed of every street.
    pub seed: u64,
}

impl TrackingSynth {
    /// The generator of the sweeps: sweep `f` of sequence `SSSS` is `generator().scan(SSSS, f)`.
    pub fn generator(&self) -> ScanGenerator {
        ScanGenerator::new(self.seed ^ TRACKING_SEED, self.points_per_sweep)
    }
}

/// Writes `spec`'s sequences under `out/training/`, calling `progress` after each sweep.
///
/// # Errors
/// A non-empty `out`, a sequence name that is not four digits or is listed twice, no frame or
/// no points per sweep, or a file that cannot be written (naming it).
pub fn write_synthetic_tracking(out: &Path, spec: &TrackingSynth, progress: &(dyn Fn() + Sync)) -> Result<SynthSummary> {
    let numbers = tracking_sequence_numbers(&spec.sequences)?;
    if spec.frames == 0 || spec.points_per_sweep == 0 {
        return Err(PccnError::Unsupported("a tracking sequence needs at least one frame of at least one point".into()));
    }
    prepare_out(out)?;
    let root = out.join("training");
    let generator = spec.generator();
    let mut summary = SynthSummary::default();
    let frames = spec.frames as u32;
    let mut jobs = Vec::new();
    for (name, &number) in spec.sequences.iter().zip(&numbers) {
        summary.folders.push((format!("training/velodyne/{name}"), spec.frames));
        let velodyne = root.join("velodyne").join(name);
        create_dir(&velodyne)?;
        let texts = [
            ("calib", tracking_calib_text()),
            ("oxts", oxts_text(&generator, spec.seed, number, frames)),
            ("label_02", tracklets_text(&generator, number, frames)),
        ];
        for (folder, text) in texts {
            let dir = root.join(folder);
            create_dir(&dir)?;
            write_atomically(&dir.join(format!("{name}.txt")), text.as_bytes())?;
            summary.add_file(text.len());
        }
        jobs.extend((0..frames).map(|frame| (velodyne.clone(), number, frame)));
    }
    let written: Vec<(u64, usize)> = jobs
        .par_iter()
        .map(|(dir, sequence, frame)| {
            let scan = generator.scan(*sequence, *frame);
            let mut bytes = Vec::with_capacity(scan.points.len() * 4);
            scan.points.iter().for_each(|v| bytes.extend_from_slice(&v.to_le_bytes()));
            write_atomically(&dir.join(format!("{frame:06}.bin")), &bytes)?;
            progress();
            Ok((scan.len() as u64, bytes.len()))
        })
        .collect::<Result<_>>()?;
    summary.clouds = written.len();
    for (points, bytes) in written {
        summary.points += points;
        summary.add_file(bytes);
    }
    Ok(summary)
}

/// The numbers of tracking sequence names (`0017` is 17): four digits each, none twice.
fn tracking_sequence_numbers(sequences: &[String]) -> Result<Vec<u32>> {
    if sequences.is_empty() {
        return Err(PccnError::Unsupported("no sequence to write".into()));
    }
    let mut numbers = Vec::with_capacity(sequences.len());
    for (i, name) in sequences.iter().enumerate() {
        if name.len() != 4 || !name.bytes().all(|b| b.is_ascii_digit()) {
            return Err(PccnError::Unsupported(format!("sequence `{name}`: KITTI tracking names sequences with four digits, like `0017`")));
        }
        if sequences[..i].contains(name) {
            return Err(PccnError::Unsupported(format!("sequence `{name}` is listed twice")));
        }
        numbers.push(name.parse().expect("four digits"));
    }
    Ok(numbers)
}

/// Velodyne (x forward, y left, z up) to rectified camera (x right, y down, z forward).
fn velo_to_camera(p: [f64; 3]) -> [f64; 3] {
    [-p[1] + VELO_TO_CAMERA[0], -p[2] + VELO_TO_CAMERA[1], p[0] + VELO_TO_CAMERA[2]]
}

/// `calib/SSSS.txt` as KITTI tracking writes it (`P0:` with a colon, `R_rect` without).
fn tracking_calib_text() -> String {
    let (f, cx, cy) = CAMERA;
    // The right cameras sit 0.54 m to the right (grey) and the colour ones 0.06 m beside them.
    let camera = |tx: f64| [f, 0.0, cx, tx, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0];
    let numbers = |m: &[f64]| m.iter().map(|&v| sci(v, 12)).collect::<Vec<_>>().join(" ");
    let t = VELO_TO_CAMERA;
    let velo_cam = [0.0, -1.0, 0.0, t[0], 0.0, 0.0, -1.0, t[1], 1.0, 0.0, 0.0, t[2]];
    let i = IMU_TO_VELO;
    let imu_velo = [1.0, 0.0, 0.0, i[0], 0.0, 1.0, 0.0, i[1], 0.0, 0.0, 1.0, i[2]];
    let mut text = String::new();
    for (name, tx) in [("P0", 0.0), ("P1", -0.54 * f), ("P2", 0.06 * f), ("P3", -0.48 * f)] {
        text += &format!("{name}: {}\n", numbers(&camera(tx)));
    }
    text += &format!("R_rect {}\n", numbers(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]));
    text += &format!("Tr_velo_cam {}\n", numbers(&velo_cam));
    text += &format!("Tr_imu_velo {}\n", numbers(&imu_velo));
    text
}

/// Where and which way sequence `sequence` drives: latitude and longitude of frame 0
/// (degrees), altitude (metres) and heading (radians, 0 east, counter-clockwise).
fn sequence_origin(seed: u64, sequence: u32) -> (f64, f64, f64, f64) {
    let mut rng = SplitMix64::new(seed ^ TRACKING_SEED ^ (sequence as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    let lat = 48.98 + 0.05 * rng.uniform() as f64;
    let lon = 8.36 + 0.1 * rng.uniform() as f64;
    let alt = 110.0 + 10.0 * rng.uniform() as f64;
    let yaw = std::f64::consts::PI * (2.0 * rng.uniform() as f64 - 1.0);
    (lat, lon, alt, yaw)
}

/// `oxts/SSSS.txt`: frame `f` is the car `sensor_x(f)` metres along its heading from frame 0's
/// position, as KITTI's devkit turns latitude and longitude into metres (Mercator scaled by
/// frame 0's latitude).
fn oxts_text(generator: &ScanGenerator, seed: u64, sequence: u32, frames: u32) -> String {
    let (lat0, lon0, alt, yaw) = sequence_origin(seed, sequence);
    let scale = (lat0.to_radians()).cos();
    let east0 = scale * lon0.to_radians() * EARTH_RADIUS;
    let north0 = scale * EARTH_RADIUS * ((90.0 + lat0) * std::f64::consts::PI / 360.0).tan().ln();
    let speed = generator.sensor_x(sequence, 1) as f64 / FRAME_SECONDS as f64;
    let (ve, vn) = (speed * yaw.cos(), speed * yaw.sin());
    let mut text = String::new();
    for frame in 0..frames {
        let driven = generator.sensor_x(sequence, frame) as f64;
        let (east, north) = (east0 + driven * yaw.cos(), north0 + driven * yaw.sin());
        let lon = (east / (scale * EARTH_RADIUS)).to_degrees();
        let lat = 360.0 / std::f64::consts::PI * (north / (scale * EARTH_RADIUS)).exp().atan() - 90.0;
        let (lat, lon) = if frame == 0 { (lat0, lon0) } else { (lat, lon) };
        // Flat and straight: no roll, pitch or turn; gravity on the up axes (as the IMU reads it).
        let g = 9.81;
        let values =
            [lat, lon, alt, 0.0, 0.0, yaw, vn, ve, speed, 0.0, 0.0, 0.0, 0.0, g, 0.0, 0.0, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.05];
        let mut line: Vec<String> = values.iter().enumerate().map(|(i, v)| format!("{v:.*}", if i < 2 { 12 } else { 10 })).collect();
        // navstat, numsats, posmode, velmode, orimode.
        line.extend(["4", "9", "4", "4", "0"].map(String::from));
        text += &line.join(" ");
        text.push('\n');
    }
    text
}

/// `label_02/SSSS.txt`: the tracklets of every frame, in frame order then track id. A thing
/// keeps its track id while it is labelled in consecutive frames; one that leaves the range
/// and comes back is a new track.
fn tracklets_text(generator: &ScanGenerator, sequence: u32, frames: u32) -> String {
    let mut tracks: BTreeMap<u32, (usize, u32)> = BTreeMap::new();
    let mut next_id = 0;
    let mut text = String::new();
    for frame in 0..frames {
        let mut lines: Vec<(usize, String)> = Vec::new();
        for thing in generator.things(sequence, frame, TRACKING_LABEL_RANGE) {
            let kind = match thing.kind {
                ThingKind::Car => "Car",
                ThingKind::Pedestrian => "Pedestrian",
                ThingKind::Cyclist => "Cyclist",
                ThingKind::Bicycle => continue,
            };
            let id = match tracks.get(&thing.instance) {
                Some(&(id, last)) if last + 1 == frame => id,
                _ => {
                    next_id += 1;
                    next_id - 1
                }
            };
            tracks.insert(thing.instance, (id, frame));
            lines.push((id, format!("{frame} {id} {kind} {}\n", box_fields(&thing))));
        }
        lines.sort_by_key(|(id, _)| *id);
        lines.into_iter().for_each(|(_, line)| text += &line);
    }
    text
}

/// A tracklet's fields after its type: truncated occluded alpha left top right bottom h w l x y
/// z rotation_y, the box in rectified camera coordinates.
fn box_fields(thing: &SceneThing) -> String {
    let (min, max) = (thing.min.map(f64::from), thing.max.map(f64::from));
    let (h, w, l) = (max[2] - min[2], max[1] - min[1], max[0] - min[0]);
    let bottom = velo_to_camera([0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]), min[2]]);
    let wrap = |a: f64| {
        let a = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        if a <= -std::f64::consts::PI { a + std::f64::consts::TAU } else { a }
    };
    // The object's x axis (its length) points where it faces: heading 0 (velodyne +x, camera
    // +z) is rotation_y = -pi/2.
    let rotation_y = wrap(-std::f64::consts::FRAC_PI_2 - thing.heading as f64);
    let alpha = wrap(rotation_y - bottom[0].atan2(bottom[2]));
    let (truncated, image_box) = match image_box(min, max) {
        // KITTI tracking's levels: 0 in the image, 1 partly, 2 largely out of it.
        Some((visible, b)) => (u8::from(visible < 0.95) + u8::from(visible < 0.5), b),
        None => (2, [-1.0; 4]),
    };
    let f = |v: f64| format!("{v:.6}");
    let numbers = [alpha, image_box[0], image_box[1], image_box[2], image_box[3], h, w, l, bottom[0], bottom[1], bottom[2], rotation_y];
    format!("{truncated} 3 {}", numbers.map(f).join(" "))
}

/// The 2D box of a velodyne box in the left colour image, clipped to it, with the fraction of
/// the unclipped box inside; `None` when the box is behind the camera or outside the image.
fn image_box(min: [f64; 3], max: [f64; 3]) -> Option<(f64, [f64; 4])> {
    let (f, cx, cy) = CAMERA;
    let (mut low, mut high) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for corner in 0..8 {
        let p = [0, 1, 2].map(|i| if corner >> i & 1 == 0 { min[i] } else { max[i] });
        let c = velo_to_camera(p);
        if c[2] < 0.5 {
            return None;
        }
        let uv = [f * c[0] / c[2] + cx, f * c[1] / c[2] + cy];
        for i in 0..2 {
            low[i] = low[i].min(uv[i]);
            high[i] = high[i].max(uv[i]);
        }
    }
    let size = [IMAGE.0 - 1.0, IMAGE.1 - 1.0];
    let clipped_low = [0, 1].map(|i| low[i].clamp(0.0, size[i]));
    let clipped_high = [0, 1].map(|i| high[i].clamp(0.0, size[i]));
    let area = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).max(0.0) * (b[1] - a[1]).max(0.0);
    let inside = area(clipped_low, clipped_high);
    (inside > 0.0).then(|| (inside / area(low, high), [clipped_low[0], clipped_low[1], clipped_high[0], clipped_high[1]]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{ego_motion, read_oxts_poses, read_tracking_calib, read_tracklets, tracking_flow};

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("pccn-synth-tracking-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn sequence_names_are_four_digits() {
        let names = |s: &[&str]| s.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(tracking_sequence_numbers(&names(&["0000", "0017"])).unwrap(), vec![0, 17]);
        assert!(tracking_sequence_numbers(&names(&["17"])).unwrap_err().to_string().contains("four digits"));
        assert!(tracking_sequence_numbers(&names(&["0001", "0001"])).unwrap_err().to_string().contains("twice"));
        assert!(tracking_sequence_numbers(&[]).is_err());
    }

    /// The written sequence reads back through the real readers, and the ground truth they make
    /// moves every point of frame 0 onto the surface it came from in frame 1.
    #[test]
    fn the_reader_takes_the_sequence_and_its_flow_follows_the_sweeps() {
        let dir = temp("read");
        let spec = TrackingSynth { frames: 3, points_per_sweep: 30_000, sequences: vec!["0003".into()], seed: 5 };
        let summary = write_synthetic_tracking(&dir, &spec, &|| {}).unwrap();
        assert_eq!((summary.clouds, summary.files), (3, 6));
        let root = dir.join("training");
        let calib = read_tracking_calib(&root.join("calib/0003.txt")).unwrap();
        let poses = read_oxts_poses(&root.join("oxts/0003.txt")).unwrap();
        assert_eq!(poses.len(), 3);
        let oxts = std::fs::read_to_string(root.join("oxts/0003.txt")).unwrap();
        assert!(oxts.lines().all(|l| l.split(' ').count() == 30), "30 values per packet");
        let tracklets = read_tracklets(&root.join("label_02/0003.txt")).unwrap();
        assert!(tracklets.iter().any(|t| t.kind == "Car") && tracklets.iter().all(|t| t.frame < 3), "{tracklets:?}");

        // The ego-motion is the sweeps': frame 1 is sensor_x(1) further along velodyne x.
        let generator = spec.generator();
        let ego = ego_motion(&calib, &poses, 0, 1).apply([10.0, 5.0, 0.0]);
        let driven = generator.sensor_x(3, 1) as f64;
        assert!((ego[0] - (10.0 - driven)).abs() < 1e-3 && (ego[1] - 5.0).abs() < 1e-3 && ego[2].abs() < 1e-3, "{ego:?} for {driven}");

        // The points of a thing labelled in both frames fall in its box and move exactly as
        // the thing moved (but for a few at its bottom edge, pushed below it by the range
        // noise); the other points move with the car (but for a few ground points within the
        // box margin of a thing).
        let sweep = crate::io::read_velodyne_bin(&root.join("velodyne/0003/000000.bin")).unwrap();
        let scan = generator.scan(3, 0);
        assert_eq!(sweep, scan.points, "the sweep as generated");
        let (flow, owner) = tracking_flow(&sweep, 4, &calib, &poses, &tracklets, 0, 1, 0.1);
        let (before, after) = (generator.things(3, 0, TRACKING_LABEL_RANGE), generator.things(3, 1, TRACKING_LABEL_RANGE));
        let close = |a: &[f32], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-3);
        let (mut tracked, mut tracked_right, mut moving, mut statics, mut statics_right) = (0, 0, 0, 0, 0);
        for (i, label) in scan.labels.iter().enumerate() {
            let instance = label >> 16;
            let pair = before
                .iter()
                .filter(|t| instance > 0 && t.instance == instance && t.kind != ThingKind::Bicycle)
                .find_map(|t| after.iter().find(|a| a.instance == t.instance).map(|a| (t, a)));
            let flow = &flow[i * 3..i * 3 + 3];
            match pair {
                Some((t, a)) => {
                    let shift = [0, 1, 2].map(|k| a.min[k] - t.min[k]);
                    tracked += 1;
                    tracked_right += usize::from(owner[i] != -1 && close(flow, shift));
                    moving += usize::from((shift[0] + driven as f32).abs() > 0.05);
                }
                None => {
                    statics += 1;
                    statics_right += usize::from(close(flow, [-driven as f32, 0.0, 0.0]));
                }
            }
        }
        assert!(tracked > 100 && tracked_right as f64 > 0.99 * tracked as f64, "{tracked_right} of {tracked} tracked points right");
        assert!(statics_right as f64 > 0.99 * statics as f64, "{statics_right} of {statics} static points right");
        assert!(moving > 0, "some labelled thing moves on its own");
        std::fs::remove_dir_all(&dir).ok();
    }
}
