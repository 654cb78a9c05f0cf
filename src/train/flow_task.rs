//! Training the lidar flow network: mean squared error at every polishing layer.

use burn::tensor::{Device, Tensor};

use super::segmentation_task::augmentation_seed;
use super::task::{LossSum, TrainingTask, Validation};
use crate::data::{FlowBatch, FlowSample, FlowSplits, Split};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::experiment::load_flow;
use crate::geometry::{CloudBatch, NeighborWindow, VoxelGrid, search_neighbors};
use crate::models::{FlowNet, model_grid};
use crate::nn::sum_all;
use crate::rng::SplitMix64;

/// A flow experiment's pairs, loaded.
pub struct FlowTask<'a> {
    experiment: &'a Experiment,
    splits: FlowSplits,
    grid: VoxelGrid,
}

impl<'a> FlowTask<'a> {
    /// Lists the pairs (each is read and searched when a batch needs it).
    pub fn load(experiment: &'a Experiment) -> Result<Self> {
        let grid = model_grid(&experiment.spec().model).ok_or_else(|| {
            crate::PccnError::Unsupported(format!("{}: the flow network reads an occupancy grid", experiment.path().display()))
        })?;
        Ok(FlowTask { experiment, splits: load_flow(experiment)?, grid })
    }
}

/// The sum over layers of the mean squared error of each layer's flow, `[1]`.
pub fn multi_layer_mse(flows: Vec<Tensor<2>>, truth: Tensor<2>) -> Tensor<1> {
    let [points, _] = truth.dims();
    multi_layer_squared_error(flows, truth).div_scalar(points.max(1) as f32)
}

/// [`multi_layer_mse`] before the division by the points: the squared flow errors summed over
/// the points and the layers, `[1]`.
pub fn multi_layer_squared_error(flows: Vec<Tensor<2>>, truth: Tensor<2>) -> Tensor<1> {
    flows.into_iter().map(|f| sum_all((f - truth.clone()).powi_scalar(2))).reduce(|a, b| a + b).expect("at least one layer")
}

/// `pair` with its second frame moved so that the mean flow becomes a random translation
/// (uniform in `[-shift, shift]` per axis, drawn from `seed`): the few training pairs stop
/// teaching one mean motion each, and the true flow moves with the frame. The cross-frame
/// neighbours are found again.
pub fn shift_second_frame(pair: &FlowSample, shift: f32, window: NeighborWindow, seed: u64) -> Result<FlowSample> {
    let mut rng = SplitMix64::new(seed);
    let n = pair.len().max(1) as f32;
    let mean: [f32; 3] = std::array::from_fn(|a| pair.flow.chunks_exact(3).map(|f| f[a]).sum::<f32>() / n);
    let t: [f32; 3] = std::array::from_fn(|a| rng.uniform_in(-shift, shift) - mean[a]);
    let moved = |v: &[f32]| -> Vec<f32> { v.chunks_exact(3).flat_map(|p| [p[0] + t[0], p[1] + t[1], p[2] + t[2]]).collect() };
    let target = moved(&pair.target);
    let flow = moved(&pair.flow);
    let full_frames = [pair.full_frames[0].clone(), moved(&pair.full_frames[1])];
    let cross_neighbors = search_neighbors(&CloudBatch::single(target.clone(), 3), &CloudBatch::single(pair.source.clone(), 3), window)
        .map_err(|e| crate::PccnError::format(&pair.name, e.to_string()))?;
    Ok(FlowSample { target, flow, cross_neighbors, full_frames, ..pair.clone() })
}

impl TrainingTask for FlowTask<'_> {
    type Model = FlowNet;
    type Example = FlowSample;

    fn train_len(&self) -> usize {
        self.splits.train.len()
    }

    fn build(&self, device: &Device) -> Result<FlowNet> {
        let spec = &self.experiment.spec().model;
        // A 3D-FCN + PCCN starts from a trained 3D-FCN: read here, when training starts, and
        // nowhere else (evaluation loads every weight from the run's own checkpoint).
        let fcn = match spec.pretrained_flow_fcn() {
            Some((fcn, path)) => Some(crate::models::trained_flow_fcn(path, fcn, device)?),
            None => None,
        };
        crate::models::build_flow_model_with(spec, fcn, device)
    }

    fn prepare(&self, batch: &[usize], epoch: usize) -> Result<Vec<Self::Example>> {
        let spec = self.experiment.spec();
        let shift = spec.augmentation.shift_second_frame;
        batch
            .iter()
            .map(|&i| {
                let pair = self.splits.sample(Split::Train, i)?;
                if shift > 0.0 {
                    let seed = augmentation_seed(spec.training.seed, epoch, i);
                    shift_second_frame(&pair, shift, spec.neighbors, seed)
                } else {
                    Ok(pair)
                }
            })
            .collect()
    }

    fn loss_sum(&self, model: &FlowNet, batch: Vec<Self::Example>, device: &Device) -> Result<LossSum> {
        let pairs: Vec<&FlowSample> = batch.iter().collect();
        let batch = FlowBatch::new(&pairs, &self.grid, model.stride(), device);
        let points = batch.offsets.last().copied().unwrap_or(0);
        let flows = model.forward_batch(&batch);
        let [truths, _] = batch.flow.dims();
        let sum = multi_layer_squared_error(flows, batch.flow);
        Ok(LossSum { sum, weight: truths as f64, regulariser: None, examples: pairs.len(), points })
    }

    fn validate(&self, _model: &FlowNet, _device: &Device) -> Result<Option<Validation>> {
        // The pairs are split into training and test only; the test pairs are for pccn-eval.
        Ok(None)
    }

    fn class_names(&self) -> Vec<String> {
        Vec::new()
    }

    fn describe(&self) -> String {
        format!("{} training pairs", self.splits.train.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Neighborhood;

    #[test]
    fn a_shifted_second_frame_shifts_the_flow_by_the_same_vector() {
        let source = vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0];
        let target = vec![0.5, 0.0, 0.0, 1.5, 0.0, 0.0, 0.5, 2.0, 0.0];
        let flow = vec![0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0];
        let none = Neighborhood { indices: vec![], valid: vec![], queries: 0, k: 1 };
        let full_frames = [source.clone(), target.clone()];
        let pair =
            FlowSample { name: "p".into(), source, target, flow, source_neighbors: none.clone(), cross_neighbors: none, full_frames };
        let moved = shift_second_frame(&pair, 1.0, NeighborWindow::Knn { k: 2 }, 9).unwrap();
        let delta: Vec<f32> = moved.target.iter().zip(&pair.target).map(|(a, b)| a - b).collect();
        let flow_delta: Vec<f32> = moved.flow.iter().zip(&pair.flow).map(|(a, b)| a - b).collect();
        assert_eq!(delta, flow_delta);
        // The mean flow (0.5, 0, 0) is replaced by a translation within 1 m per axis.
        assert!(delta[..3] == delta[3..6]);
        let mean: Vec<f32> = (0..3).map(|a| moved.flow.chunks_exact(3).map(|f| f[a]).sum::<f32>() / 3.0).collect();
        assert!(mean.iter().all(|m| m.abs() <= 1.0 + 1e-6), "{mean:?}");
        assert_eq!(moved.cross_neighbors.queries, 3);
    }
}
