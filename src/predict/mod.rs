//! `pccn-predict`'s work: a trained network run over the user's own point files, every point
//! labelled (segmentation) or the shape classified, with files other tools open.

mod bars;
mod classify_file;
mod flow_files;
mod input_files;
mod report;
mod segment_file;
mod tile_grid;
mod tile_spill;
mod tiled_file;

use bars::progress_bar;
use classify_file::classify_files;
pub use classify_file::classify_table;
use flow_files::predict_flow_files;
pub use flow_files::{predict_table_flow, write_flow_files};
pub use input_files::{InputFile, input_files};
pub use report::{ClassScore, FilePrediction, PredictOptions, PredictReport};
use segment_file::segment_files;
pub use segment_file::{NOT_PREDICTED, PlannedFile, plan_file, predict_file, write_file_predictions};
pub use tiled_file::{TiledNetwork, predict_in_tiles, write_tiled_predictions};

use crate::config::Task;
use crate::error::Result;
use crate::eval::TrainedRun;

/// Runs the checkpoint's network over every input file.
///
/// # Errors
/// The first file that cannot be read or lacks a field the network needs (files before it are
/// written), or a checkpoint of a task without per-file prediction.
pub fn predict_files(options: &PredictOptions) -> Result<PredictReport> {
    let run = TrainedRun::open(&options.checkpoint, None, &options.overrides)?;
    let inputs = input_files(&options.inputs, options.read.format.is_some())?;
    let spec = run.experiment.spec();
    let device = spec.device.try_device()?;
    let bar = progress_bar(inputs.len(), options.quiet);
    let (features, files) = match spec.model.task() {
        Task::Segmentation => segment_files(&run, &inputs, options, &device, &bar)?,
        Task::Classification => classify_files(&run, &inputs, options, &device, &bar)?,
        Task::Flow => predict_flow_files(&run, &inputs, options, &device, &bar)?,
    };
    bar.finish_and_clear();
    Ok(PredictReport { checkpoint: run.checkpoint.location().display().to_string(), experiment: spec.name.clone(), features, files })
}
