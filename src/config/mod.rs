//! The vocabulary of experiment files that every layer reads: the checks and errors that locate
//! a field in its file, field settings (`--set`), config lookup, and the small shared sections
//! (the task, the crop box, training). The experiment file itself, which holds the datasets' and
//! networks' sections, is [`crate::experiment`], above the layers it configures.

mod config_check;
mod config_error;
mod crop_box;
mod field_setting;
mod find;
mod some_wrappers;
mod task;
mod training_spec;

pub use config_check::{ConfigCheck, MAX_LAYERS, MAX_WIDTH};
pub(crate) use config_error::Location;
pub use config_error::{ConfigError, DataHint};
pub use crop_box::CropBox;
pub use field_setting::FieldSetting;
pub(crate) use field_setting::{fields_of, set_field};
pub use find::{CONFIG_DIR, find_config};
pub(crate) use some_wrappers::blank_some_wrappers;
pub use task::Task;
pub use training_spec::{AdamSpec, ClassWeights, LrSchedule, TrainingSpec};
