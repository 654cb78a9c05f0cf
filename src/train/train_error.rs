//! Why training stopped with an error.

use std::path::PathBuf;

use crate::error::PccnError;

/// Training stopped on purpose.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Anything that is not about the numbers.
    #[error(transparent)]
    Pccn(#[from] PccnError),
    /// The loss became NaN or infinite; the last good checkpoint is left as it was.
    #[error(
        "the training loss became {loss} at epoch {epoch}, step {step}; stopped. The last good checkpoint is {}",
        last_checkpoint.as_ref().map_or("none (no checkpoint was written yet)".to_string(), |p| p.display().to_string())
    )]
    NonFiniteLoss {
        /// The epoch, from 1.
        epoch: usize,
        /// The optimiser step that found it, from 1.
        step: usize,
        /// The value: NaN or an infinity.
        loss: f32,
        /// The newest checkpoint, left as it was.
        last_checkpoint: Option<PathBuf>,
    },
}
