//! The paper's driving-scene segmentation network: a deep stack of residual continuous
//! convolutions (16 in the paper) with batch norm and ReLU over xyz + intensity, and a fully
//! connected layer to the classes.

use serde::{Deserialize, Serialize};

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use crate::config::{ConfigCheck, ConfigError};
use crate::nn::{ContinuousConvConfig, NeighborTensors, ResidualBlock, ResidualBlockConfig, blocks_and_head_flops, linear_rows};

/// `DrivingPccn(layers: 16, hidden: 32, kernel_hidden: [32])` in an experiment file: residual
/// continuous convolutions (16 in the paper), batch norm, ReLU, a fully connected layer to the
/// classes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivingPccnSpec {
    /// Residual continuous convolution layers.
    pub layers: usize,
    /// Features of every layer.
    pub hidden: usize,
    /// Hidden widths of each layer's kernel MLP.
    pub kernel_hidden: Vec<usize>,
}

impl DrivingPccnSpec {
    /// Checks the values (errors locate the field under `model`).
    pub fn check(&self, check: &ConfigCheck) -> Result<(), ConfigError> {
        check.positive(&["model", "layers"], self.layers)?;
        check.positive(&["model", "hidden"], self.hidden)?;
        check.widths(&["model", "kernel_hidden"], &self.kernel_hidden)
    }

    /// The network's config for `in_features` inputs per point and `classes` outputs.
    pub fn config(&self, in_features: usize, classes: usize) -> DrivingPccnConfig {
        DrivingPccnConfig::new(in_features, classes)
            .with_layers(self.layers)
            .with_hidden(self.hidden)
            .with_kernel_hidden(self.kernel_hidden.clone())
    }
}

/// Configuration of a [`DrivingPccn`].
#[derive(Config, Debug)]
pub struct DrivingPccnConfig {
    /// Input features per point (4: xyz + intensity).
    pub in_features: usize,
    /// Classes to predict.
    pub classes: usize,
    /// Residual continuous convolution layers (16 in the paper).
    #[config(default = 16)]
    pub layers: usize,
    /// Features of every layer (the paper does not give it; its 9.34 MB model with a 32-wide
    /// kernel MLP gives 368, configs/driving.ron; the default 32 is the indoor width).
    #[config(default = 32)]
    pub hidden: usize,
    /// Hidden widths of each kernel MLP.
    #[config(default = "vec![32]")]
    pub kernel_hidden: Vec<usize>,
}

/// Per-point class scores for lidar scans.
#[derive(Module, Debug)]
pub struct DrivingPccn {
    /// The residual blocks; the first projects its skip path to `hidden`.
    pub blocks: Vec<ResidualBlock>,
    /// `[hidden, classes]`.
    pub head: Linear,
}

impl DrivingPccnConfig {
    /// Builds the network.
    pub fn init(&self, device: &Device) -> DrivingPccn {
        assert!(self.layers >= 1, "layers must be at least 1, got {}", self.layers);
        let blocks = (0..self.layers)
            .map(|i| {
                let input = if i == 0 { self.in_features } else { self.hidden };
                let conv = ContinuousConvConfig::new(input, self.hidden).with_kernel_hidden(self.kernel_hidden.clone());
                ResidualBlockConfig::new(conv).init(device)
            })
            .collect();
        DrivingPccn { blocks, head: LinearConfig::new(self.hidden, self.classes).init(device) }
    }
}

impl DrivingPccn {
    /// # Shapes
    /// - features: `[n, in_features]`, positions: `[n, 3]`, neighbors: `[n, k]`
    /// - output: `[n, classes]` logits
    pub fn forward(&self, features: Tensor<2>, positions: Tensor<2>, neighbors: &NeighborTensors) -> Tensor<2> {
        let h = self.blocks.iter().fold(features, |h, block| block.forward(h, positions.clone(), neighbors));
        linear_rows(h, self.head.weight.val(), self.head.bias.as_ref().map(|b| b.val()))
    }

    /// Floating-point operations of one forward pass over `points` points with `neighbors`
    /// slots each (see [`crate::nn::residual_block_flops`]; `fused` counts what the fused
    /// convolution executes), the head included.
    pub fn flops(&self, points: usize, neighbors: usize, fused: bool) -> u64 {
        blocks_and_head_flops(&self.blocks, &self.head, points, neighbors, fused)
    }

    /// The network for inference with every batch norm folded into its convolution.
    pub fn fold_batch_norm(&self) -> DrivingPccn {
        DrivingPccn { blocks: self.blocks.iter().map(ResidualBlock::fold_batch_norm).collect(), head: self.head.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixteen_residual_layers_by_default() {
        let model = DrivingPccnConfig::new(4, 7).init(&Device::flex());
        assert_eq!(model.blocks.len(), 16);
        assert!(model.blocks.iter().all(|b| b.skip));
        assert!(model.blocks[0].projection.is_some() && model.blocks[1].projection.is_none());
    }
}
