//! The shape of an experiment file, one section per role. Plain data: every field is written in
//! the file or has the default named here, and unknown fields are errors.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::config::TrainingSpec;
use crate::data::DatasetSpec;
use crate::device::DeviceChoice;
use crate::geometry::NeighborWindow;
use crate::models::ModelSpec;

/// A whole experiment file, written `Experiment(...)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename = "Experiment")]
pub struct ExperimentFile {
    /// A short name, used for the default output folder `checkpoints/<name>`.
    pub name: String,
    /// Where the point clouds come from.
    pub dataset: DatasetSpec,
    /// The network.
    pub model: ModelSpec,
    /// Optimisation and checkpointing.
    pub training: TrainingSpec,
    /// The support domain of every continuous convolution.
    pub neighbors: NeighborWindow,
    /// Training-time augmentation (none by default; never applied for evaluation).
    #[serde(default)]
    pub augmentation: crate::data::AugmentationSpec,
    /// Segmentation only: how clouds become training examples each epoch and how evaluation
    /// runs over a whole cloud (default: every point, both ways).
    #[serde(default)]
    pub sampling: crate::data::SamplingSpec,
    /// The device to train on, and to evaluate and predict on.
    #[serde(default = "default_device")]
    pub device: DeviceChoice,
    /// Data-parallel training on these devices instead of `device` (`[flex, flex]`,
    /// `["cuda:0", "cuda:1"]`): each batch split between them, the gradients summed on the
    /// first, which also validates. Empty: `device` alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub devices: Vec<DeviceChoice>,
    /// The run folder; `checkpoints/<name>` when absent.
    #[serde(default)]
    pub output: Option<PathBuf>,
}

fn default_device() -> DeviceChoice {
    DeviceChoice::FLEX
}
