//! What `pccn-predict` is asked to do, and what it reports per file.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use crate::experiment::Overrides;
use crate::io::ReadOptions;

/// The class written for points the network did not see (outside the training crop).
pub const NOT_PREDICTED: u32 = 255;

/// What to predict and where to write it.
#[derive(Clone, Debug)]
pub struct PredictOptions {
    /// A run folder, checkpoint folder or a file in one.
    pub checkpoint: PathBuf,
    /// Files and folders of files.
    pub inputs: Vec<PathBuf>,
    /// The folder written into.
    pub output: PathBuf,
    /// Device (and other) overrides of the checkpoint's experiment.
    pub overrides: Overrides,
    /// How the files are read (a forced format, npy column names).
    pub read: ReadOptions,
    /// Classes listed per shape for a classifier.
    pub top: usize,
    /// No progress bar.
    pub quiet: bool,
    /// Run a segmentation network with its batch norms as trained instead of folded into the
    /// layers before them (the default; the same predictions within float rounding).
    pub keep_batch_norm: bool,
    /// Also write `<stem>.html` per segmented file: the cloud in 3D coloured by its predicted
    /// classes ([`crate::viz::ViewerPage`]).
    pub html: bool,
}

/// What was predicted for one file.
#[derive(Clone, Debug, Serialize)]
pub struct FilePrediction {
    /// The file read.
    pub input: String,
    /// Its points.
    pub points: usize,
    /// Points per predicted class (segmentation; `not predicted` counts those outside the
    /// training crop).
    pub classes: BTreeMap<String, u64>,
    /// The most likely classes, best first (classification).
    pub top: Vec<ClassScore>,
    /// The mean length of the predicted flow in metres (flow).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_flow: Option<f64>,
    /// The files written.
    pub outputs: Vec<String>,
    /// Seconds from reading to written files.
    pub seconds: f64,
}

/// Everything `pccn-predict` did.
#[derive(Clone, Debug, Serialize)]
pub struct PredictReport {
    /// The checkpoint folder used.
    pub checkpoint: String,
    /// Its experiment's name.
    pub experiment: String,
    /// What the network was trained on, `xyz + rgb`.
    pub features: String,
    /// One entry per input file.
    pub files: Vec<FilePrediction>,
}

/// A class and its softmax score.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassScore {
    /// The class name.
    pub class: String,
    /// Its probability.
    pub score: f32,
}
