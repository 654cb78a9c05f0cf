//! The clouds of a segmentation experiment, listed (not read): training, validation and test
//! entries with their point counts and class histograms from the dataset index.

use std::path::{Path, PathBuf};

use super::cloud_index::{CloudIndex, IndexRequest, file_fingerprint, histogram_of};
use super::cloud_source::{CloudEntry, CloudSource, S3DIS_FEATURES, SCAN_FEATURES};
use super::folder_dataset::cloud_name;
use super::indoor_classes::INDOOR_CLASSES;
use super::s3dis::room_name;
use super::s3dis_cache::source_fingerprint;
use super::splits::Split;
use super::synthetic_rooms::ROOM_FEATURES;
use crate::config::{DatasetSpec, Experiment, ScanRange};
use crate::error::{PccnError, Result};
use crate::io::sorted_entries;

/// The listed clouds of a segmentation dataset.
#[derive(Clone, Debug)]
pub struct SegmentationDataset {
    /// Training clouds.
    pub train: Vec<CloudEntry>,
    /// Validation clouds (never the test clouds).
    pub val: Vec<CloudEntry>,
    /// Test clouds.
    pub test: Vec<CloudEntry>,
    /// Class names, in label order.
    pub class_names: Vec<String>,
    /// Features per point.
    pub feature_dim: usize,
}

impl SegmentationDataset {
    /// The clouds of `split`.
    pub fn get(&self, split: Split) -> &[CloudEntry] {
        match split {
            Split::Train => &self.train,
            Split::Val => &self.val,
            Split::Test => &self.test,
        }
    }

    /// Points per class over the clouds of `split`.
    pub fn histogram(&self, split: Split) -> Vec<u64> {
        let mut total = vec![0u64; self.class_names.len()];
        for entry in self.get(split) {
            for (t, h) in total.iter_mut().zip(&entry.histogram) {
                *t += h;
            }
        }
        total
    }
}

/// Lists the clouds of `experiment`'s segmentation dataset: stats its files and reads the
/// dataset index, counting (reading) only the clouds the index does not know yet.
pub fn list_segmentation(experiment: &Experiment) -> Result<SegmentationDataset> {
    let classes = experiment.classes();
    match &experiment.spec().dataset {
        DatasetSpec::SyntheticRooms { train_rooms, val_rooms, test_rooms, points_per_room, seed } => {
            // Three streams of one generator: the splits never share a room.
            let mut index = CloudIndex::in_memory();
            let mut split = |stream: u64, count: usize| -> Result<Vec<CloudEntry>> {
                let sources: Vec<(String, CloudSource)> = (0..count as u64)
                    .map(|i| (format!("room_s{stream}_{i:04}"), CloudSource::GeneratedRoom { points: *points_per_room, seed: stream, index: i }))
                    .collect();
                entries(&mut index, sources, |_| Ok(0), classes)
            };
            let base = seed.wrapping_mul(3);
            Ok(SegmentationDataset {
                train: split(base, *train_rooms)?,
                val: split(base + 1, *val_rooms)?,
                test: split(base + 2, *test_rooms)?,
                class_names: INDOOR_CLASSES.iter().map(|c| c.name.to_string()).collect(),
                feature_dim: ROOM_FEATURES,
            })
        }
        DatasetSpec::S3dis { root, test_area, val_rooms, skip_bad_lines, cache, test_area_cut } => {
            let cache = cache.clone().unwrap_or_else(|| PathBuf::from("checkpoints/cache/s3dis"));
            let mut index = CloudIndex::open(&cache.join("index.json"));
            let (mut train, mut val, mut test) = (Vec::new(), Vec::new(), Vec::new());
            let mut unknown_val: Vec<&String> = val_rooms.iter().collect();
            for area in sorted_entries(root)?.into_iter().filter(|p| p.is_dir()) {
                let area_name = area.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                if !area_name.starts_with("Area_") {
                    continue;
                }
                let is_test = area_name == format!("Area_{test_area}");
                for room in sorted_entries(&area)?.into_iter().filter(|p| p.join("Annotations").is_dir()) {
                    let name = room_name(&room);
                    let source = |part| CloudSource::S3disRoom { room: room.clone(), cache: cache.clone(), skip_bad_lines: *skip_bad_lines, part };
                    let label = name.replace('/', "_");
                    match (is_test, test_area_cut) {
                        (true, Some(cut)) => {
                            train.push((format!("{label}_train"), source(Some((*cut, true)))));
                            test.push((format!("{label}_test"), source(Some((*cut, false)))));
                        }
                        (true, None) => test.push((label, source(None))),
                        (false, _) if val_rooms.contains(&name) => {
                            unknown_val.retain(|v| **v != name);
                            val.push((label, source(None)));
                        }
                        (false, _) => train.push((label, source(None))),
                    }
                }
            }
            if let Some(missing) = unknown_val.first() {
                return Err(PccnError::format(root, format!("val_rooms names {missing}, which is not a room of a training area")));
            }
            if train.is_empty() || test.is_empty() {
                return Err(PccnError::format(
                    root,
                    format!("needs rooms in Area_{test_area} (test) and in at least one other area (training), or test_area_cut"),
                ));
            }
            let fingerprint = |source: &CloudSource| match source {
                CloudSource::S3disRoom { room, skip_bad_lines, part, .. } => {
                    let recipe = format!("s3dis {skip_bad_lines} {part:?}");
                    Ok(source_fingerprint(room)? ^ file_fingerprint(&[], &recipe)?)
                }
                _ => Ok(0),
            };
            Ok(SegmentationDataset {
                train: entries(&mut index, train, fingerprint, classes)?,
                val: entries(&mut index, val, fingerprint, classes)?,
                test: entries(&mut index, test, fingerprint, classes)?,
                class_names: INDOOR_CLASSES.iter().map(|c| c.name.to_string()).collect(),
                feature_dim: S3DIS_FEATURES,
            })
        }
        DatasetSpec::SemanticKitti { root, class_map, train, val, test, crop, cache } => {
            let cache = cache.clone().unwrap_or_else(|| PathBuf::from("checkpoints/cache/semantic_kitti"));
            let mut index = CloudIndex::open(&cache.join("index.json"));
            let standard = |sequences: &[&str], every: Option<usize>| -> Vec<ScanRange> {
                sequences.iter().map(|s| ScanRange { sequence: s.to_string(), first: None, last: None, every }).collect()
            };
            let ranges = [
                train.clone().unwrap_or_else(|| standard(&["00", "01", "02", "03", "04", "05", "06", "07", "09"], None)),
                val.clone().unwrap_or_else(|| standard(&["10"], Some(10))),
                test.clone().unwrap_or_else(|| standard(&["08"], None)),
            ];
            let recipe = format!("semantic-kitti {class_map:?} {crop:?}");
            let fingerprint = |source: &CloudSource| match source {
                CloudSource::LidarScan { velodyne, label, .. } => file_fingerprint(&[velodyne, label], &recipe),
                _ => Ok(0),
            };
            let mut splits = Vec::new();
            for (split, split_ranges) in ["train", "val", "test"].into_iter().zip(&ranges) {
                let mut sources = Vec::new();
                for range in split_ranges {
                    for (frame, velodyne, label) in scans_in(root, range, split)? {
                        let name = format!("seq{}_{frame:06}", range.sequence);
                        sources.push((name, CloudSource::LidarScan { velodyne, label, class_map: *class_map, crop: *crop }));
                    }
                }
                splits.push(entries(&mut index, sources, fingerprint, classes)?);
            }
            let [train, val, test] = <[Vec<CloudEntry>; 3]>::try_from(splits).expect("three splits");
            Ok(SegmentationDataset { train, val, test, class_names: class_map.class_map().names.iter().map(|n| n.to_string()).collect(), feature_dim: SCAN_FEATURES })
        }
        DatasetSpec::Folder(folder) => {
            let mut index = folder.open_index();
            let mut splits = Vec::new();
            for split in ["train", "val", "test"] {
                let sources = folder
                    .files(split)?
                    .into_iter()
                    .map(|path| (cloud_name(&folder.root, &path), CloudSource::File(folder.cloud(path))))
                    .collect();
                let fingerprint = |source: &CloudSource| match source {
                    CloudSource::File(file) => file.fingerprint(),
                    _ => Ok(0),
                };
                splits.push(entries(&mut index, sources, fingerprint, classes)?);
            }
            let [train, val, test] = <[Vec<CloudEntry>; 3]>::try_from(splits).expect("three splits");
            Ok(SegmentationDataset { train, val, test, class_names: folder.classes.clone(), feature_dim: folder.recipe().feature_dim() })
        }
        DatasetSpec::ModelNet40 { .. } | DatasetSpec::ShapeFolder(_) | DatasetSpec::SceneFlow { .. } => Err(PccnError::Unsupported(format!(
            "{}: a {} dataset is not a segmentation dataset",
            experiment.path().display(),
            experiment.spec().dataset.task()
        ))),
    }
}

/// The index entries of `sources`, counting the ones the index lacks.
fn entries(
    index: &mut CloudIndex,
    sources: Vec<(String, CloudSource)>,
    fingerprint: impl Fn(&CloudSource) -> Result<u64>,
    classes: usize,
) -> Result<Vec<CloudEntry>> {
    let mut requests = Vec::with_capacity(sources.len());
    for (name, source) in &sources {
        let key = match source {
            CloudSource::GeneratedRoom { .. } => name.clone(),
            CloudSource::S3disRoom { room, part, .. } => format!("{}{}", absolute(room).display(), part.map_or("", |(_, low)| if low { "#train" } else { "#test" })),
            CloudSource::LidarScan { velodyne, .. } => absolute(velodyne).display().to_string(),
            CloudSource::File(file) => absolute(&file.path).display().to_string(),
        };
        let count = move || -> Result<(u64, Vec<u64>)> {
            let cloud = source.read(name)?;
            Ok((cloud.len() as u64, histogram_of(&cloud.labels, classes)))
        };
        requests.push(IndexRequest { key, fingerprint: fingerprint(source)?, count });
    }
    let found = index.resolve(requests)?;
    Ok(sources
        .into_iter()
        .zip(found)
        .map(|((name, source), e)| CloudEntry { name, source, points: e.points, histogram: e.histogram })
        .collect())
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// `(frame, velodyne file, label file)` of every scan of `range` (of the split `split`), in
/// frame order.
fn scans_in(root: &Path, range: &ScanRange, split: &str) -> Result<Vec<(usize, PathBuf, PathBuf)>> {
    let sequence = root.join("sequences").join(&range.sequence);
    if !sequence.join("velodyne").is_dir() {
        return Err(PccnError::format(
            &sequence,
            format!("the {split} split names sequence {}, but it has no velodyne folder (set dataset.{split} to the sequences you have)", range.sequence),
        ));
    }
    let every = range.every.unwrap_or(1).max(1);
    let mut scans = Vec::new();
    for file in sorted_entries(&sequence.join("velodyne"))? {
        let Some(frame) = file.file_stem().and_then(|s| s.to_str()).and_then(|s| s.parse::<usize>().ok()) else { continue };
        if file.extension().is_none_or(|e| e != "bin")
            || range.first.is_some_and(|f| frame < f)
            || range.last.is_some_and(|l| frame > l)
            || frame % every != 0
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
