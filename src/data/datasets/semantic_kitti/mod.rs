//! `SemanticKitti(...)`: lidar scans with per-point labels, `sequences/NN/{velodyne,labels}`;
//! the public stand-in for the paper's driving data.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod class_map;
mod scan_file;
mod scan_source;

use std::sync::Arc;

pub use class_map::{ClassMap, DrivingClassMap};
pub use scan_file::{LidarScan, read_scan};
pub use scan_source::{LidarScanSource, SCAN_FEATURES};

use crate::config::{ConfigCheck, ConfigError, CropBox};
use crate::data::cloud_index::CloudIndex;
use crate::data::cloud_source::{CloudEntry, CloudSource};
use crate::data::point_recipe::PointRecipe;
use crate::data::segmentation_splits::{SegmentationSplits, TestProtocol, index_entries};
use crate::data::task_data::{DatasetConfig, SegmentationData, TaskData};
use crate::error::{PccnError, Result};
use crate::io::sorted_entries;
use crate::viz::PictureStyle;

/// `SemanticKitti(root: "...", class_map: Paper7, crop: PaperCrop)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SemanticKittiDataset {
    /// The folder holding `sequences`.
    pub root: PathBuf,
    /// How raw label ids become training classes.
    #[serde(default)]
    pub class_map: DrivingClassMap,
    /// Scans to train on; default: the benchmark's training sequences 00-07 and 09 (sequence
    /// 10 is the default validation split).
    #[serde(default)]
    pub train: Option<Vec<ScanRange>>,
    /// Scans validated on after every epoch (and that pick the best checkpoint); default: every
    /// 10th scan of sequence 10, which is left out of training. Never the test split.
    #[serde(default)]
    pub val: Option<Vec<ScanRange>>,
    /// Scans for `pccn-eval --split test`; default: sequence 08 (the labelled hold-out).
    #[serde(default)]
    pub test: Option<Vec<ScanRange>>,
    /// The paper's test protocol: it scores 10 frames sampled from each test snippet. When set,
    /// `pccn-eval` scores every scan of `test` and reports, beside those numbers, the metrics
    /// of this many scans of each snippet (evenly spaced, always the same ones) as the paper's
    /// protocol. `None` (the default): every scan only.
    #[serde(default)]
    pub test_frames_per_sequence: Option<usize>,
    /// Length of a test snippet in scans: each range of `test` is cut into snippets of this many
    /// consecutive scans (the last one of a range shorter), which `test_frames_per_sequence`
    /// samples. `None`: each range is one snippet.
    #[serde(default)]
    pub test_snippet_scans: Option<usize>,
    /// Keep only the points inside this box (velodyne frame, metres) in training examples.
    /// Validation and test score every point of a scan: a model with a voxel grid gives the
    /// points outside its grid the prediction of the grid's nearest border cell (as it does on
    /// a user's file), and `pccn-eval` reports how many there are. `PaperCrop` is the box the
    /// paper gives for the 3D-FCN's grid; cropping the other models' training scans to it is
    /// our choice.
    #[serde(default)]
    pub crop: Option<CropBox>,
    /// Where the dataset index (point counts and class histograms per scan) is cached (default
    /// `checkpoints/cache/semantic_kitti`).
    #[serde(default)]
    pub cache: Option<PathBuf>,
}

/// Scans `first..=last` of one sequence (all of them when both are absent).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanRange {
    /// The sequence folder name, `"00"` .. `"21"`.
    pub sequence: String,
    /// First scan (default: the first).
    #[serde(default)]
    pub first: Option<usize>,
    /// Last scan, inclusive (default: the last).
    #[serde(default)]
    pub last: Option<usize>,
    /// Only every this many-th scan of the range (frame numbers divisible by it); default 1.
    #[serde(default)]
    pub every: Option<usize>,
}

impl DatasetConfig for SemanticKittiDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Segmentation(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        for (name, ranges) in [("train", &self.train), ("val", &self.val), ("test", &self.test)] {
            let every = ranges.iter().flatten().find_map(|r| r.every.filter(|e| *e == 0));
            check.require(every.is_none(), &["dataset", name, "every"], || "must be at least 1".to_string())?;
        }
        check.require(self.test_frames_per_sequence != Some(0), &["dataset", "test_frames_per_sequence"], || {
            "must be at least 1 (or None: every scan)".to_string()
        })?;
        check.require(self.test_snippet_scans != Some(0), &["dataset", "test_snippet_scans"], || {
            "must be at least 1 (or None: each range of test is one snippet)".to_string()
        })?;
        check.data_folder(
            &self.root,
            |r| r.join("sequences").is_dir(),
            "sequences/NN/velodyne/*.bin and sequences/NN/labels/*.label",
            "the SemanticKITTI site (labels) and the KITTI odometry benchmark (velodyne scans)",
        )
    }

    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String> {
        self.root = root;
        Ok(())
    }
}

impl SegmentationData for SemanticKittiDataset {
    fn class_names(&self) -> Vec<String> {
        self.class_map.class_map().names.iter().map(|n| n.to_string()).collect()
    }

    fn recipe(&self) -> PointRecipe {
        PointRecipe::lidar(self.crop)
    }

    fn picture_style(&self) -> PictureStyle {
        match self.class_map {
            DrivingClassMap::Paper7 => PictureStyle::DrivingPaper7,
            DrivingClassMap::SemanticKitti19 => PictureStyle::Driving,
        }
    }

    fn list(&self) -> Result<SegmentationSplits> {
        let cache = self.cache.clone().unwrap_or_else(|| PathBuf::from("checkpoints/cache/semantic_kitti"));
        let mut index = CloudIndex::open(&cache.join("index.json"));
        let standard = |sequences: &[&str], every: Option<usize>| -> Vec<ScanRange> {
            sequences.iter().map(|s| ScanRange { sequence: s.to_string(), first: None, last: None, every }).collect()
        };
        let ranges = [
            self.train.clone().unwrap_or_else(|| standard(&["00", "01", "02", "03", "04", "05", "06", "07", "09"], None)),
            self.val.clone().unwrap_or_else(|| standard(&["10"], Some(10))),
            self.test.clone().unwrap_or_else(|| standard(&["08"], None)),
        ];
        let class_map = self.class_map;
        let classes = self.class_map.class_map().names.len();
        let mut splits: Vec<Vec<CloudEntry>> = Vec::new();
        let mut protocol_scans = Vec::new();
        for (split, split_ranges) in ["train", "val", "test"].into_iter().zip(&ranges) {
            // The crop shapes training examples only; validation and test score whole scans.
            let crop = if split == "train" { self.crop } else { None };
            let mut sources: Vec<(String, Arc<dyn CloudSource>)> = Vec::new();
            for range in split_ranges {
                let scans = scans_in(&self.root, range, split)?;
                if let ("test", Some(frames)) = (split, self.test_frames_per_sequence) {
                    let snippet = self.test_snippet_scans.unwrap_or(scans.len()).max(1);
                    for (start, chunk) in (0..scans.len()).step_by(snippet).map(|a| (a, &scans[a..scans.len().min(a + snippet)])) {
                        protocol_scans.extend(evenly_spaced(chunk.len(), frames).into_iter().map(|i| sources.len() + start + i));
                    }
                }
                for (frame, velodyne, label) in scans {
                    let name = format!("seq{}_{frame:06}", range.sequence);
                    sources.push((name, Arc::new(LidarScanSource { velodyne, label, class_map, crop })));
                }
            }
            splits.push(index_entries(&mut index, sources, classes)?);
        }
        let [train, val, test] = <[Vec<CloudEntry>; 3]>::try_from(splits).expect("three splits");
        let test_protocol = self.test_frames_per_sequence.map(|frames| TestProtocol {
            description: match self.test_snippet_scans {
                Some(snippet) => format!("the paper's protocol: {frames} scans of each {snippet}-scan snippet of the test ranges"),
                None => format!("the paper's protocol: {frames} scans of each test range"),
            },
            clouds: protocol_scans,
        });
        Ok(SegmentationSplits {
            train,
            val,
            test,
            test_protocol,
            class_names: self.class_names(),
            feature_dim: self.recipe().feature_dim(),
        })
    }
}

/// `count` indices of `0..len`, evenly spaced from the first (`i * len / count`), in order;
/// all of them when there are no more than `count`.
fn evenly_spaced(len: usize, count: usize) -> Vec<usize> {
    if len <= count {
        return (0..len).collect();
    }
    (0..count).map(|i| i * len / count).collect()
}

/// `(frame, velodyne file, label file)` of every scan of `range` (of the split `split`), in
/// frame order.
fn scans_in(root: &Path, range: &ScanRange, split: &str) -> Result<Vec<(usize, PathBuf, PathBuf)>> {
    let sequence = root.join("sequences").join(&range.sequence);
    if !sequence.join("velodyne").is_dir() {
        return Err(PccnError::format(
            &sequence,
            format!(
                "the {split} split names sequence {}, but it has no velodyne folder (set dataset.{split} to the sequences you have)",
                range.sequence
            ),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evenly_spaced_frames_start_at_the_first_and_cover_the_range() {
        assert_eq!(evenly_spaced(101, 10), [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]);
        assert_eq!(evenly_spaced(25, 10), [0, 2, 5, 7, 10, 12, 15, 17, 20, 22]);
        assert_eq!(evenly_spaced(7, 10), [0, 1, 2, 3, 4, 5, 6], "all of a short snippet");
        assert_eq!(evenly_spaced(3, 1), [0]);
    }

    /// A sequence folder of `scans` scans of two points each: one at the origin, one 100 m ahead
    /// (outside the paper's crop), both labelled car (raw id 10).
    fn write_sequence(root: &Path, sequence: &str, scans: usize) {
        let dir = root.join("sequences").join(sequence);
        std::fs::create_dir_all(dir.join("velodyne")).unwrap();
        std::fs::create_dir_all(dir.join("labels")).unwrap();
        let points: [f32; 8] = [0.0, 0.0, 0.0, 0.5, 100.0, 0.0, 0.0, 0.5];
        let bytes: Vec<u8> = points.iter().flat_map(|v| v.to_le_bytes()).collect();
        let labels: Vec<u8> = [10u32, 10].iter().flat_map(|v| v.to_le_bytes()).collect();
        for scan in 0..scans {
            std::fs::write(dir.join("velodyne").join(format!("{scan:06}.bin")), &bytes).unwrap();
            std::fs::write(dir.join("labels").join(format!("{scan:06}.label")), &labels).unwrap();
        }
    }

    #[test]
    fn the_test_protocol_samples_each_snippet_and_test_scans_keep_every_point() {
        let root = std::env::temp_dir().join(format!("pccn-kitti-protocol-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        write_sequence(&root, "00", 2);
        write_sequence(&root, "08", 7);
        let range = |sequence: &str| Some(vec![ScanRange { sequence: sequence.into(), first: None, last: None, every: None }]);
        let dataset = SemanticKittiDataset {
            root: root.clone(),
            class_map: DrivingClassMap::Paper7,
            train: range("00"),
            val: range("00"),
            test: range("08"),
            test_frames_per_sequence: Some(2),
            test_snippet_scans: Some(3),
            crop: Some(CropBox::PaperCrop),
            cache: Some(root.join("cache")),
        };
        let listed = dataset.list().unwrap();
        assert_eq!(listed.test.len(), 7, "the test split holds every scan");
        let protocol = listed.test_protocol.expect("a protocol");
        // Snippets 0-2, 3-5 and 6: two scans of each, one of the short last one.
        assert_eq!(protocol.clouds, [0, 1, 3, 4, 6]);
        assert!(protocol.description.contains("3-scan snippet"), "{}", protocol.description);
        assert_eq!(listed.train[0].points, 1, "training scans are cropped");
        assert_eq!(listed.val[0].points, 2, "validation scores every point");
        assert_eq!(listed.test[0].points, 2, "test scores every point");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
