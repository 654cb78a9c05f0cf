//! Evaluation: predictions of each kind of network, their metrics, prediction files and
//! pictures, and the scoring of a saved checkpoint.

mod checkpoint_eval;
mod classification;
mod flow;
mod segmentation;
mod trained_model;

pub use checkpoint_eval::{CheckpointEvaluation, EvalOptions, Report, evaluate_checkpoint};
pub use classification::{ClassificationReport, predict_classes};
pub use flow::{evaluate_flow, flow_metrics, predict_flow, save_flow_predictions};
pub use segmentation::{
    PlannedCloud, evaluate_segmentation, plan_cloud, plan_read_cloud, predict_planned, predict_planned_reporting, save_cloud_predictions,
};
pub use trained_model::TrainedRun;
