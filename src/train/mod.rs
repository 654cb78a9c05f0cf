//! Training: the loop, the loss, the learning-rate schedule, checkpoints and exact resume.

mod classification_task;
pub mod data_parallel;
mod flow_task;
mod interrupt;
mod loss;
mod progress;
mod run_folder;
mod run_lock;
mod schedule;
mod segmentation_task;
mod task;
mod trainer;

// Checkpoints are read by evaluation and prediction too; they live in `crate::checkpoint`.
pub use crate::checkpoint::{BestRecord, Checkpoint, CheckpointStore, EpochRecord, TrainingState};
pub use flow_task::{multi_layer_mse, multi_layer_squared_error};
pub use interrupt::{Interrupt, SIGINT, SIGTERM, signal_name};
pub use loss::{class_weights, cross_entropy, cross_entropy_sum};
pub use progress::Progress;
pub use run_folder::RunFolder;
pub use run_lock::{LOCK_FILE, RunLock};
pub use schedule::learning_rate;
pub use task::{LossSum, TrainingTask, Validation};
pub use trainer::{TrainError, TrainOptions, TrainOutcome, TrainSummary, train};
