//! Weights for other tools: a checkpoint's network as one safetensors file.
//!
//! The tensors are named by their place in the network as burn names them (for example
//! `Indoor.blocks.0.conv.kernel.layers.0.weight`, `[in, out]` as burn's `Linear` stores it), and
//! the file's metadata holds the checkpoint's whole training state under [`STATE_KEY`](crate::checkpoint::STATE_KEY) (the
//! experiment as RON inside it, the class names, the history) and the experiment alone under
//! [`EXPERIMENT_KEY`](crate::checkpoint::EXPERIMENT_KEY), so that pccn reads such a file back as a checkpoint (`pccn-eval
//! --checkpoint model.safetensors`, `init_from`, `pccn-predict`), with weights but no optimizer
//! state.

use std::path::Path;

use crate::checkpoint::{tensor_table, write_safetensors};
use crate::error::Result;

/// What [`export_checkpoint`] wrote.
#[derive(Clone, Debug)]
pub struct ExportSummary {
    /// The checkpoint read (folder or file).
    pub checkpoint: std::path::PathBuf,
    /// The network's name (`IndoorPccn`, ...).
    pub network: String,
    /// Tensors written, with their shapes, in the file's order (sorted by name).
    pub tensors: Vec<(String, Vec<usize>)>,
}

/// Writes the network of `checkpoint` (a run folder, a checkpoint folder or a file in one) to
/// `output` as safetensors, its weights as trained (batch norm not folded).
///
/// # Errors
/// The checkpoint cannot be opened, verified or loaded, or the file cannot be written.
pub fn export_checkpoint(checkpoint: &Path, output: &Path) -> Result<ExportSummary> {
    use crate::config::Task;
    use crate::experiment::Overrides;
    let run = crate::eval::TrainedRun::open(checkpoint, None, &Overrides::default())?;
    if run.checkpoint.export.is_none() {
        run.checkpoint.verify()?;
    }
    let device = burn::tensor::Device::flex();
    let spec = run.experiment.spec();
    let mut state = run.checkpoint.state.clone();
    state.class_names = run.class_names();
    match spec.model.task() {
        Task::Segmentation => write_safetensors(&run.segmentation_network(&device)?, &state, output)?,
        Task::Classification => {
            let classes = if state.class_names.is_empty() { run.experiment.classes() } else { state.class_names.len() };
            write_safetensors(&run.classifier(classes, &device)?, &state, output)?
        }
        Task::Flow => {
            let model = run.checkpoint.load_model(crate::models::build_flow_model(&spec.model, &device)?)?;
            write_safetensors(&model, &state, output)?
        }
    }
    Ok(ExportSummary {
        checkpoint: run.checkpoint.location().to_path_buf(),
        network: spec.model.name().to_string(),
        tensors: tensor_table(output)?,
    })
}
