//! Training a per-point classifier: S3DIS, driving scenes and the generated rooms.

use burn::tensor::{Device, Tensor, TensorData};

use super::checkpoint::data_order_seed;
use super::loss::{class_weights, cross_entropy};
use super::task::{TrainingTask, Validation, percent};
use crate::config::Experiment;
use crate::data::{SegmentationCloud, SegmentationSplits, augment, cloud_neighborhoods, label_histogram, load_segmentation};
use crate::error::Result;
use crate::eval::{confusion, predict_segmentation};
use crate::geometry::{Neighborhood, VoxelGrid};
use crate::models::{SegmentationNet, build_segmentation_model, model_grid};

/// A segmentation experiment's data, loaded.
pub struct SegmentationTask<'a> {
    experiment: &'a Experiment,
    splits: SegmentationSplits,
    train_neighbors: Vec<Neighborhood>,
    val_neighbors: Vec<Neighborhood>,
    weights: Option<Vec<f32>>,
    grid: Option<VoxelGrid>,
}

impl<'a> SegmentationTask<'a> {
    /// Loads the clouds and their neighbourhoods.
    pub fn load(experiment: &'a Experiment) -> Result<Self> {
        let spec = experiment.spec();
        let splits = load_segmentation(experiment)?;
        let train_neighbors = cloud_neighborhoods(&splits.train, spec.neighbors)?;
        let val_neighbors = cloud_neighborhoods(&splits.val, spec.neighbors)?;
        let histogram = label_histogram(&splits.train, experiment.classes());
        let weights = class_weights(&spec.training.class_weights, &histogram);
        Ok(SegmentationTask { experiment, splits, train_neighbors, val_neighbors, weights, grid: model_grid(&spec.model) })
    }
}

/// The seed of example `index`'s augmentation in epoch `epoch`.
pub(crate) fn augmentation_seed(seed: u64, epoch: usize, index: usize) -> u64 {
    data_order_seed(seed, epoch) ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The clouds `batch` of `clouds`, augmented for epoch `epoch` when the experiment asks for it
/// (with fresh neighbourhoods: the positions moved), else as loaded.
pub(crate) fn training_clouds<'c>(
    experiment: &Experiment,
    clouds: &'c [SegmentationCloud],
    neighbors: &'c [Neighborhood],
    batch: &[usize],
    epoch: usize,
) -> Result<Vec<(std::borrow::Cow<'c, SegmentationCloud>, std::borrow::Cow<'c, Neighborhood>)>> {
    use std::borrow::Cow;
    let spec = experiment.spec();
    if spec.augmentation.is_identity() {
        return Ok(batch.iter().map(|&i| (Cow::Borrowed(&clouds[i]), Cow::Borrowed(&neighbors[i]))).collect());
    }
    let moved: Vec<SegmentationCloud> = batch
        .iter()
        .map(|&i| augment(&clouds[i], &spec.augmentation, augmentation_seed(spec.training.seed, epoch, i)))
        .collect();
    let found = cloud_neighborhoods(&moved, spec.neighbors)?;
    Ok(moved.into_iter().zip(found).map(|(c, n)| (Cow::Owned(c), Cow::Owned(n))).collect())
}

impl TrainingTask for SegmentationTask<'_> {
    type Model = SegmentationNet;

    fn train_len(&self) -> usize {
        self.splits.train.len()
    }

    fn build(&self, device: &Device) -> Result<SegmentationNet> {
        build_segmentation_model(&self.experiment.spec().model, self.splits.feature_dim(), self.experiment.classes(), device)
    }

    fn loss(&self, model: &SegmentationNet, batch: &[usize], epoch: usize, device: &Device) -> Result<(Tensor<1>, usize)> {
        let owned = training_clouds(self.experiment, &self.splits.train, &self.train_neighbors, batch, epoch)?;
        let pairs: Vec<(&SegmentationCloud, &Neighborhood)> = owned.iter().map(|(c, n)| (c.as_ref(), n.as_ref())).collect();
        let classes = self.experiment.classes();
        let batch = model.batch(&pairs, classes, self.grid.as_ref(), device);
        let points = batch.offsets.last().copied().unwrap_or(0);
        let weights = self.weights.as_ref().map(|w| Tensor::<1>::from_data(TensorData::new(w.clone(), [classes]), device));
        let logits = model.forward(&batch);
        Ok((cross_entropy(logits, batch.labels, weights, batch.labelled), points))
    }

    fn validate(&self, model: &SegmentationNet, device: &Device) -> Option<Validation> {
        if self.splits.val.is_empty() {
            return None;
        }
        let batch_size = self.experiment.spec().training.batch_size;
        let predictions = predict_segmentation(model, &self.splits.val, &self.val_neighbors, batch_size, self.grid.as_ref(), device);
        let matrix = confusion(&self.splits.val, &predictions, self.experiment.classes());
        let (miou, macc, acc) = (matrix.mean_iou(), matrix.mean_accuracy(), matrix.point_accuracy());
        let metrics = [("val_miou", miou), ("val_macc", macc), ("val_point_acc", acc)]
            .into_iter()
            .filter_map(|(name, v)| v.map(|v| (name, v)))
            .collect();
        Some(Validation {
            metrics,
            score: miou.map(|v| ("val_miou", v, true)),
            summary: format!("val mIoU {}  mAcc {}  pointAcc {}", percent(miou), percent(macc), percent(acc)),
        })
    }

    fn describe(&self) -> String {
        format!("{} training clouds, {} validation clouds", self.splits.train.len(), self.splits.val.len())
    }
}
