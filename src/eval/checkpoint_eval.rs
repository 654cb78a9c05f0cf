//! `pccn-eval`'s work: load a checkpoint and its experiment, predict a split, score it.

use std::path::Path;

use serde::Serialize;

use super::classification::{ClassificationReport, predict_classes};
use super::flow::evaluate_flow;
use super::segmentation::{evaluate_segmentation, save_cloud_page, save_cloud_predictions};
use super::trained_model::TrainedRun;
use crate::config::Task;
use crate::data::{Split, cloud_neighborhoods};
use crate::error::{PccnError, Result};
use crate::experiment::Overrides;
use crate::experiment::{list_segmentation, load_flow, load_shapes};
use crate::metrics::{ConfusionMatrix, FlowReport, ProtocolReport, SegmentationReport};
use crate::models::{build_flow_model, model_grid};

/// The metrics of one task.
#[derive(Clone, Debug, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Report {
    /// mIoU, mAcc, pointAcc and per-class IoU.
    Segmentation(SegmentationReport),
    /// Accuracy per shape.
    Classification(ClassificationReport),
    /// EPE and outliers, and the same for a zero-flow prediction.
    Flow {
        /// The network's flow.
        predicted: Option<FlowReport>,
        /// Predicting no motion at all: the trivial baseline.
        zero_flow: Option<FlowReport>,
    },
}

/// What was predicted, kept for the prediction files (segmentation writes them as it goes).
#[derive(Clone, Debug)]
enum Predictions {
    Segmentation { kept: Vec<(String, Vec<u32>)> },
    Classification,
    Flow,
}

/// How to evaluate a checkpoint.
#[derive(Clone, Debug, Default)]
pub struct EvalOptions {
    /// The experiment file; default: the experiment saved with the checkpoint.
    pub config: Option<std::path::PathBuf>,
    /// Command-line overrides (device, data folder).
    pub overrides: Overrides,
    /// The split scored.
    pub split: Split,
    /// Write prediction files (and pictures) here; segmentation writes each cloud's as soon as
    /// it is scored.
    pub save_predictions: Option<std::path::PathBuf>,
    /// Keep every segmented cloud's predictions in memory (tests, small sets), see
    /// [`CheckpointEvaluation::segmentation_predictions`].
    pub keep_predictions: bool,
    /// Run a segmentation network with its batch norms as trained (in evaluation mode) instead
    /// of folded into the layers before them (folding is the default, ours: the same
    /// predictions within float rounding, less work).
    pub keep_batch_norm: bool,
    /// With `save_predictions`: also a `<cloud>.html` page per segmented cloud, its predicted
    /// and true classes in 3D ([`crate::viz::ViewerPage`]).
    pub html: bool,
}

/// A scored checkpoint.
#[derive(Clone, Debug, Serialize)]
pub struct CheckpointEvaluation {
    /// The checkpoint folder evaluated.
    pub checkpoint: String,
    /// The experiment's name.
    pub experiment: String,
    /// The split.
    pub split: Split,
    /// The device it ran on.
    pub device: crate::DeviceChoice,
    /// Clouds, shapes or pairs evaluated.
    pub examples: usize,
    /// Parameters of the network and their size in MB (f32).
    pub parameters: usize,
    /// `parameters * 4 / 10^6`.
    pub megabytes: f64,
    /// The metrics.
    pub report: Report,
    #[serde(skip)]
    predictions: Predictions,
}

impl CheckpointEvaluation {
    /// The metrics as a plain-text table.
    pub fn table(&self) -> String {
        match &self.report {
            Report::Segmentation(r) => r.table(),
            Report::Classification(r) => r.table(),
            Report::Flow { predicted, zero_flow } => {
                let line = |name: &str, r: &Option<FlowReport>| match r {
                    Some(r) => format!(
                        "{name:<10} EPE {:.2} cm  outliers >10 cm {:.2}%  >20 cm {:.2}%  ({} points)\n",
                        100.0 * r.epe,
                        100.0 * r.outliers_10cm,
                        100.0 * r.outliers_20cm,
                        r.points
                    ),
                    None => format!("{name:<10} no points\n"),
                };
                line("network", predicted) + &line("zero flow", zero_flow)
            }
        }
    }

    /// The segmentation metrics, for a segmentation network.
    pub fn segmentation(&self) -> Option<&SegmentationReport> {
        match &self.report {
            Report::Segmentation(r) => Some(r),
            _ => None,
        }
    }

    /// The classification metrics, for a classifier.
    pub fn classification(&self) -> Option<&ClassificationReport> {
        match &self.report {
            Report::Classification(r) => Some(r),
            _ => None,
        }
    }

    /// The network's and the zero-flow baseline's flow metrics, for a flow network.
    pub fn flow(&self) -> Option<(&FlowReport, &FlowReport)> {
        match &self.report {
            Report::Flow { predicted: Some(p), zero_flow: Some(z) } => Some((p, z)),
            _ => None,
        }
    }

    /// Per cloud evaluated, its name and the class predicted for every point, when
    /// [`EvalOptions::keep_predictions`] asked for them.
    pub fn segmentation_predictions(&self) -> Option<&[(String, Vec<u32>)]> {
        match &self.predictions {
            Predictions::Segmentation { kept } => Some(kept),
            _ => None,
        }
    }

    /// Writes the prediction files of a classification task into `dir` (segmentation and flow
    /// wrote theirs during the evaluation).
    fn save_predictions(&self, dir: &Path) -> Result<()> {
        match &self.predictions {
            Predictions::Segmentation { .. } => Ok(()),
            // Written during the evaluation, batch by batch.
            Predictions::Flow => Ok(()),
            Predictions::Classification => {
                let path = dir.join("predictions.json");
                std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
                let text = serde_json::to_string_pretty(&self.report).expect("report serialises");
                crate::io::write_atomically(&path, text.as_bytes())
            }
        }
    }
}

/// Loads `checkpoint` (a run folder, a checkpoint folder or a file in one), predicts the split
/// of its experiment (or of `options.config`, when given) and scores it.
pub fn evaluate_checkpoint(checkpoint: &Path, options: &EvalOptions) -> Result<CheckpointEvaluation> {
    let run = TrainedRun::open(checkpoint, options.config.as_deref(), &options.overrides)?;
    let (checkpoint, experiment) = (&run.checkpoint, &run.experiment);
    let split = options.split;
    let spec = experiment.spec();
    let device = spec.device.try_device()?;
    let batch_size = spec.training.batch_size;
    let (examples, parameters, report, predictions) = match spec.model.task() {
        Task::Segmentation => {
            let dataset = list_segmentation(experiment)?;
            let entries = dataset.get(split);
            let trained = run.segmentation_network(&device)?;
            let parameters = burn::module::Module::num_params(&trained);
            let model = if options.keep_batch_norm { trained } else { trained.fold_batch_norm() };
            let grid = model_grid(&spec.model);
            let style = spec.dataset.picture_style();
            let mut kept = Vec::new();
            let protocol = dataset.test_protocol.as_ref().filter(|_| split == Split::Test);
            let mut in_protocol = vec![false; entries.len()];
            protocol.iter().flat_map(|p| &p.clouds).for_each(|&i| in_protocol[i] = true);
            let classes = experiment.classes();
            let mut protocol_matrix = ConfusionMatrix::new(classes);
            let mut outside_grid = 0u64;
            let matrix = evaluate_segmentation(
                &model,
                entries,
                &spec.sampling.eval,
                spec.neighbors,
                experiment.classes(),
                grid.as_ref(),
                &device,
                spec.training.prefetch.min(1),
                |i, cloud, predicted| {
                    if in_protocol[i] {
                        protocol_matrix.add_all(&cloud.labels, predicted);
                    }
                    if let Some(grid) = &grid {
                        // The points the report scores: labelled ones (an ignored label is not a class).
                        let scored = cloud.positions.chunks_exact(3).zip(&cloud.labels).filter(|(_, l)| (**l as usize) < classes);
                        outside_grid += scored.filter(|(p, _)| !grid.contains(p)).count() as u64;
                    }
                    if options.keep_predictions {
                        kept.push((cloud.name.clone(), predicted.to_vec()));
                    }
                    match &options.save_predictions {
                        Some(dir) if options.html => save_cloud_predictions(dir, cloud, predicted, style)
                            .and_then(|()| save_cloud_page(dir, cloud, predicted, &dataset.class_names, style)),
                        Some(dir) => save_cloud_predictions(dir, cloud, predicted, style),
                        None => Ok(()),
                    }
                },
            )?;
            if let Some(dir) = &options.save_predictions {
                save_confusion_picture(dir, &matrix, &dataset.class_names)?;
            }
            let mut report = matrix.segmentation_report(&dataset.class_names);
            report.outside_grid = grid.is_some().then_some(outside_grid);
            report.protocol = protocol.map(|p| {
                let report = protocol_matrix.segmentation_report(&dataset.class_names);
                Box::new(ProtocolReport { description: p.description.clone(), clouds: p.clouds.len(), report })
            });
            let report = Report::Segmentation(report);
            (entries.len(), parameters, report, Predictions::Segmentation { kept })
        }
        Task::Classification => {
            let splits = load_shapes(experiment)?;
            let shapes = splits.get(split).to_vec();
            let neighborhoods = cloud_neighborhoods(&shapes, spec.neighbors)?;
            let model = run.classifier(splits.class_names.len(), &device)?;
            let predicted = predict_classes(&model, &shapes, &neighborhoods, batch_size, &device);
            if let Some(dir) = &options.save_predictions {
                let mut matrix = crate::metrics::ConfusionMatrix::new(splits.class_names.len());
                matrix.add_all(&crate::data::shape_classes(&shapes), &predicted);
                save_confusion_picture(dir, &matrix, &splits.class_names)?;
            }
            let report = Report::Classification(ClassificationReport::new(&shapes, &predicted, &splits.class_names));
            (shapes.len(), burn::module::Module::num_params(&model), report, Predictions::Classification)
        }
        Task::Flow => {
            let splits = load_flow(experiment)?;
            let model = checkpoint.load_model(build_flow_model(&spec.model, &device)?)?;
            let grid = model_grid(&spec.model).expect("a flow network reads a grid");
            let save = options.save_predictions.as_deref();
            let (pairs, network, zero) =
                evaluate_flow(&model, &splits, split, batch_size, &grid, &device, spec.training.prefetch.min(1), save)?;
            let report = Report::Flow { predicted: network, zero_flow: zero };
            (pairs, burn::module::Module::num_params(&model), report, Predictions::Flow)
        }
    };
    let evaluation = CheckpointEvaluation {
        checkpoint: checkpoint.location().display().to_string(),
        experiment: spec.name.clone(),
        split,
        device: spec.device,
        examples,
        parameters,
        megabytes: parameters as f64 * 4.0 / 1e6,
        report,
        predictions,
    };
    if let Some(dir) = &options.save_predictions {
        evaluation.save_predictions(dir)?;
    }
    Ok(evaluation)
}

/// `dir/confusion.svg` and `.png`. Without a font to write the class names with, a warning:
/// the numbers are in the report either way.
fn save_confusion_picture(dir: &Path, matrix: &crate::metrics::ConfusionMatrix, names: &[String]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    if let Err(why) = crate::viz::chart_font() {
        eprintln!("warning: no confusion-matrix picture: {why}");
        return Ok(());
    }
    crate::viz::write_confusion_picture(&dir.join("confusion"), matrix, names)
}
