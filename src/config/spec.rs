//! The shape of an experiment file, one section per role. Plain data: every field is written in
//! the file or has the default named here, and unknown fields are errors.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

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

/// An axis-aligned box in the sensor frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CropBox {
    /// x in [-80, 80] (forward), y in [-40, 40] (left), z in [-3.2, 3.2] m: the
    /// 160 m x 80 m x 6.4 m box the paper gives for its 3D-FCN's occupancy grid, centred on the
    /// sensor (the paper does not say where the car sits in it; centred is our choice, as is
    /// cropping the point networks' training scans to it).
    PaperCrop,
    /// Any box, `(min, max)` per axis.
    Box {
        /// `(min, max)` forward, metres.
        x: (f32, f32),
        /// `(min, max)` to the left, metres.
        y: (f32, f32),
        /// `(min, max)` up, metres.
        z: (f32, f32),
    },
}

impl CropBox {
    /// `(min, max)` per axis.
    pub fn bounds(&self) -> [(f32, f32); 3] {
        match *self {
            CropBox::PaperCrop => [(-80.0, 80.0), (-40.0, 40.0), (-3.2, 3.2)],
            CropBox::Box { x, y, z } => [x, y, z],
        }
    }

    /// Whether `p` lies inside (bounds included).
    pub fn contains(&self, p: &[f32]) -> bool {
        self.bounds().iter().zip(p).all(|((lo, hi), v)| v >= lo && v <= hi)
    }
}

/// Optimisation and checkpointing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSpec {
    /// Passes over the training set.
    pub epochs: usize,
    /// Clouds per step.
    pub batch_size: usize,
    /// Adam's step size at the start of training.
    pub learning_rate: f64,
    /// How the learning rate changes over the epochs.
    #[serde(default)]
    pub schedule: LrSchedule,
    /// Adam's moment settings.
    #[serde(default)]
    pub adam: AdamSpec,
    /// L2 weight decay added to the gradients (0 for none).
    #[serde(default)]
    pub weight_decay: f64,
    /// Per-class weights of the cross entropy.
    #[serde(default)]
    pub class_weights: ClassWeights,
    /// Seed of the weights and of the data order.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Write a checkpoint every this many epochs (the last epoch always gets one).
    #[serde(default = "one")]
    pub checkpoint_every: usize,
    /// Checkpoints kept besides the best one.
    #[serde(default = "default_keep")]
    pub keep_last: usize,
    /// Threads that read, sample, augment and search neighbours for the next batches while the
    /// current step runs; as many batches wait ready. 0 prepares every batch on the training
    /// thread, in turn.
    #[serde(default = "default_prefetch")]
    pub prefetch: usize,
}

fn default_prefetch() -> usize {
    2
}

fn default_seed() -> u64 {
    1
}
fn one() -> usize {
    1
}
fn default_keep() -> usize {
    3
}

/// Learning-rate schedules, as a function of the epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub enum LrSchedule {
    /// The same rate throughout.
    #[default]
    Constant,
    /// Multiply by `gamma` every `every` epochs.
    Step {
        /// Epochs between two multiplications.
        every: usize,
        /// The factor.
        gamma: f64,
    },
    /// Cosine from the initial rate down to `min_learning_rate` at the last epoch.
    Cosine {
        /// The rate at the last epoch.
        min_learning_rate: f64,
    },
}

/// Adam's moment settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamSpec {
    /// First-moment decay.
    #[serde(default = "beta1")]
    pub beta1: f32,
    /// Second-moment decay.
    #[serde(default = "beta2")]
    pub beta2: f32,
    /// Added to the denominator.
    #[serde(default = "epsilon")]
    pub epsilon: f32,
}

fn beta1() -> f32 {
    0.9
}
fn beta2() -> f32 {
    0.999
}
fn epsilon() -> f32 {
    1e-8
}

impl Default for AdamSpec {
    fn default() -> Self {
        AdamSpec { beta1: beta1(), beta2: beta2(), epsilon: epsilon() }
    }
}

/// Per-class weights of the cross entropy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub enum ClassWeights {
    /// Every class weighs 1.
    #[default]
    Uniform,
    /// `1 / ln(1.02 + frequency)` of each class's share of the training points (ENet's
    /// reweighting with its c = 1.02, common in lidar segmentation).
    InverseLogFrequency,
    /// One weight per class, in class order.
    Given(Vec<f32>),
}

/// What a network computes, and so which datasets it can train on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// A class per point.
    Segmentation,
    /// A class per shape.
    Classification,
    /// A motion vector per point of the first of two frames.
    Flow,
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Task::Segmentation => "segmentation",
            Task::Classification => "classification",
            Task::Flow => "flow",
        })
    }
}
