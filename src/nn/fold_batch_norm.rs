//! Batch norm folded into the preceding continuous convolution, for inference.
//!
//! In evaluation mode a batch norm is a per-channel affine map `y = x * s + t` with
//! `s = gamma / sqrt(running_var + eps)` and `t = beta - running_mean * s`. A continuous
//! convolution's output channel `c` is linear in its last weights (the separable form's `W[:, c]`,
//! or the full form's kernel outputs `(·, c)`), and the `1/|S|` normalisation commutes with the
//! scale, so the scale folds into those weights and the shift into the output bias.

use burn::module::Param;
use burn::nn::BatchNorm;
use burn::tensor::Tensor;

use super::continuous_conv::ContinuousConv;
use super::residual_block::ResidualBlock;

/// The per-channel scale `s` `[o]` and shift `t` `[o]` of `norm` in evaluation mode.
pub fn batch_norm_affine(norm: &BatchNorm) -> (Tensor<1>, Tensor<1>) {
    let scale = norm.gamma.val() / (norm.running_var.value() + norm.epsilon).sqrt();
    let shift = norm.beta.val() - norm.running_mean.value() * scale.clone();
    (scale, shift)
}

/// `norm(conv(·))` (norm in evaluation mode) as one convolution.
///
/// # Panics
/// When `norm` does not have the convolution's `o` channels.
pub fn fold_batch_norm(conv: &ContinuousConv, norm: &BatchNorm) -> ContinuousConv {
    let o = conv.out_features;
    let [channels] = norm.gamma.dims();
    assert_eq!(channels, o, "a batch norm over {channels} channels cannot follow a convolution with {o} outputs");
    let (scale, shift) = batch_norm_affine(norm);
    let mut folded = conv.clone();
    match &mut folded.weight {
        // Separable: output c is linear in column c of W [f, o].
        Some(linear) => {
            let w = linear.weight.val() * scale.clone().unsqueeze_dim::<2>(0);
            linear.weight = Param::from_tensor(w);
        }
        // Full: output c is linear in the kernel's outputs (·, c) of its [f * o] outputs.
        None => {
            let f = conv.in_features;
            let last = folded.kernel.layers.last_mut().expect("a kernel MLP has layers");
            let tiled = scale.clone().unsqueeze_dim::<2>(0).repeat_dim(0, f).reshape([f * o]);
            let [hidden, _] = last.weight.dims();
            let w = last.weight.val() * tiled.clone().unsqueeze_dim::<2>(0).expand([hidden, f * o]);
            last.weight = Param::from_tensor(w);
            if let Some(b) = last.bias.take() {
                last.bias = Some(Param::from_tensor(b.val() * tiled));
            }
        }
    }
    let bias = match &conv.bias {
        Some(b) => b.val() * scale + shift,
        None => shift,
    };
    folded.bias = Some(Param::from_tensor(bias));
    folded
}

impl ResidualBlock {
    /// The block for inference with its batch norm folded into the convolution (the same
    /// outputs as the block with the norm in evaluation mode; unchanged without a norm).
    pub fn fold_batch_norm(&self) -> ResidualBlock {
        let mut block = self.clone();
        if let Some(norm) = block.norm.take() {
            block.conv = fold_batch_norm(&self.conv, &norm);
        }
        block
    }
}
