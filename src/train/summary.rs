//! What a training run reports, and how it ended.

use std::path::PathBuf;

use crate::checkpoint::{BestRecord, EpochRecord};

/// What a call to [`train`](super::train) reports.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// The run folder.
    pub run_dir: PathBuf,
    /// Every epoch's record, the resumed ones included.
    pub history: Vec<EpochRecord>,
    /// The best checkpoint.
    pub best: Option<BestRecord>,
    /// Parameters of the model; `None` when nothing was trained (the model was not built).
    pub parameters: Option<usize>,
    /// Whether it trained, or found the run already done.
    pub outcome: TrainOutcome,
}

/// How a call to [`train`](super::train) ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TrainOutcome {
    /// It trained: to the experiment's last epoch, or until `max_steps`.
    Trained,
    /// It was interrupted ([`TrainOptions::interrupt`](super::TrainOptions::interrupt)) and stopped after a step, leaving a
    /// checkpoint there that `--resume` continues from exactly.
    Interrupted {
        /// The signal that asked for the stop.
        signal: i32,
        /// The optimiser steps taken in all.
        step: usize,
        /// The checkpoint written at the stop.
        checkpoint: PathBuf,
    },
    /// Nothing to train: a fresh run found the run folder holding a finished run of this same
    /// experiment, and left it as it was. The summary is that run's, from its newest checkpoint.
    AlreadyFinished {
        /// The newest checkpoint, which trained the last epoch.
        checkpoint: PathBuf,
    },
}
