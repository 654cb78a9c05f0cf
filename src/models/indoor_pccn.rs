//! The paper's indoor segmentation network (S3DIS): continuous convolutions with batch norm
//! and ReLU (32 features, the last 128), max pooling over the whole cloud concatenated back
//! onto every point (256 features), and a fully connected layer to the 13 classes.

use serde::{Deserialize, Serialize};

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use crate::config::{ConfigCheck, ConfigError};
use crate::nn::{
    ContinuousConvConfig, NeighborTensors, PointTiles, ResidualBlock, ResidualBlockConfig, blocks_and_head_flops, concat_global_feature,
    global_max_pool, linear_rows, max_over_rows,
};

/// Output points per tile of [`IndoorPccn::infer`]'s last layer.
const TAIL_TILE_POINTS: usize = 32_768;

/// `IndoorPccn(layers: 8, hidden: 32, last: 128, kernel_hidden: [32])` in an experiment file:
/// continuous convolutions with batch norm and ReLU, the last one wider, max pooling over the
/// cloud concatenated back onto every point, and a fully connected layer to the classes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IndoorPccnSpec {
    /// Continuous convolution layers (8 in the paper).
    pub layers: usize,
    /// Features of every layer but the last (32 in the paper).
    pub hidden: usize,
    /// Features of the last layer (128 in the paper).
    pub last: usize,
    /// Hidden widths of each layer's kernel MLP.
    pub kernel_hidden: Vec<usize>,
    /// Residual connections between the hidden layers.
    #[serde(default)]
    pub residual: bool,
    /// Batch norm after every convolution (default on, as the paper's layers have it). Ours to
    /// offer: off trains with each example's loss independent of the others in its batch.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub batch_norm: bool,
}

fn yes() -> bool {
    true
}

fn is_true(value: &bool) -> bool {
    *value
}

impl IndoorPccnSpec {
    /// Checks the values (errors locate the field under `model`).
    pub fn check(&self, check: &ConfigCheck) -> Result<(), ConfigError> {
        check.positive(&["model", "layers"], self.layers)?;
        check.positive(&["model", "hidden"], self.hidden)?;
        check.positive(&["model", "last"], self.last)?;
        check.widths(&["model", "kernel_hidden"], &self.kernel_hidden)
    }

    /// The network's config for `in_features` inputs per point and `classes` outputs.
    pub fn config(&self, in_features: usize, classes: usize) -> IndoorPccnConfig {
        IndoorPccnConfig::new(in_features, classes)
            .with_layers(self.layers)
            .with_hidden(self.hidden)
            .with_last(self.last)
            .with_kernel_hidden(self.kernel_hidden.clone())
            .with_residual(self.residual)
            .with_batch_norm(self.batch_norm)
    }
}

/// Configuration of an [`IndoorPccn`].
#[derive(Config, Debug)]
pub struct IndoorPccnConfig {
    /// Input features per point (6 for xyz + rgb).
    pub in_features: usize,
    /// Classes to predict.
    pub classes: usize,
    /// Continuous convolution layers (8 in the paper).
    #[config(default = 8)]
    pub layers: usize,
    /// Features of every layer but the last.
    #[config(default = 32)]
    pub hidden: usize,
    /// Features of the last layer.
    #[config(default = 128)]
    pub last: usize,
    /// Hidden widths of each kernel MLP.
    #[config(default = "vec![32]")]
    pub kernel_hidden: Vec<usize>,
    /// Residual connections where the width stays the same.
    #[config(default = false)]
    pub residual: bool,
    /// Batch norm after every convolution.
    #[config(default = true)]
    pub batch_norm: bool,
}

/// Per-point class scores for indoor scenes.
#[derive(Module, Debug)]
pub struct IndoorPccn {
    /// The continuous convolution layers, input first.
    pub blocks: Vec<ResidualBlock>,
    /// `[2 * last, classes]`.
    pub head: Linear,
}

impl IndoorPccnConfig {
    /// Builds the network.
    pub fn init(&self, device: &Device) -> IndoorPccn {
        assert!(self.layers >= 1, "layers must be at least 1, got {}", self.layers);
        let widths: Vec<usize> =
            std::iter::once(self.in_features).chain(std::iter::repeat_n(self.hidden, self.layers - 1)).chain([self.last]).collect();
        let blocks = widths
            .windows(2)
            .map(|w| {
                let conv = ContinuousConvConfig::new(w[0], w[1]).with_kernel_hidden(self.kernel_hidden.clone());
                ResidualBlockConfig::new(conv).with_skip(self.residual && w[0] == w[1]).with_batch_norm(self.batch_norm).init(device)
            })
            .collect();
        IndoorPccn { blocks, head: LinearConfig::new(2 * self.last, self.classes).init(device) }
    }
}

impl IndoorPccn {
    /// # Shapes
    /// - features: `[n, in_features]`, positions: `[n, 3]`
    /// - neighbors: `[n, k]`, within each cloud of `offsets` (`clouds + 1` entries)
    /// - output: `[n, classes]` logits
    pub fn forward(&self, features: Tensor<2>, positions: Tensor<2>, neighbors: &NeighborTensors, offsets: &[usize]) -> Tensor<2> {
        let h = self.blocks.iter().fold(features, |h, block| block.forward(h, positions.clone(), neighbors));
        let global = global_max_pool(h.clone(), offsets);
        let joined = concat_global_feature(h, global, offsets);
        linear_rows(joined, self.head.weight.val(), self.head.bias.as_ref().map(|b| b.val()))
    }

    /// The same logits as [`IndoorPccn::forward`], for inference (no gradients): over one cloud
    /// larger than a tile, the last (widest) layer, the pool and the head run tile by tile
    /// ([`PointTiles`]), so neither the last layer's `[n, last]` output nor the `[n, 2 last]`
    /// input of the head is ever held whole: each tile's output is pooled and multiplied by the
    /// head's half for the point's own features, and the pooled feature's half is added at the
    /// end. Batches of several clouds run [`IndoorPccn::forward`].
    ///
    /// # Shapes
    /// As [`IndoorPccn::forward`].
    pub fn infer(&self, features: Tensor<2>, positions: Tensor<2>, neighbors: &NeighborTensors, offsets: &[usize]) -> Tensor<2> {
        let n = positions.dims()[0];
        let Some((last, body)) = self.blocks.split_last() else { return self.forward(features, positions, neighbors, offsets) };
        if offsets.len() != 2 || n <= TAIL_TILE_POINTS {
            return self.forward(features, positions, neighbors, offsets);
        }
        let h = body.iter().fold(features, |h, block| block.forward(h, positions.clone(), neighbors));
        let device = h.device();
        let host_positions = positions.clone().into_data().convert::<f32>().try_into_vec::<f32>().expect("float positions");
        let tiles = PointTiles::new(&host_positions, neighbors, TAIL_TILE_POINTS);
        drop(host_positions);
        let weight = self.head.weight.val();
        let [joined, classes] = weight.dims();
        let width = joined / 2;
        let point_weight = weight.clone().slice([0..width, 0..classes]);
        let mut logits = vec![0.0f32; n * classes];
        let mut pooled: Option<Tensor<2>> = None;
        for t in 0..tiles.len() {
            let tile = tiles.tile(t, &device);
            let own = last.skip.then(|| h.clone().select(0, tile.rows.clone()));
            let support_features = h.clone().select(0, tile.support.clone());
            let out = last.forward_between(
                support_features,
                positions.clone().select(0, tile.support),
                positions.clone().select(0, tile.rows),
                &tile.neighbors,
                own,
            );
            let tile_max = max_over_rows(out.clone());
            pooled = Some(match pooled {
                Some(pooled) => pooled.max_pair(tile_max),
                None => tile_max,
            });
            let terms = out.matmul(point_weight.clone()).into_data().convert::<f32>().try_into_vec::<f32>().expect("float logits");
            for (r, &row) in tile.row_indices.iter().enumerate() {
                logits[row as usize * classes..(row as usize + 1) * classes].copy_from_slice(&terms[r * classes..(r + 1) * classes]);
            }
        }
        let pooled = pooled.expect("a cloud larger than a tile has tiles");
        let global_weight = weight.slice([width..joined, 0..classes]);
        let global = linear_rows(pooled, global_weight, self.head.bias.as_ref().map(|b| b.val()));
        let global = global.into_data().convert::<f32>().try_into_vec::<f32>().expect("float logits");
        for row in logits.chunks_exact_mut(classes) {
            row.iter_mut().zip(&global).for_each(|(value, g)| *value += g);
        }
        Tensor::from_data(burn::tensor::TensorData::new(logits, [n, classes]), &device)
    }

    /// Floating-point operations of one forward pass over `points` points with `neighbors`
    /// slots each (see [`crate::nn::residual_block_flops`]; `fused` counts what the fused
    /// convolution executes), the head included (the max pool's comparisons are not counted).
    pub fn flops(&self, points: usize, neighbors: usize, fused: bool) -> u64 {
        blocks_and_head_flops(&self.blocks, &self.head, points, neighbors, fused)
    }

    /// The network for inference with every batch norm folded into its convolution.
    pub fn fold_batch_norm(&self) -> IndoorPccn {
        IndoorPccn { blocks: self.blocks.iter().map(ResidualBlock::fold_batch_norm).collect(), head: self.head.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inference_in_tiles_gives_the_forward_passs_logits() {
        use crate::geometry::{CloudBatch, NeighborWindow, search_neighbors};
        let device = Device::flex();
        let model = IndoorPccnConfig::new(4, 5).with_layers(3).with_hidden(8).with_last(16).with_kernel_hidden(vec![8]).init(&device);
        let model = model.fold_batch_norm();
        let n = TAIL_TILE_POINTS + 3_001;
        let positions: Vec<f32> =
            (0..n).flat_map(|i| [(i % 211) as f32 * 0.05, (i / 211 % 173) as f32 * 0.05, (i % 7) as f32 * 0.3]).collect();
        let features: Vec<f32> = (0..n).flat_map(|i| [(i % 3) as f32, 0.5, (i % 11) as f32 * 0.1, 1.0]).collect();
        let cloud = CloudBatch::single(positions.clone(), 3);
        let found = search_neighbors(&cloud, &cloud, NeighborWindow::Knn { k: 8 }).unwrap();
        let neighbors = NeighborTensors::new(&found, &device);
        let positions = Tensor::<2>::from_data(burn::tensor::TensorData::new(positions, [n, 3]), &device);
        let features = Tensor::<2>::from_data(burn::tensor::TensorData::new(features, [n, 4]), &device);
        let offsets = [0, n];
        let whole = model.forward(features.clone(), positions.clone(), &neighbors, &offsets);
        let tiled = model.infer(features, positions, &neighbors, &offsets);
        let host = |t: Tensor<2>| t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
        let (whole, tiled) = (host(whole), host(tiled));
        let largest = whole.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let worst = whole.iter().zip(&tiled).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst <= 1e-4 * largest.max(1.0), "tiles differ by {worst} (largest logit {largest})");
    }

    #[test]
    fn the_papers_network_has_the_papers_shape() {
        let device = Device::flex();
        let model = IndoorPccnConfig::new(6, 13).init(&device);
        assert_eq!(model.blocks.len(), 8);
        assert_eq!(model.blocks[0].conv.in_features, 6);
        assert_eq!(model.blocks[7].conv.out_features, 128);
        assert_eq!(model.head.weight.dims(), [256, 13]);
    }
}
