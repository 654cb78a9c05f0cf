//! PointNet's shared per-point layer (linear, optional batch norm, ReLU), and stacks of them.

use burn::module::{Module, Param};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor, activation};

use crate::nn::{batch_norm_affine, linear_rows};

/// A linear layer, batch norm (optional) and ReLU, applied to every point.
#[derive(Module, Debug)]
pub struct PointwiseLayer {
    /// `[in, out]`.
    pub linear: Linear,
    /// Over the `out` features.
    pub norm: Option<BatchNorm>,
}

impl PointwiseLayer {
    pub(super) fn new(input: usize, output: usize, batch_norm: bool, device: &Device) -> Self {
        PointwiseLayer {
            linear: LinearConfig::new(input, output).init(device),
            norm: batch_norm.then(|| BatchNormConfig::new(output).init(device)),
        }
    }

    /// `[n, in] -> [n, out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let y = linear_rows(x, self.linear.weight.val(), self.linear.bias.as_ref().map(|b| b.val()));
        activation::relu(match &self.norm {
            Some(norm) => crate::nn::batch_norm(norm, y),
            None => y,
        })
    }

    /// The layer for inference with its batch norm folded into the linear map: `W s`, `b s + t`
    /// with the norm's evaluation-mode scale `s` and shift `t` (unchanged without a norm).
    pub fn fold_batch_norm(&self) -> PointwiseLayer {
        let Some(norm) = &self.norm else { return self.clone() };
        let (scale, shift) = batch_norm_affine(norm);
        let mut linear = self.linear.clone();
        linear.weight = Param::from_tensor(linear.weight.val() * scale.clone().unsqueeze_dim::<2>(0));
        let bias = match &self.linear.bias {
            Some(b) => b.val() * scale + shift,
            None => shift,
        };
        linear.bias = Some(Param::from_tensor(bias));
        PointwiseLayer { linear, norm: None }
    }
}

/// Pointwise layers of `widths` from `input` features, and the last width.
pub(super) fn stack(input: usize, widths: &[usize], batch_norm: bool, device: &Device) -> (Vec<PointwiseLayer>, usize) {
    let mut layers = Vec::new();
    let mut width = input;
    for &w in widths {
        layers.push(PointwiseLayer::new(width, w, batch_norm, device));
        width = w;
    }
    (layers, width)
}
