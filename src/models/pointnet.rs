//! PointNet for segmentation (Qi et al., CVPR 2017), the paper's baseline, without the input
//! transform (the paper removed only that): shared per-point MLPs, the feature transform (a
//! T-Net's `64 x 64` matrix on the local features, with its orthogonality regulariser), a
//! max-pooled global feature concatenated onto every point's transformed local feature, and a
//! per-point MLP to the classes.

use serde::{Deserialize, Serialize};

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use super::pointnet_transform::{FeatureTransform, FeatureTransformConfig, orthogonality_penalty};
use super::pointwise_layer::{PointwiseLayer, stack};
use crate::config::{ConfigCheck, ConfigError};
use crate::nn::{concat_global_feature, global_max_pool, linear_rows};

/// `PointNet(local: [64, 64], global: [64, 128, 1024], head: [512, 256, 128])` in an experiment
/// file: PointNet for segmentation without the input transform, with the feature transform.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointNetSpec {
    /// Widths of the local per-point MLP (`[64, 64]`).
    pub local: Vec<usize>,
    /// Widths before the max pool (`[64, 128, 1024]`).
    pub global: Vec<usize>,
    /// Widths of the segmentation MLP (`[512, 256, 128]`).
    pub head: Vec<usize>,
    /// Batch norm in the layers after a max pool: the segmentation MLP and the T-Net's fully
    /// connected layers (as PointNet). Turn it off for batches of one or two clouds: in the
    /// head it cancels each cloud's global feature in training but not in evaluation, and in
    /// the T-Net it normalises over the batch's clouds.
    #[serde(default = "yes")]
    pub head_batch_norm: bool,
    /// PointNet's feature transform: a T-Net predicts a matrix per cloud that multiplies the
    /// local features (its per-point MLP has `global`'s widths, its fully connected layers
    /// `head`'s but the last: PointNet's 64-128-1024 and 512-256 for the default widths).
    /// Default on; experiment files from before it parse as on.
    #[serde(default = "yes")]
    pub feature_transform: bool,
    /// Weight of the regulariser `||I - A A^T||_F^2` on the feature transform (0.001 as in
    /// PointNet).
    #[serde(default = "default_orthogonality_weight")]
    pub orthogonality_weight: f32,
}

fn yes() -> bool {
    true
}

fn default_orthogonality_weight() -> f32 {
    0.001
}

impl PointNetSpec {
    /// Checks the values (errors locate the field under `model`).
    pub fn check(&self, check: &ConfigCheck) -> Result<(), ConfigError> {
        let (local, head) = (&self.local, &self.head);
        check.require(local.iter().all(|v| *v >= 1), &["model", "local"], || format!("widths must be positive, got {local:?}"))?;
        check.bounded_widths(&["model", "local"], local)?;
        check.widths(&["model", "global"], &self.global)?;
        check.require(head.iter().all(|v| *v >= 1), &["model", "head"], || format!("widths must be positive, got {head:?}"))?;
        check.bounded_widths(&["model", "head"], head)?;
        let weight = self.orthogonality_weight;
        check.require(weight.is_finite() && weight >= 0.0, &["model", "orthogonality_weight"], || {
            format!("must be zero or positive, got {weight}")
        })?;
        check.require(self.local.last().is_some() || !self.feature_transform, &["model", "feature_transform"], || {
            "transforms the local features: give `local` at least one layer".to_string()
        })
    }

    /// Checks the batch size against the batch norms over clouds: with one cloud per batch the
    /// T-Net's would normalise a single value (errors locate `training.batch_size`).
    pub fn check_batch(&self, check: &ConfigCheck, batch_size: usize) -> Result<(), ConfigError> {
        check.require(batch_size >= 2 || !(self.feature_transform && self.head_batch_norm), &["training", "batch_size"], || {
            "PointNet's T-Net batch-normalises over the clouds of a batch: give at least 2 clouds per batch, \
             or set model.head_batch_norm: false"
                .to_string()
        })
    }

    /// The network's config for `in_features` inputs per point and `classes` outputs.
    pub fn config(&self, in_features: usize, classes: usize) -> PointNetSegmentationConfig {
        PointNetSegmentationConfig::new(in_features, classes)
            .with_local(self.local.clone())
            .with_global(self.global.clone())
            .with_head(self.head.clone())
            .with_head_batch_norm(self.head_batch_norm)
            .with_feature_transform(self.feature_transform)
            .with_orthogonality_weight(self.orthogonality_weight)
    }
}

/// Configuration of a [`PointNetSegmentation`].
#[derive(Config, Debug)]
pub struct PointNetSegmentationConfig {
    /// Input features per point.
    pub in_features: usize,
    /// Classes to predict.
    pub classes: usize,
    /// Widths of the local per-point MLP (`[64, 64]` in PointNet); its output is the local feature.
    #[config(default = "vec![64, 64]")]
    pub local: Vec<usize>,
    /// Widths of the MLP before the max pool (`[64, 128, 1024]`).
    #[config(default = "vec![64, 128, 1024]")]
    pub global: Vec<usize>,
    /// Widths of the segmentation MLP (`[512, 256, 128]`), followed by the class layer.
    #[config(default = "vec![512, 256, 128]")]
    pub head: Vec<usize>,
    /// Batch norm in the segmentation MLP (PointNet has it). With few clouds per batch it
    /// cancels each cloud's global feature in training but not in evaluation; turn it off then.
    #[config(default = true)]
    pub head_batch_norm: bool,
    /// The feature transform on the local features (a T-Net with `global`'s widths before its
    /// max pool and `head`'s but the last after it; batch norm after the pool as
    /// `head_batch_norm` says).
    #[config(default = true)]
    pub feature_transform: bool,
    /// Weight of the feature transform's orthogonality regulariser.
    #[config(default = 0.001)]
    pub orthogonality_weight: f32,
}

/// Per-point class scores from per-point features and one global feature per cloud.
#[derive(Module, Debug)]
pub struct PointNetSegmentation {
    /// Local MLP.
    pub local: Vec<PointwiseLayer>,
    /// The feature transform of the local features.
    pub transform: Option<FeatureTransform>,
    /// Weight of its orthogonality regulariser.
    pub orthogonality_weight: f32,
    /// MLP before the max pool.
    pub global: Vec<PointwiseLayer>,
    /// Segmentation MLP.
    pub head: Vec<PointwiseLayer>,
    /// Last layer to the classes.
    pub classifier: Linear,
}

impl PointNetSegmentationConfig {
    /// Builds the network.
    pub fn init(&self, device: &Device) -> PointNetSegmentation {
        assert!(!self.global.is_empty(), "PointNet needs at least one layer before the max pool");
        let (local, local_width) = stack(self.in_features, &self.local, true, device);
        let transform = self.feature_transform.then(|| {
            assert!(!self.local.is_empty(), "the feature transform needs at least one local layer");
            let fc_widths = self.head[..self.head.len().saturating_sub(1)].to_vec();
            FeatureTransformConfig::new(local_width)
                .with_point_widths(self.global.clone())
                .with_fc_widths(fc_widths)
                .with_fc_batch_norm(self.head_batch_norm)
                .init(device)
        });
        let (global, global_width) = stack(local_width, &self.global, true, device);
        let (head, head_width) = stack(local_width + global_width, &self.head, self.head_batch_norm, device);
        PointNetSegmentation {
            local,
            transform,
            orthogonality_weight: self.orthogonality_weight,
            global,
            head,
            classifier: LinearConfig::new(head_width, self.classes).init(device),
        }
    }
}

impl PointNetSegmentation {
    /// # Shapes
    /// - features: `[n, in_features]`, clouds of `offsets` (`clouds + 1` entries)
    /// - output: `[n, classes]` logits
    pub fn forward(&self, features: Tensor<2>, offsets: &[usize]) -> Tensor<2> {
        self.forward_with_penalty(features, offsets).0
    }

    /// The logits and the feature transform's weighted orthogonality regulariser (`None`
    /// without the transform), to add to the loss.
    ///
    /// # Shapes
    /// - features: `[n, in_features]`, clouds of `offsets`
    /// - output: `[n, classes]` logits and `[1]`
    pub fn forward_with_penalty(&self, features: Tensor<2>, offsets: &[usize]) -> (Tensor<2>, Option<Tensor<1>>) {
        let local = self.local.iter().fold(features, |h, layer| layer.forward(h));
        let (local, penalty) = match &self.transform {
            Some(transform) => {
                let (moved, matrices) = transform.forward(local, offsets);
                (moved, Some(orthogonality_penalty(matrices).mul_scalar(self.orthogonality_weight)))
            }
            None => (local, None),
        };
        let deep = self.global.iter().fold(local.clone(), |h, layer| layer.forward(h));
        let joined = concat_global_feature(local, global_max_pool(deep, offsets), offsets);
        let h = self.head.iter().fold(joined, |h, layer| layer.forward(h));
        let logits = linear_rows(h, self.classifier.weight.val(), self.classifier.bias.as_ref().map(|b| b.val()));
        (logits, penalty)
    }

    /// The network for inference with every batch norm folded into its linear layer (the same
    /// outputs as the network with its norms in evaluation mode).
    pub fn fold_batch_norm(&self) -> PointNetSegmentation {
        let fold = |layers: &[PointwiseLayer]| layers.iter().map(PointwiseLayer::fold_batch_norm).collect();
        PointNetSegmentation {
            local: fold(&self.local),
            transform: self.transform.as_ref().map(FeatureTransform::fold_batch_norm),
            orthogonality_weight: self.orthogonality_weight,
            global: fold(&self.global),
            head: fold(&self.head),
            classifier: self.classifier.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::{Param, RunningState};
    use burn::nn::BatchNorm;
    use burn::tensor::TensorData;

    fn host(t: Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    fn features(n: usize, f: usize, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new((0..n * f).map(|i| (i as f32 * 0.61).sin()).collect::<Vec<_>>(), [n, f]), device)
    }

    #[test]
    fn the_segmentation_head_sees_local_and_global_features() {
        let model = PointNetSegmentationConfig::new(4, 7).init(&Device::flex());
        assert_eq!(model.head[0].linear.weight.dims(), [64 + 1024, 512]);
        // PointNet's feature T-Net: 64-128-1024 per point, 512-256 per cloud, then 64 x 64.
        let transform = model.transform.as_ref().expect("on by default");
        let widths: Vec<[usize; 2]> = transform.points.iter().chain(&transform.fc).map(|l| l.linear.weight.dims()).collect();
        assert_eq!(widths, [[64, 64], [64, 128], [128, 1024], [1024, 512], [512, 256]]);
        assert_eq!(transform.matrix.weight.dims(), [256, 64 * 64]);
        let (out, penalty) = model.forward_with_penalty(Tensor::ones([10, 4], &Device::flex()), &[0, 6, 10]);
        assert_eq!(out.dims(), [10, 7]);
        assert_eq!(penalty.expect("a penalty with the transform").dims(), [1]);
        let plain = PointNetSegmentationConfig::new(4, 7).with_feature_transform(false).init(&Device::flex());
        assert!(plain.transform.is_none() && plain.forward_with_penalty(Tensor::ones([4, 4], &Device::flex()), &[0, 4]).1.is_none());
    }

    #[test]
    fn gradients_flow_from_the_loss_and_the_penalty_to_every_part() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let mut model =
            PointNetSegmentationConfig::new(3, 4).with_local(vec![6, 5]).with_global(vec![8, 12]).with_head(vec![10, 7]).init(&device);
        // The matrix layer starts at zero weights (the identity transform), which stops the
        // gradient to the layers before it; move it off zero as training does after one step.
        let matrix = &mut model.transform.as_mut().unwrap().matrix;
        matrix.weight = Param::from_tensor(Tensor::ones(matrix.weight.dims(), &device) * 0.05);
        let (logits, penalty) = model.forward_with_penalty(features(20, 3, &device), &[0, 9, 20]);
        let loss = logits.square().mean() + penalty.unwrap() * 1000.0;
        let grads = loss.backward();
        let transform = model.transform.as_ref().unwrap();
        for (name, weight) in [
            ("local", model.local[0].linear.weight.val()),
            ("T-Net points", transform.points[0].linear.weight.val()),
            ("T-Net matrix", transform.matrix.weight.val()),
            ("global", model.global[0].linear.weight.val()),
            ("classifier", model.classifier.weight.val()),
        ] {
            let grad = weight.grad(&grads).unwrap_or_else(|| panic!("{name} has no gradient"));
            let grad: Vec<f32> = grad.into_data().convert::<f32>().try_to_vec().unwrap();
            assert!(grad.iter().all(|g| g.is_finite()) && grad.iter().any(|g| *g != 0.0), "{name}: {grad:?}");
        }
    }

    #[test]
    fn folding_batch_norm_keeps_the_logits() {
        let device = Device::flex();
        device.seed(9);
        let mut model =
            PointNetSegmentationConfig::new(3, 5).with_local(vec![6, 5]).with_global(vec![8, 12]).with_head(vec![10, 7]).init(&device);
        let mut rng = crate::rng::SplitMix64::new(2);
        let mut perturb = |norm: &mut Option<BatchNorm>| {
            let Some(norm) = norm else { return };
            let [c] = norm.gamma.dims();
            let mut v = |lo, hi| Tensor::<1>::from_data(TensorData::new(rng.uniform_vec(c, lo, hi), [c]), &device);
            norm.gamma = Param::from_tensor(v(0.5, 2.0));
            norm.beta = Param::from_tensor(v(-1.0, 1.0));
            norm.running_mean = RunningState::new(v(-1.0, 1.0));
            norm.running_var = RunningState::new(v(0.2, 3.0));
        };
        let transform = model.transform.as_mut().unwrap();
        transform.matrix.weight = Param::from_tensor(Tensor::ones(transform.matrix.weight.dims(), &device) * 0.05);
        for layer in transform.points.iter_mut().chain(transform.fc.iter_mut()) {
            perturb(&mut layer.norm);
        }
        for layer in model.local.iter_mut().chain(model.global.iter_mut()).chain(model.head.iter_mut()) {
            perturb(&mut layer.norm);
        }
        let input = features(30, 3, &device);
        let offsets = [0, 12, 30];
        let want = host(model.forward(input.clone(), &offsets));
        let folded = model.fold_batch_norm();
        let t = folded.transform.as_ref().unwrap();
        assert!(folded.local.iter().chain(&folded.head).chain(&t.points).chain(&t.fc).all(|l| l.norm.is_none()));
        let got = host(folded.forward(input, &offsets));
        let scale = want.iter().fold(1.0f32, |s, x| s.max(x.abs()));
        for (a, b) in want.iter().zip(&got) {
            assert!((a - b).abs() <= 1e-4 * scale, "{a} vs {b}");
        }
    }
}
