//! A segmentation dataset of the user's own point files: `ROOT/train`, `ROOT/val` and
//! `ROOT/test` folders (or explicit lists) of PLY, LAS/LAZ, text, `.npy` or KITTI `.bin` files,
//! one labelled cloud per file. Its RON payload, its checks and its listing; reading one file is
//! `folder_cloud.rs`.

mod folder_cloud;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use folder_cloud::FolderCloud;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigCheck, ConfigError, CropBox};
use crate::data::cloud_index::CloudIndex;
use crate::data::cloud_source::{CloudEntry, CloudSource};
use crate::data::point_recipe::{PointFeature, PointRecipe, XyzOrigin};
use crate::data::segmentation_splits::{SegmentationSplits, index_entries};
use crate::data::task_data::{DatasetConfig, SegmentationData, TaskData};
use crate::error::{PccnError, Result};
use crate::io::{PointFormat, sorted_entries};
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

impl DatasetConfig for FolderDataset {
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

    fn list(&self) -> Result<SegmentationSplits> {
        let mut index = self.open_index();
        let mut splits: Vec<Vec<CloudEntry>> = Vec::new();
        for split in ["train", "val", "test"] {
            let sources = self
                .files(split)?
                .into_iter()
                .map(|path| (cloud_name(&self.root, &path), Arc::new(self.cloud(path)) as Arc<dyn CloudSource>))
                .collect();
            splits.push(index_entries(&mut index, sources, self.classes.len())?);
        }
        let [train, val, test] = <[Vec<CloudEntry>; 3]>::try_from(splits).expect("three splits");
        Ok(SegmentationSplits {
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
