//! Training a per-point classifier: S3DIS, driving scenes and the generated rooms. The clouds
//! are listed at start-up and read when a batch needs them; every epoch draws fresh examples.

use burn::tensor::{Device, Tensor, TensorData};

use super::loss::{class_weights, cross_entropy_sum};
use super::task::{LossSum, TrainingTask, Validation, percent};
use crate::checkpoint::data_order_seed;
use crate::experiment::Experiment;
use std::sync::Arc;

use crate::data::{ExampleCache, ExampleSpec, SegmentationCloud, SegmentationSplits, Split, augment, draw_example};
use crate::error::{PccnError, Result};
use crate::eval::evaluate_segmentation;
use crate::experiment::list_segmentation;
use crate::geometry::{Neighborhood, VoxelGrid};
use crate::models::{SegmentationNet, model_grid};

/// A segmentation experiment's data, listed.
pub struct SegmentationTask<'a> {
    experiment: &'a Experiment,
    dataset: SegmentationSplits,
    weights: Option<Vec<f32>>,
    grid: Option<VoxelGrid>,
    /// Examples that are the same every epoch (every point, no augmentation), kept once made.
    unchanging: Option<ExampleCache<(SegmentationCloud, Neighborhood)>>,
}

/// Bytes of unchanging training examples kept in memory (beyond it they are read every epoch).
const UNCHANGING_EXAMPLES_BUDGET: usize = 512 << 20;

impl<'a> SegmentationTask<'a> {
    /// Lists the clouds (reading only the dataset index, or counting the clouds it lacks).
    pub fn load(experiment: &'a Experiment) -> Result<Self> {
        let spec = experiment.spec();
        let dataset = list_segmentation(experiment)?;
        if dataset.train.is_empty() {
            return Err(PccnError::format(experiment.path(), "the dataset's training split holds no cloud"));
        }
        let weights = class_weights(&spec.training.class_weights, &dataset.histogram(Split::Train));
        let same_every_epoch = spec.sampling.train == ExampleSpec::All && spec.augmentation.is_identity();
        let unchanging = same_every_epoch.then(|| ExampleCache::new(UNCHANGING_EXAMPLES_BUDGET));
        Ok(SegmentationTask { experiment, dataset, weights, grid: model_grid(&spec.model), unchanging })
    }
}

/// The seed of example `index`'s augmentation in epoch `epoch`.
pub(crate) fn augmentation_seed(seed: u64, epoch: usize, index: usize) -> u64 {
    data_order_seed(seed, epoch) ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The seed of the points example `index` draws from its cloud in epoch `epoch`.
pub(crate) fn example_seed(seed: u64, epoch: usize, index: usize) -> u64 {
    augmentation_seed(seed, epoch, index).rotate_left(17) ^ 0xC2B2_AE3D_27D4_EB4F
}

/// A training cloud with its neighbourhood, found in `window`; errors name the cloud.
pub(crate) fn with_neighborhood(
    cloud: SegmentationCloud,
    window: crate::geometry::NeighborWindow,
) -> Result<(SegmentationCloud, Neighborhood)> {
    let neighborhood = cloud.neighborhood(window).map_err(|e| PccnError::format(&cloud.name, e.to_string()))?;
    Ok((cloud, neighborhood))
}

impl TrainingTask for SegmentationTask<'_> {
    type Model = SegmentationNet;
    type Example = Arc<(SegmentationCloud, Neighborhood)>;

    fn train_len(&self) -> usize {
        self.dataset.train.len() * self.experiment.spec().sampling.examples_per_cloud
    }

    fn build(&self, device: &Device) -> Result<SegmentationNet> {
        let spec = &self.experiment.spec().model;
        let classes = self.experiment.classes();
        // A 3D-FCN + PCCN starts from a trained 3D-FCN: read here, when training starts, and
        // nowhere else (evaluation loads every weight from the run's own checkpoint).
        let fcn_features = match spec.pretrained_fcn() {
            Some((fcn, path)) => Some(crate::models::trained_fcn_features(path, fcn, classes, device)?),
            None => None,
        };
        crate::models::build_segmentation_model_with(spec, self.dataset.feature_dim, classes, fcn_features, device)
    }

    fn prepare(&self, batch: &[usize], epoch: usize) -> Result<Vec<Self::Example>> {
        let spec = self.experiment.spec();
        let per_cloud = spec.sampling.examples_per_cloud;
        let make = |example: usize| -> Result<(SegmentationCloud, Neighborhood)> {
            let cloud = self.dataset.train[example / per_cloud].read()?;
            let seed = spec.training.seed;
            let drawn = draw_example(&cloud, &spec.sampling.train, example_seed(seed, epoch, example));
            drop(cloud);
            let moved = augment(&drawn, &spec.augmentation, augmentation_seed(seed, epoch, example));
            with_neighborhood(moved, spec.neighbors)
        };
        let bytes = |(cloud, neighbors): &(SegmentationCloud, Neighborhood)| {
            4 * (cloud.positions.len() + cloud.features.len() + cloud.labels.len() + neighbors.indices.len()) + neighbors.valid.len()
        };
        batch
            .iter()
            .map(|&example| match &self.unchanging {
                Some(cache) => cache.get_or_make(example, bytes, || make(example)),
                None => make(example).map(Arc::new),
            })
            .collect()
    }

    fn loss_sum(&self, model: &SegmentationNet, batch: Vec<Self::Example>, device: &Device) -> Result<LossSum> {
        let pairs: Vec<(&SegmentationCloud, &Neighborhood)> = batch.iter().map(|example| (&example.0, &example.1)).collect();
        let classes = self.experiment.classes();
        let batch = model.batch(&pairs, classes, self.grid.as_ref(), device);
        let points = batch.offsets.last().copied().unwrap_or(0);
        let weights = self.weights.as_ref().map(|w| Tensor::<1>::from_data(TensorData::new(w.clone(), [classes]), device));
        let (logits, penalty) = model.forward_with_penalty(&batch);
        let (sum, weight) = cross_entropy_sum(logits, batch.labels, weights, batch.labelled);
        // The feature transform's regulariser is a mean over the clouds: summed back here.
        let regulariser = penalty.map(|mean| mean.mul_scalar(pairs.len() as f32));
        Ok(LossSum { sum, weight: weight.into_scalar::<f32>() as f64, regulariser, examples: pairs.len(), points })
    }

    fn validate(&self, model: &SegmentationNet, device: &Device) -> Result<Option<Validation>> {
        if self.dataset.val.is_empty() {
            return Ok(None);
        }
        let spec = self.experiment.spec();
        let matrix = evaluate_segmentation(
            model,
            &self.dataset.val,
            &spec.sampling.eval,
            spec.neighbors,
            self.experiment.classes(),
            self.grid.as_ref(),
            device,
            spec.training.prefetch.min(1),
            |_, _, _| Ok(()),
        )?;
        let (miou, macc, acc) = (matrix.mean_iou(), matrix.mean_accuracy(), matrix.point_accuracy());
        let all = matrix.mean_iou_all_classes();
        let metrics = [("val_miou", miou), ("val_miou_all_classes", all), ("val_macc", macc), ("val_point_acc", acc)]
            .into_iter()
            .filter_map(|(name, v)| v.map(|v| (name, v)))
            .collect();
        Ok(Some(Validation {
            metrics,
            score: miou.map(|v| ("val_miou", v, true)),
            summary: format!("val mIoU {}  mAcc {}  pointAcc {}", percent(miou), percent(macc), percent(acc)),
            per_class_iou: (0..matrix.classes()).filter_map(|c| Some((self.dataset.class_names.get(c)?.clone(), matrix.iou(c)?))).collect(),
        }))
    }

    fn class_names(&self) -> Vec<String> {
        self.dataset.class_names.clone()
    }

    fn describe(&self) -> String {
        let points = |entries: &[crate::data::CloudEntry]| entries.iter().map(|e| e.points).sum::<u64>();
        format!(
            "{} training clouds ({} points, {} examples per epoch), {} validation clouds ({} points)",
            self.dataset.train.len(),
            points(&self.dataset.train),
            self.train_len(),
            self.dataset.val.len(),
            points(&self.dataset.val)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::Overrides;

    fn experiment(sampling: &str) -> Experiment {
        let text = format!(
            r#"Experiment(
    name: "fresh",
    dataset: SyntheticRooms(train_rooms: 3, val_rooms: 1, test_rooms: 1, points_per_room: 2000, seed: 2),
    sampling: {sampling},
    model: IndoorPccn(layers: 1, hidden: 4, last: 4, kernel_hidden: [4]),
    training: (epochs: 2, batch_size: 2, learning_rate: 0.01),
    neighbors: Knn(k: 4),
)"#
        );
        Experiment::from_source(std::path::Path::new("fresh.ron"), &text, &Overrides::default()).unwrap()
    }

    #[test]
    fn every_epoch_draws_fresh_examples_fixed_by_seed_epoch_and_position() {
        let experiment = experiment("(train: Nearest(points: 300), examples_per_cloud: 2)");
        let task = SegmentationTask::load(&experiment).unwrap();
        assert_eq!(task.train_len(), 6, "3 rooms x 2 examples");
        let labels = |batch: &[usize], epoch| -> Vec<Vec<f32>> {
            task.prepare(batch, epoch).unwrap().into_iter().map(|e| e.0.positions.clone()).collect()
        };
        let first = labels(&[0, 1], 0);
        assert_eq!(first, labels(&[0, 1], 0), "the same seed, epoch and example draw the same points");
        assert_eq!(first[0].len(), 300 * 3);
        assert_ne!(first[0], first[1], "two examples of one room differ");
        assert_ne!(first, labels(&[0, 1], 1), "the next epoch draws afresh");
    }

    #[test]
    fn all_points_is_the_default() {
        let experiment = experiment("()");
        let task = SegmentationTask::load(&experiment).unwrap();
        let batch = task.prepare(&[2], 0).unwrap();
        assert_eq!(batch[0].0.len(), 2000);
        assert_eq!(batch[0].1.queries, 2000);
    }
}
