//! Training: the loop, the loss, the learning-rate schedule, checkpoints and exact resume.

mod checkpoint;
mod loss;
mod progress;
mod schedule;
mod trainer;

pub use checkpoint::{BestRecord, Checkpoint, CheckpointStore, EpochRecord, TrainingState};
pub use loss::{class_weights, cross_entropy};
pub use progress::Progress;
pub use schedule::learning_rate;
pub use trainer::{TrainError, TrainOptions, TrainSummary, train};
