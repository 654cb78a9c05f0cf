//! Training: a run split by concern (starting or resuming, an epoch's batches, its end:
//! validation, the best checkpoint, saving, the curves; stopping), the tasks, the loss, the
//! learning-rate schedule and data-parallel steps. Checkpoints are [`crate::checkpoint`]'s.

mod best;
mod classification_task;
pub mod data_parallel;
mod epoch;
mod event_log;
mod flow_task;
mod interrupt;
mod loss;
mod options;
mod progress;
mod run;
mod run_folder;
mod run_lock;
mod schedule;
mod segmentation_task;
mod summary;
mod task;
mod train_error;
mod trainer;

pub use event_log::{EVENT_FILE, EventLog};
pub use flow_task::{multi_layer_mse, multi_layer_squared_error};
pub use interrupt::{Interrupt, SIGINT, SIGTERM, signal_name};
pub use loss::{class_weights, cross_entropy, cross_entropy_sum};
pub use options::TrainOptions;
pub use progress::Progress;
pub use run_folder::RunFolder;
pub use run_lock::{LOCK_FILE, RunLock};
pub use schedule::learning_rate;
pub use summary::{TrainOutcome, TrainSummary};
pub use task::{LossSum, TrainingTask, Validation};
pub use train_error::TrainError;
pub use trainer::train;
