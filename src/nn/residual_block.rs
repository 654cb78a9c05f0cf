//! A residual block of continuous convolution: `skip(x) + act(norm(conv(x)))`, the skip optional.
//! The convolution runs through [`ContinuousConv::forward_fused`] (the fused kernel where the
//! layer and device allow it, the reference layer otherwise: the same values).

use burn::config::Config;
use burn::module::Module;
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor, activation};

use super::continuous_conv::{ContinuousConv, ContinuousConvConfig};
use super::neighbor_tensors::NeighborTensors;

/// Configuration of a [`ResidualBlock`].
#[derive(Config, Debug)]
pub struct ResidualBlockConfig {
    /// The convolution (input and output points are the same set).
    pub conv: ContinuousConvConfig,
    /// Batch-normalise the convolution's output.
    #[config(default = true)]
    pub batch_norm: bool,
    /// Apply ReLU after normalisation (the lidar-flow network turns it off).
    #[config(default = true)]
    pub relu: bool,
    /// Add the skip path (off: a plain conv, norm, ReLU layer).
    #[config(default = true)]
    pub skip: bool,
}

/// `h = skip(x) + relu(bn(conv(x)))` on one point set. The skip is the identity when the
/// feature count stays the same and a learned linear projection otherwise.
#[derive(Module, Debug)]
pub struct ResidualBlock {
    /// The continuous convolution.
    pub conv: ContinuousConv,
    /// Batch norm over the output features.
    pub norm: Option<BatchNorm>,
    /// Projection `[f, o]` on the skip path when `f != o`.
    pub projection: Option<Linear>,
    /// Whether ReLU follows the normalisation.
    pub relu: bool,
    /// Whether the skip path is added.
    pub skip: bool,
}

impl ResidualBlockConfig {
    /// Builds the block.
    pub fn init(&self, device: &Device) -> ResidualBlock {
        let (f, o) = (self.conv.in_features, self.conv.out_features);
        ResidualBlock {
            conv: self.conv.init(device),
            norm: self.batch_norm.then(|| BatchNormConfig::new(o).init(device)),
            projection: (self.skip && f != o).then(|| LinearConfig::new(f, o).with_bias(false).init(device)),
            relu: self.relu,
            skip: self.skip,
        }
    }
}

impl ResidualBlock {
    /// # Shapes
    /// - features: `[n, f]`
    /// - positions: `[n, d]`
    /// - neighbors: `[n, k]` (neighbours of every point among the same points)
    /// - output: `[n, o]`
    pub fn forward(&self, features: Tensor<2>, positions: Tensor<2>, neighbors: &NeighborTensors) -> Tensor<2> {
        // Without a skip the input is not kept: the convolution frees it once projected.
        let skip_features = self.skip.then(|| features.clone());
        self.forward_between(features, positions.clone(), positions, neighbors, skip_features)
    }

    /// The block from a set of support points to query points among them (a tile of the
    /// cloud): the skip path adds the queries' own input features.
    ///
    /// # Shapes
    /// - support_features: `[n, f]`, support: `[n, d]`
    /// - queries: `[m, d]`, neighbors: `[m, k]` (rows of the support)
    /// - query_features: `[m, f]`, needed when the block has a skip
    /// - output: `[m, o]`
    ///
    /// # Panics
    /// When the block has a skip and `query_features` is `None`.
    pub fn forward_between(
        &self,
        support_features: Tensor<2>,
        support: Tensor<2>,
        queries: Tensor<2>,
        neighbors: &NeighborTensors,
        query_features: Option<Tensor<2>>,
    ) -> Tensor<2> {
        let mut h = self.conv.forward_fused(support_features, support, queries, neighbors);
        if let Some(norm) = &self.norm {
            h = crate::nn::batch_norm(norm, h);
        }
        if self.relu {
            h = activation::relu(h);
        }
        if !self.skip {
            return h;
        }
        let features = query_features.expect("a block with a skip needs the queries' own features");
        let skip = match &self.projection {
            Some(projection) => projection.forward(features),
            None => features,
        };
        skip + h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{CloudBatch, NeighborWindow, search_neighbors};
    use burn::module::Param;
    use burn::tensor::TensorData;

    fn host(t: Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn a_silent_convolution_leaves_the_skip_path() {
        let device = Device::flex();
        let coords: Vec<f32> = (0..12).map(|i| i as f32 * 0.3).collect();
        let cloud = CloudBatch::single(coords.clone(), 3);
        let found = search_neighbors(&cloud, &cloud, NeighborWindow::Knn { k: 3 }).unwrap();
        let neighbors = NeighborTensors::new(&found, &device);
        let positions = Tensor::<2>::from_data(TensorData::new(coords, [4, 3]), &device);
        let features = Tensor::<2>::from_data(TensorData::new((0..8).map(|i| i as f32).collect::<Vec<_>>(), [4, 2]), &device);

        let config = ResidualBlockConfig::new(ContinuousConvConfig::new(2, 2)).with_batch_norm(false);
        let mut block = config.init(&device);
        let last = block.conv.kernel.layers.last_mut().unwrap();
        last.weight = Param::from_tensor(last.weight.val().zeros_like());
        last.bias = last.bias.take().map(|b| Param::from_tensor(b.val().zeros_like()));
        let out = block.forward(features.clone(), positions.clone(), &neighbors);
        assert_eq!(host(out), host(features.clone()));

        // A change of width projects the skip path.
        let widen = ResidualBlockConfig::new(ContinuousConvConfig::new(2, 5)).init(&device);
        assert!(widen.projection.is_some());
        assert_eq!(widen.forward(features, positions, &neighbors).dims(), [4, 5]);
    }
}
