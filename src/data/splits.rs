//! The clouds of an experiment's dataset, split into training, validation and test.

use serde::{Deserialize, Serialize};

use super::indoor_classes::INDOOR_CLASSES;
use std::path::{Path, PathBuf};

use super::off_mesh::read_off;
use super::s3dis::{S3disRoom, read_s3dis_room};
use super::s3dis_cache::read_s3dis_room_cached;
use super::scene_flow::{FLOW_DEPTH_LIMIT, read_flow_pair};
use super::segmentation_batch::{FullCloud, SegmentationCloud, label_histogram};
use super::semantic_kitti::{ClassMap, read_scan};
use super::synthetic_rooms::generate_rooms;
use crate::config::{DatasetSpec, Experiment, ScanRange};
use crate::error::{PccnError, Result};
use crate::io::sorted_entries;

/// Which part of a dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// What the model is fitted on.
    Train,
    /// What is scored after every epoch (and picks the best checkpoint).
    Val,
    /// Held out for the final report.
    Test,
}

/// The labelled clouds of a segmentation dataset.
#[derive(Clone, Debug)]
pub struct SegmentationSplits {
    /// Training clouds.
    pub train: Vec<SegmentationCloud>,
    /// Validation clouds.
    pub val: Vec<SegmentationCloud>,
    /// Test clouds.
    pub test: Vec<SegmentationCloud>,
    /// Class names, in label order.
    pub class_names: Vec<&'static str>,
}

impl SegmentationSplits {
    /// The clouds of `split`.
    pub fn get(&self, split: Split) -> &[SegmentationCloud] {
        match split {
            Split::Train => &self.train,
            Split::Val => &self.val,
            Split::Test => &self.test,
        }
    }

    /// Features per point.
    pub fn feature_dim(&self) -> usize {
        self.train.first().or(self.test.first()).map_or(0, |c| c.feature_dim)
    }
}

/// Loads (or generates) the clouds of `experiment`'s dataset.
pub fn load_segmentation(experiment: &Experiment) -> Result<SegmentationSplits> {
    match &experiment.spec().dataset {
        DatasetSpec::SyntheticRooms { train_rooms, val_rooms, test_rooms, points_per_room, seed } => {
            // Three streams of one generator: the splits never share a room.
            Ok(SegmentationSplits {
                train: generate_rooms(*points_per_room, seed.wrapping_mul(3), *train_rooms),
                val: generate_rooms(*points_per_room, seed.wrapping_mul(3) + 1, *val_rooms),
                test: generate_rooms(*points_per_room, seed.wrapping_mul(3) + 2, *test_rooms),
                class_names: INDOOR_CLASSES.iter().map(|c| c.name).collect(),
            })
        }
        DatasetSpec::S3dis { root, test_area, points_per_cloud, skip_bad_lines, cache, test_area_cut } => {
            let cache = cache.clone().unwrap_or_else(|| PathBuf::from("checkpoints/cache/s3dis"));
            let (mut train, mut test) = (Vec::new(), Vec::new());
            for area in sorted_entries(root)?.into_iter().filter(|p| p.is_dir()) {
                let area_name = area.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                if !area_name.starts_with("Area_") {
                    continue;
                }
                let is_test = area_name == format!("Area_{test_area}");
                for room in sorted_entries(&area)?.into_iter().filter(|p| p.join("Annotations").is_dir()) {
                    let (parsed, _) = read_s3dis_room_cached(&room, &cache, *skip_bad_lines)?;
                    if !parsed.skipped.is_empty() {
                        eprintln!(
                            "warning: {}: skipped {} unreadable annotation lines (first: {} line {})",
                            parsed.name,
                            parsed.skipped.len(),
                            parsed.skipped[0].0.display(),
                            parsed.skipped[0].1
                        );
                    }
                    let seed = train.len() as u64 + test.len() as u64 + 1;
                    match (is_test, test_area_cut) {
                        (true, Some(cut)) => {
                            let (kept, held_out) = cut_room(&parsed, cut);
                            train.push(s3dis_cloud(&kept, *points_per_cloud, seed)?);
                            test.push(s3dis_cloud(&held_out, *points_per_cloud, seed + 1000)?);
                        }
                        (true, None) => test.push(s3dis_cloud(&parsed, *points_per_cloud, seed)?),
                        (false, _) => train.push(s3dis_cloud(&parsed, *points_per_cloud, seed)?),
                    }
                }
            }
            if train.is_empty() || test.is_empty() {
                return Err(PccnError::format(
                    root,
                    format!("needs rooms in Area_{test_area} (test) and in at least one other area (training), or test_area_cut"),
                ));
            }
            Ok(SegmentationSplits { train, val: vec![], test, class_names: INDOOR_CLASSES.iter().map(|c| c.name).collect() })
        }
        DatasetSpec::SemanticKitti { root, class_map, train, val, test, points_per_cloud, crop } => {
            let map = class_map.class_map();
            let standard = |sequences: &[&str]| -> Vec<ScanRange> {
                sequences.iter().map(|s| ScanRange { sequence: s.to_string(), first: None, last: None }).collect()
            };
            let train_ranges = train.clone().unwrap_or_else(|| standard(&["00", "01", "02", "03", "04", "05", "06", "07", "09", "10"]));
            let val_ranges = val.clone().unwrap_or_else(|| standard(&["08"]));
            let test_ranges = test.clone().unwrap_or_else(|| standard(&["08"]));
            let load = |ranges: &[ScanRange], salt: u64| -> Result<Vec<SegmentationCloud>> {
                let mut clouds = Vec::new();
                for range in ranges {
                    for (frame, velodyne, label) in scans_in(root, range)? {
                        let scan = read_scan(&velodyne, Some(&label))?;
                        let mut labels = map.apply(scan.semantic.as_deref().unwrap_or(&[]));
                        let mut points = scan.points;
                        if let Some(crop) = crop {
                            let keep: Vec<bool> = points.chunks_exact(4).map(|p| crop.contains(&p[..3])).collect();
                            points = points.chunks_exact(4).zip(&keep).filter(|(_, k)| **k).flat_map(|(p, _)| p.to_vec()).collect();
                            labels = labels.iter().zip(&keep).filter(|(_, k)| **k).map(|(l, _)| *l).collect();
                        }
                        let name = format!("seq{}_{frame:06}", range.sequence);
                        let seed = salt ^ (clouds.len() as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                        clouds.push(scan_cloud(name, &points, labels, *points_per_cloud, seed)?);
                    }
                }
                Ok(clouds)
            };
            Ok(SegmentationSplits {
                train: load(&train_ranges, 1)?,
                val: load(&val_ranges, 2)?,
                test: load(&test_ranges, 3)?,
                class_names: map.names.clone(),
            })
        }
        other => Err(PccnError::Unsupported(format!(
            "{}: {} is a {} dataset, not a segmentation dataset",
            experiment.path().display(),
            match other {
                DatasetSpec::ModelNet40 { .. } => "ModelNet40",
                _ => "scene flow",
            },
            other.task()
        ))),
    }
}

/// What an experiment would load: clouds, points and the class histogram per split. Reads
/// every file of a real dataset, so the first unreadable one is reported (as an error).
pub fn describe_dataset(experiment: &Experiment) -> Result<String> {
    let header = format!("{}: {}\n", experiment.path().display(), experiment.spec().name);
    let body = match &experiment.spec().dataset {
        DatasetSpec::SyntheticRooms { .. } => describe_segmentation(&load_segmentation(experiment)?),
        DatasetSpec::SemanticKitti { root, class_map, .. } => describe_semantic_kitti(root, &class_map.class_map())?,
        DatasetSpec::S3dis { root, test_area, .. } => describe_s3dis(root, *test_area)?,
        DatasetSpec::ModelNet40 { root, .. } => describe_modelnet(root)?,
        DatasetSpec::SceneFlow { root, .. } => describe_scene_flow(root)?,
    };
    Ok(header + &body)
}

fn describe_segmentation(splits: &SegmentationSplits) -> String {
    let mut out = format!("{} features per point\n", splits.feature_dim());
    for split in [Split::Train, Split::Val, Split::Test] {
        let clouds = splits.get(split);
        let histogram = label_histogram(clouds, splits.class_names.len());
        let points: usize = clouds.iter().map(|c| c.len()).sum();
        out += &format!("{split:?}: {} clouds, {points} points\n", clouds.len());
        out += &histogram_lines(&splits.class_names, &histogram, None);
    }
    out
}

fn histogram_lines(names: &[&str], counts: &[u64], ignored: Option<u64>) -> String {
    let mut out: String = names.iter().zip(counts).map(|(name, count)| format!("  {name:<14} {count}\n")).collect();
    if let Some(ignored) = ignored {
        out += &format!("  {:<14} {ignored}\n", "(ignored)");
    }
    out
}

fn describe_semantic_kitti(root: &Path, map: &ClassMap) -> Result<String> {
    let mut out = String::new();
    for sequence in sorted_entries(&root.join("sequences"))?.into_iter().filter(|p| p.is_dir()) {
        let (mut clouds, mut points, mut ignored) = (0usize, 0usize, 0u64);
        let mut histogram = vec![0u64; map.names.len()];
        let velodyne = sequence.join("velodyne");
        for scan in sorted_entries(&velodyne)?.into_iter().filter(|p| p.extension().is_some_and(|e| e == "bin")) {
            let label = sequence.join("labels").join(scan.with_extension("label").file_name().expect("a file name"));
            let scan = read_scan(&scan, label.is_file().then_some(label.as_path()))?;
            clouds += 1;
            points += scan.len();
            for class in map.apply(scan.semantic.as_deref().unwrap_or(&[])) {
                match histogram.get_mut(class as usize) {
                    Some(h) => *h += 1,
                    None => ignored += 1,
                }
            }
        }
        let name = sequence.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        out += &format!("sequence {name}: {clouds} scans, {points} points\n");
        out += &histogram_lines(&map.names, &histogram, Some(ignored));
    }
    Ok(out)
}

fn describe_s3dis(root: &Path, test_area: u8) -> Result<String> {
    let mut out = String::new();
    let names: Vec<&str> = INDOOR_CLASSES.iter().map(|c| c.name).collect();
    for area in sorted_entries(root)?.into_iter().filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("Area_"))) {
        let mut histogram = vec![0u64; names.len()];
        let (mut rooms, mut skipped) = (0usize, 0usize);
        for room in sorted_entries(&area)?.into_iter().filter(|p| p.join("Annotations").is_dir()) {
            let parsed = read_s3dis_room(&room, false)?;
            rooms += 1;
            skipped += parsed.skipped.len();
            for &l in &parsed.labels {
                histogram[l as usize] += 1;
            }
        }
        let area_name = area.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let role = if area_name == format!("Area_{test_area}") { "test" } else { "train" };
        let points: u64 = histogram.iter().sum();
        out += &format!("{area_name} ({role}): {rooms} rooms, {points} points, {skipped} lines skipped\n");
        out += &histogram_lines(&names, &histogram, None);
    }
    Ok(out)
}

fn describe_modelnet(root: &Path) -> Result<String> {
    let mut out = String::new();
    for class in sorted_entries(root)?.into_iter().filter(|p| p.is_dir()) {
        let mut counts = Vec::new();
        for split in ["train", "test"] {
            let dir = class.join(split);
            let mut meshes = 0;
            if dir.is_dir() {
                for file in sorted_entries(&dir)?.into_iter().filter(|p| p.extension().is_some_and(|e| e == "off")) {
                    read_off(&file)?;
                    meshes += 1;
                }
            }
            counts.push(meshes);
        }
        let name = class.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        out += &format!("  {name:<14} train {:>5}  test {:>5}\n", counts[0], counts[1]);
    }
    Ok(out)
}

fn describe_scene_flow(root: &Path) -> Result<String> {
    let (mut pairs, mut points) = (0usize, 0usize);
    for dir in sorted_entries(root)?.into_iter().filter(|p| p.join("pc1.npy").is_file()) {
        points += read_flow_pair(&dir)?.len();
        pairs += 1;
    }
    Ok(format!("{pairs} pairs, {points} points within {FLOW_DEPTH_LIMIT} m\n"))
}

/// `take` distinct indices of `0..n` drawn from `seed` (all of them, in order, when `take >= n`).
pub(crate) fn sample_indices(n: usize, take: usize, seed: u64) -> Vec<usize> {
    if take >= n {
        return (0..n).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = crate::rng::SplitMix64::new(seed);
    for i in 0..take {
        order.swap(i, i + rng.below(n - i));
    }
    order.truncate(take);
    order
}

/// A room cut across `cut.axis`: the points below `min + train_fraction * extent` (named
/// `<room>_train`) and the rest (`<room>_test`).
fn cut_room(room: &S3disRoom, cut: &crate::config::RoomCut) -> (S3disRoom, S3disRoom) {
    let axis = match cut.axis {
        crate::config::HorizontalAxis::X => 0,
        crate::config::HorizontalAxis::Y => 1,
    };
    let coordinate = |i: usize| room.positions[i * 3 + axis];
    let (lo, hi) = (0..room.labels.len()).fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), i| (lo.min(coordinate(i)), hi.max(coordinate(i))));
    let at = lo + cut.train_fraction * (hi - lo);
    let part = |train: bool, suffix: &str| {
        let picked: Vec<usize> = (0..room.labels.len()).filter(|&i| (coordinate(i) < at) == train).collect();
        S3disRoom {
            name: format!("{}_{suffix}", room.name),
            positions: picked.iter().flat_map(|&i| room.positions[i * 3..i * 3 + 3].to_vec()).collect(),
            colours: picked.iter().flat_map(|&i| room.colours[i * 3..i * 3 + 3].to_vec()).collect(),
            labels: picked.iter().map(|&i| room.labels[i]).collect(),
            skipped: vec![],
        }
    };
    (part(true, "train"), part(false, "test"))
}

/// A room as the network sees it: `points` of its points drawn at random (all of them when it
/// has fewer), features `x - cx, y - cy, z - z_min, r, g, b`; every original point kept for
/// evaluation.
fn s3dis_cloud(room: &S3disRoom, points: usize, seed: u64) -> Result<SegmentationCloud> {
    let picked = sample_indices(room.labels.len(), points, seed);
    let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in room.positions.chunks_exact(3) {
        for a in 0..3 {
            min[a] = min[a].min(p[a]);
            max[a] = max[a].max(p[a]);
        }
    }
    let origin = [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0, min[2]];
    let mut cloud = SegmentationCloud {
        name: room.name.replace('/', "_"),
        positions: Vec::with_capacity(picked.len() * 3),
        features: Vec::with_capacity(picked.len() * 6),
        feature_dim: 6,
        xyz_feature_origin: Some(origin),
        labels: Vec::with_capacity(picked.len()),
        full: None,
    };
    for &i in &picked {
        let p = &room.positions[i * 3..i * 3 + 3];
        cloud.positions.extend_from_slice(p);
        cloud.features.extend((0..3).map(|a| p[a] - origin[a]));
        cloud.features.extend_from_slice(&room.colours[i * 3..i * 3 + 3]);
        cloud.labels.push(room.labels[i]);
    }
    let full = FullCloud::new(room.positions.clone(), room.labels.clone(), &cloud.positions)
        .map_err(|e| PccnError::format(&room.name, e.to_string()))?;
    cloud.full = Some(full);
    Ok(cloud)
}

/// A lidar scan as the network sees it: `points` of its points drawn at random, features
/// `x, y, z, intensity` in the sensor frame; every original point kept for evaluation.
fn scan_cloud(name: String, scan: &[f32], labels: Vec<u32>, points: usize, seed: u64) -> Result<SegmentationCloud> {
    let picked = sample_indices(labels.len(), points, seed);
    let all_positions: Vec<f32> = scan.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let positions: Vec<f32> = picked.iter().flat_map(|&i| all_positions[i * 3..i * 3 + 3].to_vec()).collect();
    let sampled_labels = picked.iter().map(|&i| labels[i]).collect();
    let full = FullCloud::new(all_positions, labels, &positions).map_err(|e| PccnError::format(&name, e.to_string()))?;
    Ok(SegmentationCloud {
        name,
        features: picked.iter().flat_map(|&i| scan[i * 4..i * 4 + 4].to_vec()).collect(),
        positions,
        feature_dim: 4,
        xyz_feature_origin: Some([0.0; 3]),
        labels: sampled_labels,
        full: Some(full),
    })
}

/// `(frame, velodyne file, label file)` of every scan of `range`, in frame order.
fn scans_in(root: &Path, range: &ScanRange) -> Result<Vec<(usize, PathBuf, PathBuf)>> {
    let sequence = root.join("sequences").join(&range.sequence);
    let mut scans = Vec::new();
    for file in sorted_entries(&sequence.join("velodyne"))? {
        let Some(frame) = file.file_stem().and_then(|s| s.to_str()).and_then(|s| s.parse::<usize>().ok()) else { continue };
        if file.extension().is_none_or(|e| e != "bin")
            || range.first.is_some_and(|f| frame < f)
            || range.last.is_some_and(|l| frame > l)
        {
            continue;
        }
        let label = sequence.join("labels").join(format!("{frame:06}.label"));
        if !label.is_file() {
            return Err(PccnError::format(&label, format!("missing: the scan {} has no label file", file.display())));
        }
        scans.push((frame, file, label));
    }
    if scans.is_empty() {
        return Err(PccnError::format(&sequence, format!("holds no scan in the range {range:?}")));
    }
    Ok(scans)
}
