//! Training the lidar flow network: mean squared error at every polishing layer.

use burn::tensor::{Device, Tensor};

use super::task::{TrainingTask, Validation};
use crate::config::Experiment;
use crate::data::{FlowBatch, FlowSample, FlowSplits, load_flow};
use crate::error::Result;
use crate::geometry::VoxelGrid;
use crate::models::{FlowNet, build_flow_model, model_grid};

/// A flow experiment's pairs, loaded.
pub struct FlowTask<'a> {
    experiment: &'a Experiment,
    splits: FlowSplits,
    grid: VoxelGrid,
}

impl<'a> FlowTask<'a> {
    /// Loads the pairs and their neighbourhoods.
    pub fn load(experiment: &'a Experiment) -> Result<Self> {
        let grid = model_grid(&experiment.spec().model).ok_or_else(|| {
            crate::PccnError::Unsupported(format!("{}: the flow network reads an occupancy grid", experiment.path().display()))
        })?;
        Ok(FlowTask { experiment, splits: load_flow(experiment)?, grid })
    }
}

/// The sum over layers of the mean squared error of each layer's flow, `[1]`.
pub fn multi_layer_mse(flows: Vec<Tensor<2>>, truth: Tensor<2>) -> Tensor<1> {
    flows.into_iter().map(|f| (f - truth.clone()).powi_scalar(2).sum_dim(1).mean()).reduce(|a, b| a + b).expect("at least one layer")
}

impl TrainingTask for FlowTask<'_> {
    type Model = FlowNet;

    fn train_len(&self) -> usize {
        self.splits.train.len()
    }

    fn build(&self, device: &Device) -> Result<FlowNet> {
        build_flow_model(&self.experiment.spec().model, device)
    }

    fn loss(&self, model: &FlowNet, batch: &[usize], _epoch: usize, device: &Device) -> Result<(Tensor<1>, usize)> {
        let pairs: Vec<&FlowSample> = batch.iter().map(|&i| &self.splits.train[i]).collect();
        let batch = FlowBatch::new(&pairs, &self.grid, model.fcn.stride(), device);
        let points = batch.offsets.last().copied().unwrap_or(0);
        let flows = model.forward(
            batch.voxels.occupancy.clone(),
            &batch.voxels.sampler,
            batch.source.clone(),
            batch.target.clone(),
            &batch.source_neighbors,
            &batch.cross_neighbors,
        );
        Ok((multi_layer_mse(flows, batch.flow), points))
    }

    fn validate(&self, _model: &FlowNet, _device: &Device) -> Option<Validation> {
        // The pairs are split into training and test only; the test pairs are for pccn-eval.
        None
    }

    fn describe(&self) -> String {
        format!("{} training pairs", self.splits.train.len())
    }
}
