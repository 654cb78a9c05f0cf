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

/// One task's training data and network. Batches are prepared ([`TrainingTask::prepare`]) on
/// prefetch threads while the step before runs, so a task is shared between threads.
pub trait TrainingTask: Sync {
    /// The network.
    type Model: Module;
    /// A training batch made ready on the host: read, sampled, augmented, neighbours found.
    type Batch: Send;

    /// Training examples (clouds, shapes or pairs).
    fn train_len(&self) -> usize;

    /// A freshly initialised network on `device`.
    fn build(&self, device: &Device) -> Result<Self::Model>;

    /// The training examples `batch` of epoch `epoch`, made ready on the host. What they hold
    /// (sample, augmentation) is drawn from the seed, the epoch and the example only.
    fn prepare(&self, batch: &[usize], epoch: usize) -> Result<Self::Batch>;

    /// The loss of a prepared batch and the points it covered.
    fn loss(&self, model: &Self::Model, batch: Self::Batch, device: &Device) -> Result<(Tensor<1>, usize)>;

    /// Metrics on the validation split with an inference copy of the network (`model.valid()`),
    /// `None` when the experiment has no validation split.
    fn validate(&self, model: &Self::Model, device: &Device) -> Result<Option<Validation>>;

    /// The names of the classes the network predicts, in output order (empty for flow); saved
    /// with every checkpoint so that prediction needs no dataset.
    fn class_names(&self) -> Vec<String>;

    /// One line on the data, for the start of training.
    fn describe(&self) -> String;
}

/// Percent with two decimals, `n/a` when undefined.
pub(crate) fn percent(v: Option<f64>) -> String {
    v.map_or("n/a".to_string(), |v| format!("{:.2}", 100.0 * v))
}
