//! PointNet's feature transform (Qi et al., CVPR 2017, sec. 4.2): a small network (T-Net)
//! predicts one `k x k` matrix per cloud from the cloud's own per-point features, every point's
//! features are multiplied by it, and the regulariser `||I - A A^T||_F^2` keeps the matrix close
//! to orthogonal.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use super::pointwise_layer::{PointwiseLayer, stack};
use crate::nn::{global_max_pool, linear_rows};

/// Configuration of a [`FeatureTransform`].
#[derive(Config, Debug)]
pub struct FeatureTransformConfig {
    /// Features per point, transformed by a `k x k` matrix (64 in PointNet).
    pub k: usize,
    /// Widths of the per-point MLP before the max pool (`[64, 128, 1024]` in PointNet).
    #[config(default = "vec![64, 128, 1024]")]
    pub point_widths: Vec<usize>,
    /// Widths of the fully connected layers after it (`[512, 256]` in PointNet).
    #[config(default = "vec![512, 256]")]
    pub fc_widths: Vec<usize>,
    /// Batch norm in the fully connected layers (PointNet has it). It normalises over the
    /// batch's clouds, so it needs at least two per batch.
    #[config(default = true)]
    pub fc_batch_norm: bool,
}

/// The T-Net and the matrix it predicts.
#[derive(Module, Debug)]
pub struct FeatureTransform {
    /// Per-point layers (linear, batch norm, ReLU), before the max pool.
    pub points: Vec<PointwiseLayer>,
    /// Per-cloud layers (linear, batch norm, ReLU), after it.
    pub fc: Vec<PointwiseLayer>,
    /// `[last width, k * k]`: zero weights and the identity as bias at the start, so the
    /// transform starts as the identity (as PointNet's).
    pub matrix: Linear,
    /// `k`.
    pub k: usize,
}

impl FeatureTransformConfig {
    /// Builds the T-Net.
    pub fn init(&self, device: &Device) -> FeatureTransform {
        assert!(self.k >= 1, "the feature transform needs k >= 1, got {}", self.k);
        assert!(!self.point_widths.is_empty(), "the T-Net needs at least one layer before its max pool");
        let (points, width) = stack(self.k, &self.point_widths, true, device);
        let (fc, width) = stack(width, &self.fc_widths, self.fc_batch_norm, device);
        let mut matrix = LinearConfig::new(width, self.k * self.k).init(device);
        matrix.weight = Param::from_tensor(Tensor::zeros([width, self.k * self.k], device));
        matrix.bias = Some(Param::from_tensor(Tensor::<2>::eye(self.k, device).reshape([self.k * self.k])));
        FeatureTransform { points, fc, matrix, k: self.k }
    }
}

impl FeatureTransform {
    /// One matrix per cloud.
    ///
    /// # Shapes
    /// - features: `[n, k]`, clouds of `offsets` (`clouds + 1` entries)
    /// - output: `[clouds, k, k]`
    pub fn matrices(&self, features: Tensor<2>, offsets: &[usize]) -> Tensor<3> {
        let deep = self.points.iter().fold(features, |h, layer| layer.forward(h));
        let pooled = self.fc.iter().fold(global_max_pool(deep, offsets), |h, layer| layer.forward(h));
        let flat = linear_rows(pooled, self.matrix.weight.val(), self.matrix.bias.as_ref().map(|b| b.val()));
        let clouds = offsets.len() - 1;
        flat.reshape([clouds, self.k, self.k])
    }

    /// Every point's features times its cloud's matrix (`x_i A_c`), and the matrices.
    ///
    /// # Shapes
    /// - features: `[n, k]`, clouds of `offsets`
    /// - output: `[n, k]` and `[clouds, k, k]`
    pub fn forward(&self, features: Tensor<2>, offsets: &[usize]) -> (Tensor<2>, Tensor<3>) {
        let matrices = self.matrices(features.clone(), offsets);
        let k = self.k;
        let moved = offsets
            .windows(2)
            .enumerate()
            .map(|(c, w)| {
                let a = matrices.clone().slice([c..c + 1, 0..k, 0..k]).reshape([k, k]);
                features.clone().slice([w[0]..w[1], 0..k]).matmul(a)
            })
            .collect();
        (Tensor::cat(moved, 0), matrices)
    }

    /// The T-Net for inference with its batch norms folded into their linear layers.
    pub fn fold_batch_norm(&self) -> FeatureTransform {
        FeatureTransform {
            points: self.points.iter().map(PointwiseLayer::fold_batch_norm).collect(),
            fc: self.fc.iter().map(PointwiseLayer::fold_batch_norm).collect(),
            matrix: self.matrix.clone(),
            k: self.k,
        }
    }
}

/// PointNet's regulariser `||I - A A^T||_F^2`, averaged over the matrices (PointNet's own code
/// sums over the batch and halves; the mean is our choice, so that the weight does not depend
/// on the batch size).
///
/// # Shapes
/// - matrices: `[clouds, k, k]`
/// - output: `[1]`
pub fn orthogonality_penalty(matrices: Tensor<3>) -> Tensor<1> {
    let [clouds, k, _] = matrices.dims();
    let product = matrices.clone().matmul(matrices.swap_dims(1, 2));
    let identity = Tensor::<2>::eye(k, &product.device()).unsqueeze_dim::<3>(0);
    let difference = identity - product;
    (difference.clone() * difference).sum().div_scalar(clouds as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn one_matrix_per_cloud_starting_as_the_identity() {
        let device = Device::flex();
        let net = FeatureTransformConfig::new(5).with_point_widths(vec![8, 16]).with_fc_widths(vec![12]).init(&device);
        let features =
            Tensor::<2>::from_data(TensorData::new((0..35).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<_>>(), [7, 5]), &device);
        let (moved, matrices) = net.forward(features.clone(), &[0, 3, 7]);
        assert_eq!(matrices.dims(), [2, 5, 5]);
        assert_eq!(moved.dims(), [7, 5]);
        // Zero weights and an identity bias: the fresh transform leaves the features.
        for (a, b) in host(moved).iter().zip(host(features)) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn the_penalty_is_zero_for_orthogonal_matrices_and_counts_the_rest() {
        let device = Device::flex();
        let (c, s) = (0.6f32, 0.8f32);
        // A rotation and a reflection: both orthogonal.
        let orthogonal = vec![c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0];
        let penalty = orthogonality_penalty(Tensor::<3>::from_data(TensorData::new(orthogonal, [2, 3, 3]), &device));
        assert!(host(penalty)[0].abs() < 1e-6);
        // 2I: A A^T = 4I, I - 4I = -3I, squared Frobenius 3 * 9 = 27; the zero matrix: 3. Mean 15.
        let mut others = vec![0.0f32; 18];
        for i in 0..3 {
            others[i * 4] = 2.0;
        }
        let penalty = orthogonality_penalty(Tensor::<3>::from_data(TensorData::new(others, [2, 3, 3]), &device));
        assert!((host(penalty)[0] - 15.0).abs() < 1e-5);
    }

    #[test]
    fn gradients_reach_the_t_net_through_the_penalty_and_the_features() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let mut net = FeatureTransformConfig::new(4).with_point_widths(vec![8]).with_fc_widths(vec![6]).init(&device);
        // Move the matrix away from the identity, where the penalty's gradient vanishes.
        net.matrix.weight = Param::from_tensor(Tensor::<2>::ones([6, 16], &device) * 0.1);
        let features =
            Tensor::<2>::from_data(TensorData::new((0..48).map(|i| (i as f32 * 0.71).cos()).collect::<Vec<_>>(), [12, 4]), &device);
        let (moved, matrices) = net.forward(features, &[0, 5, 12]);
        let loss = orthogonality_penalty(matrices) + moved.sum();
        let grads = loss.backward();
        let matrix_grad = net.matrix.weight.val().grad(&grads).expect("the matrix layer gets a gradient");
        assert!(host(matrix_grad).iter().any(|g| g.abs() > 0.0));
        let first = net.points[0].linear.weight.val().grad(&grads).expect("the first T-Net layer gets a gradient");
        assert!(host(first).iter().any(|g| g.abs() > 0.0));
    }
}
