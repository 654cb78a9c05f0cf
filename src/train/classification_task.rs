//! Training a shape classifier (ModelNet40).

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::loss::cross_entropy_sum;
use super::segmentation_task::{augmentation_seed, with_neighborhood};
use super::task::{LossSum, TrainingTask, Validation};
use crate::data::{SegmentationBatch, SegmentationCloud, ShapeSplits, augment, cloud_neighborhoods};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::experiment::load_shapes;
use crate::geometry::Neighborhood;
use crate::models::{ShapeClassifier, build_classifier};

/// A classification experiment's shapes, loaded.
pub struct ClassificationTask<'a> {
    experiment: &'a Experiment,
    splits: ShapeSplits,
    train_neighbors: Vec<Neighborhood>,
}

impl<'a> ClassificationTask<'a> {
    /// Loads the shapes and their neighbourhoods.
    pub fn load(experiment: &'a Experiment) -> Result<Self> {
        let splits = load_shapes(experiment)?;
        let train_neighbors = cloud_neighborhoods(&splits.train, experiment.spec().neighbors)?;
        Ok(ClassificationTask { experiment, splits, train_neighbors })
    }
}

impl TrainingTask for ClassificationTask<'_> {
    type Model = ShapeClassifier;
    type Example = (SegmentationCloud, Neighborhood);

    fn train_len(&self) -> usize {
        self.splits.train.len()
    }

    fn build(&self, device: &Device) -> Result<ShapeClassifier> {
        build_classifier(&self.experiment.spec().model, crate::data::SHAPE_FEATURES, self.splits.class_names.len(), device)
    }

    fn prepare(&self, batch: &[usize], epoch: usize) -> Result<Vec<Self::Example>> {
        let spec = self.experiment.spec();
        batch
            .iter()
            .map(|&i| {
                let shape = &self.splits.train[i];
                if spec.augmentation.is_identity() {
                    return Ok((shape.clone(), self.train_neighbors[i].clone()));
                }
                with_neighborhood(augment(shape, &spec.augmentation, augmentation_seed(spec.training.seed, epoch, i)), spec.neighbors)
            })
            .collect()
    }

    fn loss_sum(&self, model: &ShapeClassifier, batch: Vec<Self::Example>, device: &Device) -> Result<LossSum> {
        let pairs: Vec<(&SegmentationCloud, &Neighborhood)> = batch.iter().map(|(c, n)| (c, n)).collect();
        let classes: Vec<i64> = pairs.iter().map(|(c, _)| c.labels.first().copied().unwrap_or(0) as i64).collect();
        let shapes = classes.len();
        let batch = SegmentationBatch::new(&pairs, usize::MAX, device);
        let points = batch.offsets.last().copied().unwrap_or(0);
        let logits = model.forward(batch.features, batch.positions, &batch.neighbors, &batch.offsets);
        let labels = Tensor::<1, Int>::from_data(TensorData::new(classes, [shapes]), device);
        let (sum, _) = cross_entropy_sum(logits, labels, None, None);
        Ok(LossSum { sum, weight: shapes as f64, regulariser: None, examples: shapes, points })
    }

    fn validate(&self, _model: &ShapeClassifier, _device: &Device) -> Result<Option<Validation>> {
        // ModelNet has no validation split; the test split is for pccn-eval only.
        Ok(None)
    }

    fn class_names(&self) -> Vec<String> {
        self.splits.class_names.clone()
    }

    fn describe(&self) -> String {
        format!("{} training shapes in {} classes", self.splits.train.len(), self.splits.class_names.len())
    }
}
