//! What a checkpoint records besides the weights: epochs and steps, the seed, the experiment as
//! run, the metrics of every epoch and the best checkpoint so far.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Metrics of one finished epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Optimizer steps taken so far.
    pub step: usize,
    /// The epoch's learning rate.
    pub learning_rate: f64,
    /// Mean training loss over the epoch's batches.
    pub train_loss: f64,
    /// Validation metrics by name (`val_miou`, `val_macc`, `val_point_acc` for segmentation);
    /// empty without a validation split, and undefined metrics are left out.
    #[serde(flatten)]
    pub validation: std::collections::BTreeMap<String, f64>,
    /// Wall time of the epoch, training and validation.
    pub seconds: f64,
    /// Training points per second.
    pub points_per_second: f64,
    /// Fraction of the training time spent waiting for the next batch to be ready.
    #[serde(default)]
    pub data_wait: f64,
}

/// The best checkpoint so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BestRecord {
    /// Folder name under `checkpoints/`.
    pub checkpoint: String,
    /// The metric compared (`val_miou`).
    /// Lower is better for error metrics; the task decides.
    pub metric: String,
    /// Its value.
    pub value: f64,
    /// The epoch it was reached in.
    pub epoch: usize,
}

/// Everything besides the weights that resuming needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingState {
    /// Epochs completed.
    pub epoch: usize,
    /// Optimizer steps taken.
    pub step: usize,
    /// The training seed; the data order of epoch `e` is drawn from `data_order_seed(seed, e)`,
    /// so the seed and the epoch are the whole random state.
    pub seed: u64,
    /// The experiment as run (RON).
    pub experiment: String,
    /// One record per finished epoch.
    pub history: Vec<EpochRecord>,
    /// The best checkpoint so far.
    pub best: Option<BestRecord>,
    /// Batches of epoch `epoch + 1` already trained, when the checkpoint was written inside an
    /// epoch (`pccn-train --steps`); resuming skips them.
    #[serde(default)]
    pub batches_done: usize,
    /// The sum of the losses of those batches, for the epoch's mean.
    #[serde(default)]
    pub partial_loss_sum: f64,
    /// The points those batches covered.
    #[serde(default)]
    pub partial_points: usize,
    /// The classes the network predicts, in output order (empty for flow, and in checkpoints
    /// written before they were saved).
    #[serde(default)]
    pub class_names: Vec<String>,
    /// SHA-256 (hex) of the checkpoint's weight files by name (`model.bpk`, `optimizer.bpk`),
    /// verified when they are loaded; empty in checkpoints written before they were recorded.
    #[serde(default)]
    pub checksums: BTreeMap<String, String>,
}
