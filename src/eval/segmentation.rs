//! Segmentation: predictions of a per-point classifier, their metrics, and prediction files.

use std::path::Path;

use burn::tensor::Device;

use crate::data::{INDOOR_CLASSES, SegmentationCloud};
use crate::error::{PccnError, Result};
use crate::geometry::Neighborhood;
use crate::io::{write_npy_i64, write_ply};
use crate::metrics::ConfusionMatrix;
use crate::geometry::VoxelGrid;
use crate::models::SegmentationNet;

/// The predicted class of every point of every cloud, `batch_size` clouds at a time.
pub fn predict_segmentation(
    model: &SegmentationNet,
    clouds: &[SegmentationCloud],
    neighborhoods: &[Neighborhood],
    batch_size: usize,
    grid: Option<&VoxelGrid>,
    device: &Device,
) -> Vec<Vec<u32>> {
    let mut predictions = Vec::with_capacity(clouds.len());
    let pairs: Vec<(&SegmentationCloud, &Neighborhood)> = clouds.iter().zip(neighborhoods).collect();
    for chunk in pairs.chunks(batch_size.max(1)) {
        let batch = model.batch(chunk, usize::MAX, grid, device);
        let logits = model.forward(&batch);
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

/// How prediction files are coloured: the indoor classes' colours, or the driving palette (with
/// bird's-eye-view pictures, as in the paper's figures).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PictureStyle {
    /// S3DIS colours, PLY files only.
    Indoor,
    /// SemanticKITTI's 19-class colours; also `<name>.bev.png`: ground truth, prediction and
    /// errors from above.
    Driving,
    /// The paper's 7 driving classes, coloured apart; also `<name>.bev.png`.
    DrivingPaper7,
}

/// Writes, per cloud, `<name>.pred.npy` and `<name>.labels.npy` (int64 `[n]`) and three
/// coloured PLY files: `<name>.gt.ply`, `<name>.pred.ply` (class colours) and
/// `<name>.errors.ply` (green where right, red where wrong); for driving scenes also the
/// bird's-eye-view picture `<name>.bev.png`.
pub fn save_predictions(dir: &Path, clouds: &[SegmentationCloud], predictions: &[Vec<u32>], style: PictureStyle) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let colour = |c: u32| match style {
        PictureStyle::Indoor => INDOOR_CLASSES.get(c as usize).map_or([255, 255, 255], |k| k.colour),
        PictureStyle::Driving => crate::viz::class_palette(c),
        PictureStyle::DrivingPaper7 => crate::viz::paper_7_palette(c),
    };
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
        if style != PictureStyle::Indoor {
            let picture = crate::viz::segmentation_figure(positions, labels, predicted, &colour, Some(crate::data::IGNORE_LABEL), 1200);
            crate::viz::write_png(&dir.join(format!("{}.bev.png", cloud.name)), &picture)?;
        }
    }
    Ok(())
}
