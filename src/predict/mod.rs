//! `pccn-predict`'s work: a trained network run over the user's own point files, every point
//! labelled (segmentation) or the shape classified, with files other tools open.

mod classify_file;
mod flow_files;
mod input_files;
mod segment_file;

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

pub use classify_file::{ClassScore, classify_table};
pub use flow_files::{predict_table_flow, write_flow_files};
pub use input_files::{InputFile, input_files};
pub use segment_file::{NOT_PREDICTED, PlannedFile, plan_file, predict_file, write_file_predictions};

use crate::config::{Overrides, Task};
use crate::data::{TaskData, for_each_prefetched};
use crate::error::{PccnError, Result};
use crate::eval::{PictureStyle, TrainedRun};
use crate::io::{ReadOptions, read_point_file};
use crate::models::{build_flow_model, model_grid};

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
    let class_names = run.class_names();
    let bar = progress_bar(inputs.len(), options.quiet);
    let (features, files) = match spec.model.task() {
        Task::Segmentation => {
            let recipe = run.point_recipe()?;
            let trained = run.segmentation_network(&device)?;
            let model = if options.keep_batch_norm { trained } else { trained.fold_batch_norm() };
            let grid = model_grid(&spec.model);
            let style = PictureStyle::of_dataset(&spec.dataset);
            let mut files = Vec::with_capacity(inputs.len());
            let stopped = for_each_prefetched(
                inputs.len(),
                1,
                |i| Ok::<_, PccnError>((Instant::now(), plan_file(&inputs[i].path, &options.read, &recipe, spec)?)),
                |i, planned| {
                    let step = || -> Result<FilePrediction> {
                        let (started, file) = planned?;
                        let name = inputs[i].path.display().to_string();
                        bar.set_message(name.clone());
                        let passes = file.planned.passes();
                        // A large cloud evaluated in blocks: a bar over its blocks.
                        let blocks = if passes > 1 && !options.quiet { block_bar(passes) } else { ProgressBar::hidden() };
                        let classes = predict_file(&model, &file, spec, grid.as_ref(), &device, |done| {
                            blocks.set_position(done as u64);
                            blocks.set_message(name.clone());
                        })?;
                        blocks.finish_and_clear();
                        let outputs = write_file_predictions(&options.output, &inputs[i].stem, &file, &classes, style)?;
                        Ok(FilePrediction {
                            input: inputs[i].path.display().to_string(),
                            points: classes.len(),
                            classes: class_counts(&classes, &class_names),
                            top: vec![],
                            mean_flow: None,
                            outputs: outputs.iter().map(|p| p.display().to_string()).collect(),
                            seconds: started.elapsed().as_secs_f64(),
                        })
                    };
                    bar.inc(1);
                    match step() {
                        Ok(prediction) => {
                            files.push(prediction);
                            ControlFlow::Continue(())
                        }
                        Err(e) => ControlFlow::Break(e),
                    }
                },
            );
            if let Some(e) = stopped {
                bar.abandon();
                return Err(e);
            }
            (recipe.describe(), files)
        }
        Task::Classification => {
            let points = match spec.dataset.data() {
                TaskData::Classification(dataset) => dataset.points(),
                TaskData::Segmentation(_) | TaskData::Flow(_) => {
                    return Err(PccnError::Unsupported(format!(
                        "{}: a classifier of a dataset that is not a shape set",
                        run.checkpoint.location().display()
                    )));
                }
            };
            let model = run.classifier(class_names.len(), &device)?;
            let mut files = Vec::with_capacity(inputs.len());
            for input in &inputs {
                let started = Instant::now();
                let table = read_point_file(&input.path, &options.read)?;
                let top = classify_table(&model, &table, points, spec.neighbors, &class_names, options.top.max(1), &device)?;
                files.push(FilePrediction {
                    input: input.path.display().to_string(),
                    points: table.len(),
                    classes: BTreeMap::new(),
                    top,
                    mean_flow: None,
                    outputs: vec![],
                    seconds: started.elapsed().as_secs_f64(),
                });
                bar.inc(1);
            }
            ("xyz (normalised to the unit sphere)".to_string(), files)
        }
        Task::Flow => {
            if inputs.len() < 2 {
                return Err(PccnError::Unsupported(format!(
                    "{}: a scene-flow checkpoint needs two clouds (or more: the flow from each to the next), got {}",
                    run.checkpoint.location().display(),
                    inputs.len()
                )));
            }
            let model = build_flow_model(&spec.model, &device).and_then(|m| run.checkpoint.load_model(m))?;
            let grid = model_grid(&spec.model).expect("a flow network reads a grid");
            let mut files = Vec::with_capacity(inputs.len() - 1);
            let mut second = read_point_file(&inputs[0].path, &options.read)?;
            for pair in inputs.windows(2) {
                let started = Instant::now();
                let first = std::mem::replace(&mut second, read_point_file(&pair[1].path, &options.read)?);
                let sample = predict_table_flow(&model, &first, &second, spec.neighbors, &grid, &device)?;
                let outputs = write_flow_files(&options.output, &pair[0].stem, &sample, first.origin)?;
                let mean = sample.flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() as f64).sum::<f64>()
                    / first.len().max(1) as f64;
                files.push(FilePrediction {
                    input: format!("{} -> {}", pair[0].path.display(), pair[1].path.display()),
                    points: first.len(),
                    classes: BTreeMap::new(),
                    top: vec![],
                    mean_flow: Some(mean),
                    outputs: outputs.iter().map(|p| p.display().to_string()).collect(),
                    seconds: started.elapsed().as_secs_f64(),
                });
                bar.inc(1);
            }
            ("xyz of both frames, as read".to_string(), files)
        }
    };
    bar.finish_and_clear();
    Ok(PredictReport { checkpoint: run.checkpoint.location().display().to_string(), experiment: spec.name.clone(), features, files })
}

/// Points per class name; [`NOT_PREDICTED`] counts as `not predicted`.
fn class_counts(classes: &[u32], names: &[String]) -> BTreeMap<String, u64> {
    let mut counts = BTreeMap::new();
    for &c in classes {
        let name = if c == NOT_PREDICTED {
            "not predicted".to_string()
        } else {
            names.get(c as usize).cloned().unwrap_or_else(|| format!("class {c}"))
        };
        *counts.entry(name).or_insert(0) += 1;
    }
    counts
}

fn block_bar(blocks: usize) -> ProgressBar {
    let bar = ProgressBar::new(blocks as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} blocks  {elapsed} (eta {eta})  {wide_msg}").expect("valid template"));
    bar
}

fn progress_bar(files: usize, quiet: bool) -> ProgressBar {
    if quiet || files < 2 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(files as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} files  {elapsed} (eta {eta})  {wide_msg}").expect("valid template"));
    bar
}
