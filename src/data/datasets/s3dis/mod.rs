//! `S3dis(...)`: Stanford 3D Indoor Spaces, `Stanford3dDataset_v1.2_Aligned_Version`, one
//! cloud per room, Area 5 held out for testing by default.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

mod classes;
mod room_cache;
mod room_cut;
mod room_file;
mod room_source;

use std::sync::Arc;

pub(crate) use classes::class_index;
pub use classes::{INDOOR_CLASSES, IndoorClass};
pub use room_cache::{CacheOutcome, read_s3dis_room_cached};
pub use room_cut::{HorizontalAxis, RoomCut};
use room_file::room_name;
pub use room_file::{S3disRoom, read_s3dis_annotation, read_s3dis_room, s3dis_class};
pub use room_source::{S3DIS_FEATURES, S3disRoomSource};

use crate::config::{ConfigCheck, ConfigError};
use crate::data::cloud_index::CloudIndex;
use crate::data::cloud_source::CloudSource;
use crate::data::point_recipe::PointRecipe;
use crate::data::segmentation_splits::{SegmentationSplits, index_entries};
use crate::data::task_data::{DatasetConfig, SegmentationData, TaskData};
use crate::error::{PccnError, Result};
use crate::io::sorted_entries;
use crate::viz::PictureStyle;

/// `S3dis(root: "...", test_area: 5)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct S3disDataset {
    /// The folder holding `Area_1` .. `Area_6`.
    pub root: PathBuf,
    /// The area held out for testing (5 in the paper, after SEGCloud).
    #[serde(default = "default_test_area")]
    pub test_area: u8,
    /// Training-area rooms held out as the validation split (`"Area_1/office_1"`); none by
    /// default, and then no checkpoint is picked as best by validation.
    #[serde(default)]
    pub val_rooms: Vec<String>,
    /// Skip (and count) unreadable annotation lines instead of stopping.
    #[serde(default)]
    pub skip_bad_lines: bool,
    /// Where parsed rooms and the dataset index (point counts, class histograms) are cached
    /// (default `checkpoints/cache/s3dis`).
    #[serde(default)]
    pub cache: Option<PathBuf>,
    /// Cut every test-area room in two across an axis: the low side trains, the rest is the
    /// test set. For samples with a single test room; the paper's protocol (the whole of
    /// Area 5 held out) is `None`.
    #[serde(default)]
    pub test_area_cut: Option<RoomCut>,
}

fn default_test_area() -> u8 {
    5
}

impl DatasetConfig for S3disDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Segmentation(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        let cut = self.test_area_cut;
        check.require(
            cut.is_none_or(|c| c.train_fraction > 0.0 && c.train_fraction < 1.0),
            &["dataset", "test_area_cut", "train_fraction"],
            || format!("must be a fraction strictly between 0 and 1, got {cut:?}"),
        )?;
        let test_area = self.test_area;
        check.require((1..=6).contains(&test_area), &["dataset", "test_area"], || format!("S3DIS has areas 1 to 6, got {test_area}"))?;
        for room in &self.val_rooms {
            let named = room.starts_with("Area_") && room.contains('/') && !room.starts_with(&format!("Area_{test_area}/"));
            check.require(named, &["dataset", "val_rooms"], || {
                format!("names rooms of the training areas as \"Area_N/<room>\", got {room:?}")
            })?;
        }
        check.data_folder(
            &self.root,
            |r| (1..=6).any(|a| r.join(format!("Area_{a}")).is_dir()),
            "Stanford3dDataset_v1.2_Aligned_Version with Area_1 .. Area_6, each Area_N/<room>/Annotations/<class>_<i>.txt",
            "the S3DIS site (Stanford 2D-3D-Semantics), file Stanford3dDataset_v1.2_Aligned_Version.zip",
        )
    }

    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String> {
        self.root = root;
        Ok(())
    }
}

impl SegmentationData for S3disDataset {
    fn class_names(&self) -> Vec<String> {
        INDOOR_CLASSES.iter().map(|c| c.name.to_string()).collect()
    }

    fn recipe(&self) -> PointRecipe {
        PointRecipe::indoor()
    }

    fn picture_style(&self) -> PictureStyle {
        PictureStyle::Indoor
    }

    fn list(&self) -> Result<SegmentationSplits> {
        let root = &self.root;
        let test_area = self.test_area;
        let cache = self.cache.clone().unwrap_or_else(|| PathBuf::from("checkpoints/cache/s3dis"));
        let mut index = CloudIndex::open(&cache.join("index.json"));
        let (mut train, mut val, mut test) = (Vec::new(), Vec::new(), Vec::new());
        let mut unknown_val: Vec<&String> = self.val_rooms.iter().collect();
        for area in sorted_entries(root)?.into_iter().filter(|p| p.is_dir()) {
            let area_name = area.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if !area_name.starts_with("Area_") {
                continue;
            }
            let is_test = area_name == format!("Area_{test_area}");
            for room in sorted_entries(&area)?.into_iter().filter(|p| p.join("Annotations").is_dir()) {
                let name = room_name(&room);
                let source = |part| -> Arc<dyn CloudSource> {
                    Arc::new(S3disRoomSource { room: room.clone(), cache: cache.clone(), skip_bad_lines: self.skip_bad_lines, part })
                };
                let label = name.replace('/', "_");
                match (is_test, self.test_area_cut) {
                    (true, Some(cut)) => {
                        train.push((format!("{label}_train"), source(Some((cut, true)))));
                        test.push((format!("{label}_test"), source(Some((cut, false)))));
                    }
                    (true, None) => test.push((label, source(None))),
                    (false, _) if self.val_rooms.contains(&name) => {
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
        let classes = INDOOR_CLASSES.len();
        Ok(SegmentationSplits {
            train: index_entries(&mut index, train, classes)?,
            val: index_entries(&mut index, val, classes)?,
            test: index_entries(&mut index, test, classes)?,
            test_protocol: None,
            class_names: self.class_names(),
            feature_dim: self.recipe().feature_dim(),
        })
    }
}
