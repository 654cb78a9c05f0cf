//! `SyntheticRooms(...)`: procedurally generated indoor rooms in the S3DIS class set, made from
//! a seed; the embedded default that needs no download.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::rooms::RoomGenerator;
use crate::config::{ConfigCheck, ConfigError};
use crate::data::cloud_index::CloudIndex;
use crate::data::cloud_source::{CloudEntry, CloudSource};
use crate::data::datasets::s3dis::INDOOR_CLASSES;
use crate::data::point_recipe::PointRecipe;
use crate::data::segmentation_batch::SegmentationCloud;
use crate::data::segmentation_splits::{SegmentationSplits, index_entries};
use crate::data::task_data::{DatasetConfig, SegmentationData, TaskData};
use crate::error::Result;
use crate::viz::PictureStyle;

/// `SyntheticRooms(train_rooms: 8, val_rooms: 2, test_rooms: 2, points_per_room: 4096, seed: 1)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticRoomsDataset {
    /// Rooms to train on.
    pub train_rooms: usize,
    /// Rooms to validate on after every epoch.
    pub val_rooms: usize,
    /// Held-out rooms for `pccn-eval --split test`.
    pub test_rooms: usize,
    /// Points sampled per room.
    pub points_per_room: usize,
    /// Seed of the generator (train, validation and test rooms never share a seed).
    pub seed: u64,
}

impl DatasetConfig for SyntheticRoomsDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Segmentation(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        for (name, count) in [("train_rooms", self.train_rooms), ("val_rooms", self.val_rooms), ("test_rooms", self.test_rooms)] {
            check.require(count >= 1, &["dataset", name], || format!("must be at least 1, got {count}"))?;
        }
        check.require(self.points_per_room >= 64, &["dataset", "points_per_room"], || {
            format!("must be at least 64, got {}", self.points_per_room)
        })
    }

    fn set_root(&mut self, _root: PathBuf) -> std::result::Result<(), String> {
        Err("--data-root was given but SyntheticRooms generates its rooms and reads no files".to_string())
    }
}

impl SegmentationData for SyntheticRoomsDataset {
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
        let classes = INDOOR_CLASSES.len();
        // Three streams of one generator: the splits never share a room.
        let mut index = CloudIndex::in_memory();
        let mut split = |stream: u64, count: usize| -> Result<Vec<CloudEntry>> {
            let sources: Vec<(String, Arc<dyn CloudSource>)> = (0..count as u64)
                .map(|i| {
                    let room = GeneratedRoom { points: self.points_per_room, seed: stream, index: i };
                    (format!("room_s{stream}_{i:04}"), Arc::new(room) as Arc<dyn CloudSource>)
                })
                .collect();
            index_entries(&mut index, sources, classes)
        };
        let base = self.seed.wrapping_mul(3);
        Ok(SegmentationSplits {
            train: split(base, self.train_rooms)?,
            val: split(base + 1, self.val_rooms)?,
            test: split(base + 2, self.test_rooms)?,
            test_protocol: None,
            class_names: self.class_names(),
            feature_dim: self.recipe().feature_dim(),
        })
    }
}

/// Room `index` of the generator stream `seed`.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneratedRoom {
    /// Points in the room.
    pub points: usize,
    /// The stream.
    pub seed: u64,
    /// The room's number in it.
    pub index: u64,
}

impl CloudSource for GeneratedRoom {
    fn read_points(&self) -> Result<SegmentationCloud> {
        Ok(RoomGenerator { points_per_room: self.points }.room(self.seed, self.index))
    }

    fn file(&self, name: &str) -> PathBuf {
        PathBuf::from(name)
    }

    fn empty_reason(&self) -> &'static str {
        "the generated room holds no point"
    }

    fn index_key(&self, name: &str) -> String {
        name.to_string()
    }

    /// Generated anew from its numbers: nothing on disk to change.
    fn fingerprint(&self) -> Result<u64> {
        Ok(0)
    }
}
