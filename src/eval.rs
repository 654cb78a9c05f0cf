//! Evaluation: predictions of a segmentation model, their metrics, and prediction files.

use std::path::Path;

use burn::tensor::Device;

use crate::data::{INDOOR_CLASSES, SegmentationBatch, SegmentationCloud};
use crate::error::{PccnError, Result};
use crate::geometry::Neighborhood;
use crate::io::{write_npy_i64, write_ply};
use crate::metrics::ConfusionMatrix;
use crate::models::IndoorPccn;

/// The predicted class of every point of every cloud, `batch_size` clouds at a time.
pub fn predict_segmentation(
    model: &IndoorPccn,
    clouds: &[SegmentationCloud],
    neighborhoods: &[Neighborhood],
    batch_size: usize,
    device: &Device,
) -> Vec<Vec<u32>> {
    let mut predictions = Vec::with_capacity(clouds.len());
    let pairs: Vec<(&SegmentationCloud, &Neighborhood)> = clouds.iter().zip(neighborhoods).collect();
    for chunk in pairs.chunks(batch_size.max(1)) {
        let batch = SegmentationBatch::new(chunk, usize::MAX, device);
        let logits = model.forward(batch.features, batch.positions, &batch.neighbors, &batch.offsets);
        let classes: Vec<i64> = logits.argmax(1).into_data().convert::<i64>().try_to_vec::<i64>().expect("int data");
        for w in batch.offsets.windows(2) {
            predictions.push(classes[w[0]..w[1]].iter().map(|&c| c as u32).collect());
        }
    }
    predictions
}

/// The confusion matrix of `predictions` against the clouds' labels; for a subsampled cloud,
/// against every original point (see [`full_predictions`]).
pub fn confusion(clouds: &[SegmentationCloud], predictions: &[Vec<u32>], classes: usize) -> ConfusionMatrix {
    let mut matrix = ConfusionMatrix::new(classes);
    for (cloud, predicted) in clouds.iter().zip(predictions) {
        match &cloud.full {
            Some(full) => matrix.add_all(&full.labels, &full_predictions(cloud, predicted)),
            None => matrix.add_all(&cloud.labels, predicted),
        }
    }
    matrix
}

/// Predictions for every original point of a subsampled cloud: each takes the prediction of its
/// nearest sampled point. For a cloud that is not a sample, the predictions themselves.
pub fn full_predictions(cloud: &SegmentationCloud, predicted: &[u32]) -> Vec<u32> {
    match &cloud.full {
        Some(full) => full.nearest_sample.iter().map(|&j| predicted[j as usize]).collect(),
        None => predicted.to_vec(),
    }
}

/// Writes, per cloud, `<name>.pred.npy` and `<name>.labels.npy` (int64 `[n]`) and three
/// coloured PLY files: `<name>.gt.ply`, `<name>.pred.ply` (class colours) and
/// `<name>.errors.ply` (green where right, red where wrong).
pub fn save_predictions(dir: &Path, clouds: &[SegmentationCloud], predictions: &[Vec<u32>]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let colour = |c: u32| INDOOR_CLASSES.get(c as usize).map_or([255, 255, 255], |k| k.colour);
    for (cloud, sampled) in clouds.iter().zip(predictions) {
        // A subsampled cloud is written with every original point.
        let (positions, labels) = match &cloud.full {
            Some(full) => (&full.positions, &full.labels),
            None => (&cloud.positions, &cloud.labels),
        };
        let predicted = &full_predictions(cloud, sampled);
        let n = labels.len();
        let as_i64 = |v: &[u32]| v.iter().map(|&x| x as i64).collect::<Vec<_>>();
        write_npy_i64(&dir.join(format!("{}.pred.npy", cloud.name)), &[n], &as_i64(predicted))?;
        write_npy_i64(&dir.join(format!("{}.labels.npy", cloud.name)), &[n], &as_i64(labels))?;
        let gt: Vec<[u8; 3]> = labels.iter().map(|&c| colour(c)).collect();
        let pred: Vec<[u8; 3]> = predicted.iter().map(|&c| colour(c)).collect();
        let errors: Vec<[u8; 3]> =
            labels.iter().zip(predicted).map(|(t, p)| if t == p { [40, 200, 40] } else { [230, 30, 30] }).collect();
        write_ply(&dir.join(format!("{}.gt.ply", cloud.name)), positions, &gt)?;
        write_ply(&dir.join(format!("{}.pred.ply", cloud.name)), positions, &pred)?;
        write_ply(&dir.join(format!("{}.errors.ply", cloud.name)), positions, &errors)?;
    }
    Ok(())
}

/// What `pccn-eval` reports for a segmentation checkpoint.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SegmentationEvaluation {
    /// The checkpoint folder evaluated.
    pub checkpoint: String,
    /// The split.
    pub split: crate::data::Split,
    /// The device it ran on.
    pub device: crate::DeviceChoice,
    /// Clouds evaluated.
    pub clouds: usize,
    /// The metrics.
    pub metrics: crate::metrics::SegmentationReport,
}

/// Loads `checkpoint` (a run folder, a checkpoint folder or a file in one), predicts the
/// `split` of its experiment (or of `config`, when given) and scores it.
pub fn evaluate_checkpoint(
    checkpoint: &Path,
    config: Option<&Path>,
    overrides: &crate::config::Overrides,
    split: crate::data::Split,
) -> Result<(SegmentationEvaluation, Vec<SegmentationCloud>, Vec<Vec<u32>>)> {
    use crate::config::Experiment;
    let checkpoint = crate::train::Checkpoint::open(checkpoint)?;
    let experiment = match config {
        Some(path) => Experiment::load(path, overrides)?,
        None => {
            let origin = checkpoint.dir.join("state.json");
            Experiment::from_source(&origin, &checkpoint.state.experiment, overrides)?
        }
    };
    let splits = crate::data::load_segmentation(&experiment)?;
    let clouds = splits.get(split).to_vec();
    let neighborhoods = crate::data::cloud_neighborhoods(&clouds, experiment.spec().neighbors)?;
    let device_choice = experiment.spec().device;
    let device = device_choice.device();
    let model = crate::models::build_segmentation_model(&experiment.spec().model, splits.feature_dim(), experiment.classes(), &device);
    let model = checkpoint.load_model(model)?;
    let predictions = predict_segmentation(&model, &clouds, &neighborhoods, experiment.spec().training.batch_size, &device);
    let matrix = confusion(&clouds, &predictions, experiment.classes());
    let evaluation = SegmentationEvaluation {
        checkpoint: checkpoint.dir.display().to_string(),
        split,
        device: device_choice,
        clouds: clouds.len(),
        metrics: matrix.segmentation_report(&splits.class_names),
    };
    Ok((evaluation, clouds, predictions))
}
