//! Evaluation: predictions of each kind of network, their metrics, prediction files and
//! pictures, and the scoring of a saved checkpoint.

mod checkpoint_eval;
mod classification;
mod flow;
mod segmentation;

pub use checkpoint_eval::{CheckpointEvaluation, Report, evaluate_checkpoint};
pub use classification::{ClassificationReport, predict_classes};
pub use flow::{flow_metrics, predict_flow, save_flow_predictions};
pub use segmentation::{PictureStyle, confusion, full_predictions, predict_segmentation, save_predictions};
