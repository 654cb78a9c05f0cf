//! Synthetic datasets at full size in the original on-disk layouts (written by `pccn-bench
//! synth`), so the readers can be tested and timed at real size without the real data.
//!
//! - SemanticKITTI: `OUT/sequences/NN/velodyne/NNNNNN.bin` (float32 x, y, z, intensity) and
//!   `labels/NNNNNN.label` (uint32: semantic id | instance id << 16) from [`ScanGenerator`],
//!   with each sequence's `calib.txt` (`Tr:` velodyne to camera), `poses.txt` and `times.txt`.
//! - S3DIS: `OUT/Stanford3dDataset_v1.2_Aligned_Version/Area_k/<room>/<room>.txt` (every
//!   point) and `Annotations/<class>_<i>.txt` (one object each), lines `x y z r g b` with
//!   three decimals and 0-255 colours, rooms from [`RoomGenerator`] placed side by side in
//!   their area's frame.
//!
//! - KITTI tracking (`tracking_layout.rs`): `OUT/training/{velodyne,oxts,label_02,calib}`.
//! - ModelNet40 (`modelnet_layout.rs`): `OUT/ModelNet40/<class>/{train,test}/<class>_NNNN.off`.
//!
//! Every file is written atomically, and a run refuses an output folder that holds anything.

use std::collections::BTreeSet;
use std::path::Path;

use rayon::prelude::*;

use super::layout_output::{SynthSummary, create_dir, prepare_out, sci, spread};
use super::rooms::RoomGenerator;
use super::street_scan::{FRAME_SECONDS, ScanGenerator};
use crate::data::datasets::s3dis::INDOOR_CLASSES;
use crate::data::segmentation_batch::SegmentationCloud;
use crate::error::{PccnError, Result};
use crate::io::write_atomically;
use crate::rng::SplitMix64;

/// SemanticKITTI's labelled sequences: 08 is the validation split (and the configs' test split).
pub const KITTI_SEQUENCES: [&str; 11] = ["00", "01", "02", "03", "04", "05", "06", "07", "08", "09", "10"];
/// Points per scan when not given (the real scans hold about 120,000-130,000).
pub const DEFAULT_SCAN_POINTS: usize = 120_000;
/// Points per room when not given: drawn per room, uniformly in this range.
pub const DEFAULT_ROOM_POINTS: (usize, usize) = (500_000, 2_000_000);
/// The folder of S3DIS's aligned release inside the output folder.
pub const S3DIS_RELEASE: &str = "Stanford3dDataset_v1.2_Aligned_Version";

/// Areas in the order rooms are dealt to them: the second room already lands in Area_5, the
/// paper's test area, so two rooms make a train and a test split.
const AREA_ORDER: [u32; 6] = [1, 5, 2, 3, 4, 6];
/// S3DIS's room kinds with how often they are drawn.
const ROOM_KINDS: [(&str, f32); 11] = [
    ("office", 0.40),
    ("hallway", 0.20),
    ("conferenceRoom", 0.08),
    ("storage", 0.08),
    ("WC", 0.06),
    ("lobby", 0.04),
    ("copyRoom", 0.04),
    ("pantry", 0.03),
    ("lounge", 0.03),
    ("openspace", 0.02),
    ("auditorium", 0.02),
];
/// Rooms of an area are laid out on a grid with this pitch (the generated rooms are at most 8 m wide).
const ROOM_PITCH: f32 = 10.0;
/// Objects other than floors and ceilings are cut into annotation files by this grid (metres).
const OBJECT_GRID: f32 = 2.0;

/// A synthetic SemanticKITTI.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KittiSynth {
    /// Scans in all.
    pub scans: usize,
    /// Target points per scan (see [`ScanGenerator::new`]).
    pub points_per_scan: usize,
    /// Sequence folders (numbers, like `08`); the scans are spread evenly, the first ones taking
    /// one more, each sequence's frames numbered from 000000.
    pub sequences: Vec<String>,
    /// Seed of every street.
    pub seed: u64,
}

/// Writes `spec`'s scans under `out/sequences/`, calling `progress` after each.
///
/// # Errors
/// A non-empty `out`, a sequence name that is not a number or is listed twice, no points per
/// scan, or a file that cannot be written (naming it).
pub fn write_synthetic_kitti(out: &Path, spec: &KittiSynth, progress: &(dyn Fn() + Sync)) -> Result<SynthSummary> {
    let numbers = sequence_numbers(&spec.sequences)?;
    if spec.points_per_scan == 0 {
        return Err(PccnError::Unsupported("a scan needs at least one point".into()));
    }
    prepare_out(out)?;
    let generator = ScanGenerator::new(spec.seed, spec.points_per_scan);
    let mut summary = SynthSummary::default();
    let mut jobs = Vec::new();
    for ((name, &number), frames) in spec.sequences.iter().zip(&numbers).zip(spread(spec.scans, numbers.len())) {
        summary.folders.push((format!("sequences/{name}"), frames));
        if frames == 0 {
            continue;
        }
        let dir = out.join("sequences").join(name);
        for sub in ["velodyne", "labels"] {
            create_dir(&dir.join(sub))?;
        }
        let poses: String = (0..frames as u32).map(|f| pose_line(generator.sensor_x(number, f))).collect();
        let times: String = (0..frames).map(|f| sci(f as f64 * FRAME_SECONDS as f64, 6) + "\n").collect();
        for (file, text) in [("calib.txt", calib_text()), ("poses.txt", poses), ("times.txt", times)] {
            write_atomically(&dir.join(file), text.as_bytes())?;
            summary.add_file(text.len());
        }
        jobs.extend((0..frames as u32).map(|frame| (dir.clone(), number, frame)));
    }
    let written: Vec<(u64, usize)> = jobs
        .par_iter()
        .map(|(dir, sequence, frame)| {
            let scan = generator.scan(*sequence, *frame);
            let mut points = Vec::with_capacity(scan.points.len() * 4);
            scan.points.iter().for_each(|v| points.extend_from_slice(&v.to_le_bytes()));
            let mut labels = Vec::with_capacity(scan.labels.len() * 4);
            scan.labels.iter().for_each(|l| labels.extend_from_slice(&l.to_le_bytes()));
            write_atomically(&dir.join("velodyne").join(format!("{frame:06}.bin")), &points)?;
            write_atomically(&dir.join("labels").join(format!("{frame:06}.label")), &labels)?;
            progress();
            Ok((scan.len() as u64, points.len() + labels.len()))
        })
        .collect::<Result<_>>()?;
    summary.clouds = written.len();
    for (points, bytes) in written {
        summary.points += points;
        summary.files += 2;
        summary.bytes += bytes as u64;
    }
    Ok(summary)
}

/// A synthetic S3DIS.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct S3disSynth {
    /// Rooms in all, dealt to Area_1, Area_5, Area_2, Area_3, Area_4, Area_6 in turn.
    pub rooms: usize,
    /// Points per room; `None` draws each in [`DEFAULT_ROOM_POINTS`].
    pub points_per_room: Option<usize>,
    /// Seed of the rooms (room `i` is `RoomGenerator.room(seed, i)`).
    pub seed: u64,
}

/// One room to write.
#[derive(Clone, Debug, PartialEq)]
pub struct RoomPlan {
    /// Index in the generator's stream.
    pub index: u64,
    /// `Area_k/<kind>_<n>`.
    pub name: String,
    /// Points.
    pub points: usize,
    /// Added to the generated x and y: the room's place in its area.
    pub offset: [f32; 2],
}

/// The rooms `spec` writes: names, sizes and places, decided before any is generated.
pub fn plan_rooms(spec: &S3disSynth) -> Vec<RoomPlan> {
    let mut numbers = std::collections::BTreeMap::<(u32, &str), usize>::new();
    let mut per_area = [0usize; 7];
    (0..spec.rooms as u64)
        .map(|index| {
            let mut rng = SplitMix64::new(spec.seed ^ (index + 1).wrapping_mul(0xA24B_AED4_963E_E407));
            let area = AREA_ORDER[index as usize % AREA_ORDER.len()];
            let draw = rng.uniform();
            let mut cumulative = 0.0;
            let kind = ROOM_KINDS.iter().find(|(_, p)| {
                cumulative += p;
                draw < cumulative
            });
            let kind = kind.map_or("office", |k| k.0);
            let number = numbers.entry((area, kind)).or_default();
            *number += 1;
            let (low, high) = DEFAULT_ROOM_POINTS;
            let points = spec.points_per_room.unwrap_or_else(|| low + rng.below(high - low + 1));
            let slot = per_area[area as usize];
            per_area[area as usize] += 1;
            let offset = [(slot % 5) as f32 * ROOM_PITCH, (slot / 5) as f32 * ROOM_PITCH];
            RoomPlan { index, name: format!("Area_{area}/{kind}_{number}"), points, offset }
        })
        .collect()
}

/// Writes `spec`'s rooms under `out/Stanford3dDataset_v1.2_Aligned_Version/`, calling
/// `progress` after each.
///
/// # Errors
/// A non-empty `out`, a room of no points, or a file that cannot be written (naming it).
pub fn write_synthetic_s3dis(out: &Path, spec: &S3disSynth, progress: &(dyn Fn() + Sync)) -> Result<SynthSummary> {
    if spec.points_per_room == Some(0) {
        return Err(PccnError::Unsupported("a room needs at least one point".into()));
    }
    prepare_out(out)?;
    let root = out.join(S3DIS_RELEASE);
    let plans = plan_rooms(spec);
    let mut summary = SynthSummary::default();
    for area in 1..=6 {
        let rooms = plans.iter().filter(|p| p.name.starts_with(&format!("Area_{area}/"))).count();
        summary.folders.push((format!("Area_{area}"), rooms));
    }
    // One room is written (formatted in parallel) while the next is generated (the generator
    // runs on one thread); a 2 M-point room takes about 250 MB.
    let generate = |plan: &RoomPlan| RoomGenerator { points_per_room: plan.points }.room(spec.seed, plan.index);
    let mut next = plans.first().map(generate);
    for (k, plan) in plans.iter().enumerate() {
        let cloud = next.take().expect("generated ahead");
        let written;
        (written, next) = rayon::join(|| write_room(&root, plan, &cloud, &mut summary), || plans.get(k + 1).map(generate));
        written?;
        progress();
    }
    Ok(summary)
}

/// Writes `cloud`, the room `plan` describes.
fn write_room(root: &Path, plan: &RoomPlan, cloud: &SegmentationCloud, summary: &mut SynthSummary) -> Result<()> {
    let n = cloud.len();
    // Objects: floors and ceilings whole, everything else cut by a coarse grid, in (class, cell)
    // order; each object's points in generation order (a counting sort).
    let whole = ["floor", "ceiling"].map(|name| INDOOR_CLASSES.iter().position(|c| c.name == name));
    let keys: Vec<(u32, i32, i32)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let class = cloud.labels[i];
            if whole.contains(&Some(class as usize)) {
                return (class, 0, 0);
            }
            let cell = |v: f32| (v / OBJECT_GRID).floor() as i32;
            (class, cell(cloud.positions[i * 3]), cell(cloud.positions[i * 3 + 1]))
        })
        .collect();
    let distinct: Vec<(u32, i32, i32)> = keys
        .par_iter()
        .fold(BTreeSet::new, |mut set, key| {
            set.insert(*key);
            set
        })
        .reduce(BTreeSet::new, |mut a, b| {
            a.extend(b);
            a
        })
        .into_iter()
        .collect();
    let ids: Vec<u32> = keys.par_iter().map(|key| distinct.binary_search(key).expect("a listed key") as u32).collect();
    let mut starts = vec![0usize; distinct.len() + 1];
    ids.iter().for_each(|&id| starts[id as usize + 1] += 1);
    (1..starts.len()).for_each(|k| starts[k] += starts[k - 1]);
    let mut next = starts.clone();
    let mut order = vec![0u32; n];
    for (i, &id) in ids.iter().enumerate() {
        order[next[id as usize]] = i as u32;
        next[id as usize] += 1;
    }
    let mut per_class = [0usize; INDOOR_CLASSES.len()];
    let objects: Vec<(String, std::ops::Range<usize>)> = distinct
        .iter()
        .enumerate()
        .map(|(id, &(class, _, _))| {
            per_class[class as usize] += 1;
            (format!("{}_{}.txt", INDOOR_CLASSES[class as usize].name, per_class[class as usize]), starts[id]..starts[id + 1])
        })
        .collect();

    let rgb = |i: usize| {
        let colour = &cloud.features[i * cloud.feature_dim + 3..i * cloud.feature_dim + 6];
        [0, 1, 2].map(|c| (colour[c] * 255.0).round().clamp(0.0, 255.0) as u8)
    };
    let texts: Vec<Vec<u8>> = objects
        .par_iter()
        .map(|(_, range)| {
            let parts: Vec<Vec<u8>> = order[range.clone()]
                .par_chunks(1 << 15)
                .map(|chunk| {
                    let mut text = Vec::with_capacity(chunk.len() * 34);
                    for &i in chunk {
                        let i = i as usize;
                        let p = &cloud.positions[i * 3..i * 3 + 3];
                        push_line(&mut text, [p[0] + plan.offset[0], p[1] + plan.offset[1], p[2]], rgb(i));
                    }
                    text
                })
                .collect();
            parts.concat()
        })
        .collect();

    let dir = root.join(&plan.name);
    let annotations = dir.join("Annotations");
    create_dir(&annotations)?;
    objects.par_iter().zip(&texts).try_for_each(|((file, _), text)| write_atomically(&annotations.join(file), text))?;
    let room = texts.concat();
    let room_name = plan.name.rsplit('/').next().unwrap_or(&plan.name);
    write_atomically(&dir.join(format!("{room_name}.txt")), &room)?;
    texts.iter().for_each(|t| summary.add_file(t.len()));
    summary.add_file(room.len());
    summary.clouds += 1;
    summary.points += n as u64;
    Ok(())
}

/// The numbers of sequence folder names (`08` is 8).
fn sequence_numbers(sequences: &[String]) -> Result<Vec<u32>> {
    if sequences.is_empty() {
        return Err(PccnError::Unsupported("no sequence to write the scans into".into()));
    }
    let mut numbers = Vec::with_capacity(sequences.len());
    for (i, name) in sequences.iter().enumerate() {
        if name.is_empty() || name.len() > 4 || !name.bytes().all(|b| b.is_ascii_digit()) {
            return Err(PccnError::Unsupported(format!("sequence `{name}`: SemanticKITTI names sequences by number, like `08`")));
        }
        if sequences[..i].contains(name) {
            return Err(PccnError::Unsupported(format!("sequence `{name}` is listed twice")));
        }
        numbers.push(name.parse().expect("at most four digits"));
    }
    Ok(numbers)
}

/// `poses.txt` line of a camera `x` metres ahead of frame 0's (camera z is velodyne x).
fn pose_line(x: f32) -> String {
    let m = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, x as f64];
    m.iter().map(|&v| sci(v, 6)).collect::<Vec<_>>().join(" ") + "\n"
}

/// `calib.txt`: KITTI's camera matrices (sequence 00's focal length and centre) and `Tr`, the
/// velodyne-to-camera axes (camera x right = -y, y down = -z, z forward = x).
fn calib_text() -> String {
    let (f, cx, cy, baseline) = (718.856, 607.1928, 185.2157, 0.54);
    let camera = |tx: f64| [f, 0.0, cx, tx, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0];
    let tr = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    let line = |name: &str, m: [f64; 12]| format!("{name}: {}\n", m.iter().map(|&v| sci(v, 12)).collect::<Vec<_>>().join(" "));
    let (left, right) = (camera(0.0), camera(-f * baseline));
    [("P0", left), ("P1", right), ("P2", left), ("P3", right), ("Tr", tr)].map(|(name, m)| line(name, m)).concat()
}

/// Appends one S3DIS line, `x y z r g b`.
fn push_line(out: &mut Vec<u8>, xyz: [f32; 3], rgb: [u8; 3]) {
    push_fixed3(out, xyz[0]);
    for v in &xyz[1..] {
        out.push(b' ');
        push_fixed3(out, *v);
    }
    for c in rgb {
        out.push(b' ');
        push_uint(out, c as u64);
    }
    out.push(b'\n');
}

/// Appends `v` with three decimals (`-15.609`), as S3DIS writes coordinates; no `-0.000`.
fn push_fixed3(out: &mut Vec<u8>, v: f32) {
    // Exact (an f32 times 1000 fits an f64's mantissa), ties to even like `format!("{v:.3}")`.
    let milli = (v as f64 * 1000.0).round_ties_even() as i64;
    let (mut whole, frac) = (milli.unsigned_abs() / 1000, milli.unsigned_abs() % 1000);
    let mut text = [0u8; 24];
    let mut at = text.len() - 4;
    text[at..].copy_from_slice(&[b'.', b'0' + (frac / 100) as u8, b'0' + (frac / 10 % 10) as u8, b'0' + (frac % 10) as u8]);
    loop {
        at -= 1;
        text[at] = b'0' + (whole % 10) as u8;
        whole /= 10;
        if whole == 0 {
            break;
        }
    }
    if milli < 0 {
        at -= 1;
        text[at] = b'-';
    }
    out.extend_from_slice(&text[at..]);
}

fn push_uint(out: &mut Vec<u8>, mut v: u64) {
    let mut digits = [0u8; 20];
    let mut at = digits.len();
    loop {
        at -= 1;
        digits[at] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend_from_slice(&digits[at..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinates_are_written_like_format_with_three_decimals() {
        let mut rng = SplitMix64::new(1);
        for _ in 0..20_000 {
            let v = rng.uniform_in(-60.0, 60.0) * if rng.uniform() < 0.1 { 0.001 } else { 1.0 };
            let mut text = Vec::new();
            push_fixed3(&mut text, v);
            let expected = format!("{v:.3}");
            let expected = if expected == "-0.000" { "0.000".to_string() } else { expected };
            assert_eq!(String::from_utf8(text).unwrap(), expected, "{v}");
        }
        let mut text = Vec::new();
        for v in [-15.609f32, 0.0, 1.5, 1234.5678, -0.0004] {
            push_fixed3(&mut text, v);
            text.push(b' ');
        }
        push_uint(&mut text, 255);
        push_uint(&mut text, 0);
        assert_eq!(String::from_utf8(text).unwrap(), "-15.609 0.000 1.500 1234.568 0.000 2550");
    }

    #[test]
    fn sequence_names_are_numbers() {
        let names = |s: &[&str]| s.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(sequence_numbers(&names(&["00", "08", "21"])).unwrap(), vec![0, 8, 21]);
        assert!(sequence_numbers(&names(&["0a"])).unwrap_err().to_string().contains("`0a`"));
        assert!(sequence_numbers(&names(&["08", "08"])).unwrap_err().to_string().contains("twice"));
        assert!(sequence_numbers(&[]).is_err());
    }

    #[test]
    fn rooms_are_dealt_to_every_area_and_named_like_s3dis() {
        let plans = plan_rooms(&S3disSynth { rooms: 14, points_per_room: None, seed: 2 });
        assert!(plans[0].name.starts_with("Area_1/") && plans[1].name.starts_with("Area_5/"), "{plans:?}");
        for area in 1..=6 {
            assert!(plans.iter().any(|p| p.name.starts_with(&format!("Area_{area}/"))));
        }
        let mut names: Vec<&str> = plans.iter().map(|p| p.name.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 14, "names are unique");
        assert!(plans.iter().all(|p| (500_000..=2_000_000).contains(&p.points)));
        assert!(plans.iter().any(|p| p.points != plans[0].points));
        let kind = |p: &RoomPlan| p.name.split('/').nth(1).unwrap().rsplit_once('_').unwrap().0.to_string();
        assert!(plans.iter().all(|p| ROOM_KINDS.iter().any(|(k, _)| *k == kind(p))), "{plans:?}");
        assert_eq!(plan_rooms(&S3disSynth { rooms: 14, points_per_room: None, seed: 2 }), plans);
        // Rooms of one area do not overlap.
        assert_eq!(plans[6].offset, [ROOM_PITCH, 0.0], "{:?}", plans[6]);
    }
}
