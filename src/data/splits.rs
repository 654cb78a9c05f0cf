//! The clouds of an experiment's dataset, split into training, validation and test.

use serde::{Deserialize, Serialize};

use super::indoor_classes::INDOOR_CLASSES;
use super::segmentation_batch::{SegmentationCloud, label_histogram};
use super::synthetic_rooms::generate_rooms;
use crate::config::{DatasetSpec, Experiment};
use crate::error::{PccnError, Result};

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
        other => Err(PccnError::Unsupported(format!(
            "{}: training on {} is not available in this version of pccn: its loader is not written yet",
            experiment.path().display(),
            match other {
                DatasetSpec::S3dis { .. } => "S3DIS",
                DatasetSpec::SemanticKitti { .. } => "SemanticKITTI",
                DatasetSpec::ModelNet40 { .. } => "ModelNet40",
                DatasetSpec::SceneFlow { .. } => "scene flow",
                DatasetSpec::SyntheticRooms { .. } => unreachable!(),
            }
        ))),
    }
}

/// What an experiment would load: clouds, points and the class histogram per split.
pub fn describe_dataset(experiment: &Experiment) -> Result<String> {
    let splits = load_segmentation(experiment)?;
    let mut out = format!("{}: {} ({} features per point)\n", experiment.path().display(), experiment.spec().name, splits.feature_dim());
    for split in [Split::Train, Split::Val, Split::Test] {
        let clouds = splits.get(split);
        let histogram = label_histogram(clouds, splits.class_names.len());
        let points: usize = clouds.iter().map(|c| c.len()).sum();
        out += &format!("{split:?}: {} clouds, {points} points\n", clouds.len());
        for (name, count) in splits.class_names.iter().zip(&histogram) {
            out += &format!("  {name:<10} {count}\n");
        }
    }
    Ok(out)
}
