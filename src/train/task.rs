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
    /// `(class, IoU)` of every class present in the validation split (segmentation), for
    /// TensorBoard.
    pub per_class_iou: Vec<(String, f64)>,
}

/// A batch's loss before the division that makes it a mean: a batch split over several devices
/// ([`super::data_parallel`]) divides each share by the whole batch's totals, so that the shares'
/// gradients add up to the whole batch's.
pub struct LossSum {
    /// The sum of the batch's loss terms (weighted point or shape losses, squared flow errors), `[1]`.
    pub sum: Tensor<1>,
    /// What the mean divides `sum` by: the summed weights of the terms (their count when unweighted).
    pub weight: f64,
    /// A regulariser summed over the batch's examples (PointNet's feature transform), `[1]`;
    /// the loss adds its mean over the examples.
    pub regulariser: Option<Tensor<1>>,
    /// Examples (clouds, shapes, pairs) in the batch.
    pub examples: usize,
    /// Points the batch covered.
    pub points: usize,
}

impl LossSum {
    /// This batch's part of the loss of a whole batch with `weight` and `examples` in all
    /// (its own totals: its mean loss), `[1]`.
    pub fn share_of(self, weight: f64, examples: usize) -> Tensor<1> {
        let mean = self.sum.div_scalar(weight.max(1e-12) as f32);
        match self.regulariser {
            Some(regulariser) => mean + regulariser.div_scalar(examples.max(1) as f32),
            None => mean,
        }
    }
}

/// One task's training data and network. Batches are prepared ([`TrainingTask::prepare`]) on
/// prefetch threads while the step before runs, so a task is shared between threads.
pub trait TrainingTask: Sync {
    /// The network.
    type Model: Module;
    /// A training example made ready on the host: read, sampled, augmented, neighbours found.
    type Example: Send;

    /// Training examples (clouds, shapes or pairs).
    fn train_len(&self) -> usize;

    /// A freshly initialised network on `device`.
    fn build(&self, device: &Device) -> Result<Self::Model>;

    /// The training examples `batch` of epoch `epoch`, made ready on the host. What they hold
    /// (sample, augmentation) is drawn from the seed, the epoch and the example only.
    fn prepare(&self, batch: &[usize], epoch: usize) -> Result<Vec<Self::Example>>;

    /// The loss of prepared examples (a batch, or a device's share of one) as a sum.
    fn loss_sum(&self, model: &Self::Model, batch: Vec<Self::Example>, device: &Device) -> Result<LossSum>;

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
