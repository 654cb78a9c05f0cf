//! A segmentation dataset of the user's own point files: `ROOT/train`, `ROOT/val` and
//! `ROOT/test` folders (or explicit lists) of PLY, LAS/LAZ, text, `.npy` or KITTI `.bin` files,
//! one labelled cloud per file. Its RON payload, its checks, its listing and its reading.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Dataset, SegmentationData, TaskData};
use crate::config::{ConfigCheck, ConfigError, CropBox};
use crate::data::cloud_index::{CloudIndex, file_fingerprint};
use crate::data::cloud_source::{CloudEntry, CloudSource};
use crate::data::point_recipe::{PointFeature, PointRecipe, XyzOrigin};
use crate::data::segmentation_batch::SegmentationCloud;
use crate::data::segmentation_dataset::{SegmentationDataset, index_entries};
use crate::data::semantic_kitti::IGNORE_LABEL;
use crate::error::{PccnError, Result};
use crate::io::{PointFormat, ReadOptions, read_point_file, sorted_entries};
use crate::viz::PictureStyle;

/// `Folder(root: "...", features: [Xyz, Rgb], classes: [...], ...)` in an experiment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FolderDataset {
    /// The folder holding `train/`, `val/` and `test/` (those not listed explicitly).
    pub root: PathBuf,
    /// The files' format; default: each file's own, from its extension.
    #[serde(default)]
    pub format: Option<PointFormat>,
    /// Column names of `.npy` arrays and of text files without a header line.
    #[serde(default)]
    pub columns: Option<Vec<String>>,
    /// The network's input per point, in order.
    pub features: Vec<PointFeature>,
    /// Where the xyz features are measured from (default: the centre of each cloud's floor, as
    /// for S3DIS rooms; `AsRead` for scans in a sensor frame).
    #[serde(default)]
    pub xyz_origin: XyzOrigin,
    /// The field holding each point's class (CloudCompare's `scalar_label` is read as `label`).
    #[serde(default = "default_label")]
    pub label: String,
    /// Class names, in label order: label `i` is `classes[i]`.
    pub classes: Vec<String>,
    /// A label that marks unlabelled points: neither trained on nor scored.
    #[serde(default)]
    pub ignore_label: Option<u32>,
    /// Only the points inside this box (in the files' coordinates).
    #[serde(default)]
    pub crop: Option<CropBox>,
    /// Explicit training files instead of `ROOT/train` (relative to `root`).
    #[serde(default)]
    pub train: Option<Vec<PathBuf>>,
    /// Explicit validation files instead of `ROOT/val` (an absent `val/` folder: none).
    #[serde(default)]
    pub val: Option<Vec<PathBuf>>,
    /// Explicit test files instead of `ROOT/test` (an absent `test/` folder: none).
    #[serde(default)]
    pub test: Option<Vec<PathBuf>>,
    /// Where the dataset index is kept (default `checkpoints/cache/folder`).
    #[serde(default)]
    pub cache: Option<PathBuf>,
}

fn default_label() -> String {
    "label".to_string()
}

/// One file of a folder dataset, and how to read it.
#[derive(Clone, Debug, PartialEq)]
pub struct FolderCloud {
    /// The file.
    pub path: PathBuf,
    /// How its fields are read.
    pub format: Option<PointFormat>,
    /// Column names for npy and header-less text.
    pub columns: Option<Vec<String>>,
    /// Its features.
    pub recipe: PointRecipe,
    /// The label field.
    pub label: String,
    /// Number of classes.
    pub classes: usize,
    /// The label that marks unlabelled points.
    pub ignore_label: Option<u32>,
}

impl FolderDataset {
    /// How the network's input is made from a file.
    pub fn recipe(&self) -> PointRecipe {
        PointRecipe { features: self.features.clone(), xyz_origin: self.xyz_origin, crop: self.crop }
    }

    /// What is wrong with the values, as `(field, message)`; nothing is read.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if self.features.is_empty() {
            problems.push(("features", "lists no feature: use e.g. [Xyz, Rgb]".to_string()));
        }
        if self.classes.len() < 2 {
            problems.push(("classes", format!("names {} class(es); segmentation needs at least 2", self.classes.len())));
        }
        if let Some(ignored) = self.ignore_label.filter(|&l| (l as usize) < self.classes.len()) {
            problems.push(("ignore_label", format!("{ignored} is the label of class `{}`", self.classes[ignored as usize])));
        }
        if self.label.is_empty() {
            problems.push(("label", "is empty: name the field that holds each point's class".to_string()));
        }
        problems
    }

    /// The files of one split (`"train"`, `"val"`, `"test"`): the explicit list, or the readable
    /// files of `ROOT/<split>` in name order. A missing `val/` or `test/` is an empty split;
    /// `train/` must be there.
    pub fn files(&self, split: &str) -> Result<Vec<PathBuf>> {
        let listed = match split {
            "train" => &self.train,
            "val" => &self.val,
            _ => &self.test,
        };
        if let Some(files) = listed {
            return Ok(files.iter().map(|f| self.root.join(f)).collect());
        }
        let dir = self.root.join(split);
        if !dir.is_dir() {
            if split != "train" {
                return Ok(Vec::new());
            }
            return Err(PccnError::format(
                &dir,
                format!("missing: a folder dataset reads its {split} files from here (or set dataset.{split} to a list of files)"),
            ));
        }
        let readable = |p: &PathBuf| p.is_file() && (self.format.is_some() || PointFormat::from_path(p).is_some());
        let files: Vec<PathBuf> = sorted_entries(&dir)?.into_iter().filter(readable).collect();
        if files.is_empty() {
            return Err(PccnError::format(&dir, "holds no point file (.ply, .las, .laz, .xyz, .txt, .csv, .pts, .npy, .bin)"));
        }
        Ok(files)
    }

    /// The cache folder of the dataset index.
    pub fn cache_dir(&self) -> PathBuf {
        self.cache.clone().unwrap_or_else(|| PathBuf::from("checkpoints/cache/folder"))
    }

    /// The index of the cache folder.
    pub fn open_index(&self) -> CloudIndex {
        CloudIndex::open(&self.cache_dir().join("index.json"))
    }

    /// The source of one file.
    pub fn cloud(&self, path: PathBuf) -> FolderCloud {
        FolderCloud {
            path,
            format: self.format,
            columns: self.columns.clone(),
            recipe: self.recipe(),
            label: self.label.clone(),
            classes: self.classes.len(),
            ignore_label: self.ignore_label,
        }
    }
}

impl FolderCloud {
    /// The read options of the file.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions { format: self.format, columns: self.columns.clone() }
    }

    /// Reads the file: every point with its features and class ([`IGNORE_LABEL`] for the
    /// ignore label). Errors name the file, and the row of a label that is not a class.
    pub fn read(&self, name: &str) -> Result<SegmentationCloud> {
        let table = read_point_file(&self.path, &self.read_options())?;
        // The readers drop CloudCompare's `scalar_` prefix: `scalar_label` is read as `label`.
        let lower = self.label.to_lowercase();
        let label = [self.label.as_str(), lower.as_str(), lower.strip_prefix("scalar_").unwrap_or(&lower)]
            .into_iter()
            .find(|name| table.has(name))
            .unwrap_or(&self.label);
        if !table.has(label) {
            return Err(PccnError::format(
                &self.path,
                format!("has no label field `{}` (its fields: {}); set dataset.label", self.label, table.names().join(", ")),
            ));
        }
        let mut labels = table.labels(label)?;
        for (row, label) in labels.iter_mut().enumerate() {
            if Some(*label) == self.ignore_label {
                *label = IGNORE_LABEL;
            } else if *label as usize >= self.classes {
                return Err(PccnError::format(
                    &self.path,
                    format!(
                        "point {row}: label {label} is not a class (dataset.classes names {}{})",
                        self.classes,
                        match self.ignore_label {
                            Some(l) => format!(", ignore_label is {l}"),
                            None => String::new(),
                        }
                    ),
                ));
            }
        }
        let (mut cloud, _) = self.recipe.from_table(&table, Some(labels))?;
        cloud.name = name.to_string();
        Ok(cloud)
    }

    /// The fingerprint of the file and of everything that changes what is counted.
    pub fn fingerprint(&self) -> Result<u64> {
        let recipe = format!(
            "folder {:?} {:?} {:?} {} {} {:?}",
            self.format, self.columns, self.recipe, self.label, self.classes, self.ignore_label
        );
        file_fingerprint(&[&self.path], &recipe)
    }
}

impl Dataset for FolderDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Segmentation(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        check.dataset_problems(self.problems())?;
        check.data_folder(
            &self.root,
            |r| r.join("train").is_dir() || self.train.is_some(),
            "a train/ folder of point files (.ply, .las, .laz, .xyz, .txt, .csv, .npy, .bin), val/ and test/ beside it (both optional), or dataset.train/val/test lists",
            "your own files: one labelled cloud per file",
        )
    }

    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String> {
        self.root = root;
        Ok(())
    }
}

impl SegmentationData for FolderDataset {
    fn class_names(&self) -> Vec<String> {
        self.classes.clone()
    }

    fn recipe(&self) -> PointRecipe {
        FolderDataset::recipe(self)
    }

    fn picture_style(&self) -> PictureStyle {
        PictureStyle::Distinct
    }

    fn list(&self) -> Result<SegmentationDataset> {
        let mut index = self.open_index();
        let fingerprint = |source: &CloudSource| match source {
            CloudSource::File(file) => file.fingerprint(),
            _ => Ok(0),
        };
        let mut splits: Vec<Vec<CloudEntry>> = Vec::new();
        for split in ["train", "val", "test"] {
            let sources =
                self.files(split)?.into_iter().map(|path| (cloud_name(&self.root, &path), CloudSource::File(self.cloud(path)))).collect();
            splits.push(index_entries(&mut index, sources, fingerprint, self.classes.len())?);
        }
        let [train, val, test] = <[Vec<CloudEntry>; 3]>::try_from(splits).expect("three splits");
        Ok(SegmentationDataset {
            train,
            val,
            test,
            test_protocol: None,
            class_names: self.classes.clone(),
            feature_dim: FolderDataset::recipe(self).feature_dim(),
        })
    }
}

/// A name for a file's cloud: its path under the root with separators replaced.
pub fn cloud_name(root: &Path, path: &Path) -> String {
    let relative = path.strip_prefix(root).unwrap_or(path);
    let stem = relative.with_extension("");
    stem.to_string_lossy().replace(['/', '\\'], "_")
}
