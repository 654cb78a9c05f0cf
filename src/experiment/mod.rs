//! Experiment files: RON parsed into plain serde types that reject unknown fields, then checked
//! into an [`Experiment`] before any data is read. An experiment holds a dataset
//! ([`crate::data::DatasetSpec`]) and a network ([`crate::models::ModelSpec`]), so it sits above
//! both; what it loads for each task is in [`loading`](self#functions).

mod checked;
mod difference;
mod experiment_file;
mod inheritance;
mod loading;
mod model_size;

pub use checked::{Experiment, Overrides};
pub use difference::{Difference, first_difference};
pub use experiment_file::ExperimentFile;
pub use loading::{describe_dataset, list_segmentation, load_flow, load_shapes};
pub use model_size::experiment_model_size;
