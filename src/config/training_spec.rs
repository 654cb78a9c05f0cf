//! The `training` section of an experiment file: optimisation and checkpointing.

use serde::{Deserialize, Serialize};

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
