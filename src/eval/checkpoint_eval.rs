//! `pccn-eval`'s work: load a checkpoint and its experiment, predict a split, score it.

use std::path::Path;

use serde::Serialize;

use super::classification::{ClassificationReport, predict_classes};
use super::flow::{flow_metrics, predict_flow, save_flow_predictions};
use super::segmentation::{PictureStyle, confusion, predict_segmentation, save_predictions};
use crate::config::{DatasetSpec, Experiment, Overrides, Task};
use crate::data::{FlowSample, SegmentationCloud, Split, cloud_neighborhoods, load_flow, load_segmentation, load_shapes};
use crate::error::{PccnError, Result};
use crate::metrics::{FlowReport, SegmentationReport};
use crate::models::{build_classifier, build_flow_model, build_segmentation_model, model_grid};
use crate::train::Checkpoint;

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

/// What was predicted, kept for the prediction files.
#[derive(Clone, Debug)]
enum Predictions {
    Segmentation { clouds: Vec<SegmentationCloud>, predicted: Vec<Vec<u32>>, style: PictureStyle },
    Classification,
    Flow { pairs: Vec<FlowSample>, predicted: Vec<Vec<f32>> },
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

    /// The clouds evaluated and the class predicted for every point of each (sampled points).
    pub fn segmentation_predictions(&self) -> Option<(&[SegmentationCloud], &[Vec<u32>])> {
        match &self.predictions {
            Predictions::Segmentation { clouds, predicted, .. } => Some((clouds, predicted)),
            _ => None,
        }
    }

    /// Writes the prediction files (and pictures) of the task into `dir`.
    pub fn save_predictions(&self, dir: &Path) -> Result<()> {
        match &self.predictions {
            Predictions::Segmentation { clouds, predicted, style } => save_predictions(dir, clouds, predicted, *style),
            Predictions::Flow { pairs, predicted } => save_flow_predictions(dir, pairs, predicted),
            Predictions::Classification => {
                let path = dir.join("predictions.json");
                std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
                let text = serde_json::to_string_pretty(&self.report).expect("report serialises");
                crate::io::write_atomically(&path, text.as_bytes())
            }
        }
    }
}

/// Loads `checkpoint` (a run folder, a checkpoint folder or a file in one), predicts the
/// `split` of its experiment (or of `config`, when given) and scores it.
pub fn evaluate_checkpoint(checkpoint: &Path, config: Option<&Path>, overrides: &Overrides, split: Split) -> Result<CheckpointEvaluation> {
    let checkpoint = Checkpoint::open(checkpoint)?;
    let experiment = match config {
        Some(path) => Experiment::load(path, overrides)?,
        None => Experiment::from_source(&checkpoint.dir.join("state.json"), &checkpoint.state.experiment, overrides)?,
    };
    let spec = experiment.spec();
    let device = spec.device.device();
    let batch_size = spec.training.batch_size;
    let (examples, parameters, report, predictions) = match spec.model.task() {
        Task::Segmentation => {
            let splits = load_segmentation(&experiment)?;
            let clouds = splits.get(split).to_vec();
            let neighborhoods = cloud_neighborhoods(&clouds, spec.neighbors)?;
            // A 3D-FCN + PCCN's weights all come from its checkpoint: do not read init_from again.
            let mut model_spec = spec.model.clone();
            if let crate::config::ModelSpec::FcnPccn { init_from, .. } = &mut model_spec {
                *init_from = None;
            }
            let model = build_segmentation_model(&model_spec, splits.feature_dim(), experiment.classes(), &device)?;
            let model = checkpoint.load_model(model)?;
            let grid = model_grid(&spec.model);
            let predicted = predict_segmentation(&model, &clouds, &neighborhoods, batch_size, grid.as_ref(), &device);
            let matrix = confusion(&clouds, &predicted, experiment.classes());
            let style = match spec.dataset {
                DatasetSpec::SemanticKitti { class_map: crate::config::DrivingClassMap::Paper7, .. } => PictureStyle::DrivingPaper7,
                DatasetSpec::SemanticKitti { .. } => PictureStyle::Driving,
                _ => PictureStyle::Indoor,
            };
            let report = Report::Segmentation(matrix.segmentation_report(&splits.class_names));
            (clouds.len(), burn::module::Module::num_params(&model), report, Predictions::Segmentation { clouds, predicted, style })
        }
        Task::Classification => {
            let splits = load_shapes(&experiment)?;
            let shapes = splits.get(split).to_vec();
            let neighborhoods = cloud_neighborhoods(&shapes, spec.neighbors)?;
            let model = build_classifier(&spec.model, crate::data::SHAPE_FEATURES, splits.class_names.len(), &device)?;
            let model = checkpoint.load_model(model)?;
            let predicted = predict_classes(&model, &shapes, &neighborhoods, batch_size, &device);
            let report = Report::Classification(ClassificationReport::new(&shapes, &predicted, &splits.class_names));
            (shapes.len(), burn::module::Module::num_params(&model), report, Predictions::Classification)
        }
        Task::Flow => {
            let splits = load_flow(&experiment)?;
            let pairs = splits.get(split).to_vec();
            let model = checkpoint.load_model(build_flow_model(&spec.model, &device)?)?;
            let grid = model_grid(&spec.model).expect("a flow network reads a grid");
            let predicted = predict_flow(&model, &pairs, batch_size, &grid, &device);
            let (network, zero) = flow_metrics(&pairs, &predicted);
            let report = Report::Flow { predicted: network, zero_flow: zero };
            (pairs.len(), burn::module::Module::num_params(&model), report, Predictions::Flow { pairs, predicted })
        }
    };
    Ok(CheckpointEvaluation {
        checkpoint: checkpoint.dir.display().to_string(),
        experiment: spec.name.clone(),
        split,
        device: spec.device,
        examples,
        parameters,
        megabytes: parameters as f64 * 4.0 / 1e6,
        report,
        predictions,
    })
}
