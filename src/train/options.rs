//! How a training run starts and when it stops early.

use std::path::PathBuf;

use super::interrupt::Interrupt;

/// How to start.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// `None`: a fresh run (refused if the run folder holds checkpoints). `Some(None)`: resume
    /// from the latest checkpoint of the run folder. `Some(Some(path))`: resume from `path`.
    pub resume: Option<Option<PathBuf>>,
    /// No progress bars or per-epoch lines.
    pub quiet: bool,
    /// Stop after this many optimiser steps in all (counting a resumed run's earlier ones),
    /// writing a checkpoint there, even inside an epoch.
    pub max_steps: Option<usize>,
    /// Stop after the current step when this is requested (pccn-train: on SIGINT or SIGTERM),
    /// writing a checkpoint there, even inside an epoch.
    pub interrupt: Option<Interrupt>,
}

impl TrainOptions {
    /// The signal that asked training to stop, if one has.
    pub fn interrupted(&self) -> Option<i32> {
        self.interrupt.as_ref().and_then(Interrupt::requested)
    }
}
