//! What differs between the paper's tasks in training: the data, the network, the loss and the
//! validation metrics. The loop, the optimizer and the checkpoints are shared ([`super::train`]).

use burn::module::Module;
use burn::tensor::{Device, Tensor};

use crate::error::Result;

/// Validation metrics of one epoch.
#[derive(Clone, Debug)]
pub struct Validation {
    /// Named values, stored in `metrics.jsonl` (fractions, or metres for flow).
    pub metrics: Vec<(&'static str, f64)>,
    /// The metric that picks the best checkpoint and whether higher is better.
    pub score: Option<(&'static str, f64, bool)>,
    /// A short line for the progress output.
    pub summary: String,
}

/// One task's training data and network.
pub trait TrainingTask {
    /// The network.
    type Model: Module;

    /// Training examples (clouds, shapes or pairs).
    fn train_len(&self) -> usize;

    /// A freshly initialised network on `device`.
    fn build(&self, device: &Device) -> Result<Self::Model>;

    /// The loss of the training examples `batch` in epoch `epoch` (augmentation is drawn from
    /// the seed, the epoch and the example) and the points it covered.
    fn loss(&self, model: &Self::Model, batch: &[usize], epoch: usize, device: &Device) -> Result<(Tensor<1>, usize)>;

    /// Metrics on the validation split with an inference copy of the network (`model.valid()`),
    /// `None` when the experiment has no validation split.
    fn validate(&self, model: &Self::Model, device: &Device) -> Option<Validation>;

    /// One line on the data, for the start of training.
    fn describe(&self) -> String;
}

/// Percent with two decimals, `n/a` when undefined.
pub(crate) fn percent(v: Option<f64>) -> String {
    v.map_or("n/a".to_string(), |v| format!("{:.2}", 100.0 * v))
}
