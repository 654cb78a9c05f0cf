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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{CloudBatch, NeighborWindow, search_neighbors};
    use crate::nn::{ContinuousConvConfig, KernelForm, NeighborTensors};
    use crate::rng::SplitMix64;
    use burn::module::RunningState;
    use burn::nn::BatchNormConfig;
    use burn::tensor::{Device, TensorData};

    fn host(t: Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn both_kernel_forms_fold_to_the_same_outputs() {
        let device = Device::flex();
        device.seed(8);
        let mut rng = SplitMix64::new(6);
        let (n, f, o) = (120, 3, 5);
        let coords = rng.uniform_vec(n * 3, 0.0, 2.0);
        let cloud = CloudBatch::single(coords.clone(), 3);
        // A radius window: some slots masked, so the 1/|S| normalisation varies by point.
        let window = NeighborWindow::Radius { radius: 0.5, max_neighbors: 8 };
        let neighbors = NeighborTensors::new(&search_neighbors(&cloud, &cloud, window).unwrap(), &device);
        let positions = Tensor::<2>::from_data(TensorData::new(coords, [n, 3]), &device);
        let features = Tensor::<2>::from_data(TensorData::new(rng.normal_vec(n * f), [n, f]), &device);
        let v = |rng: &mut SplitMix64, lo, hi| Tensor::<1>::from_data(TensorData::new(rng.uniform_vec(o, lo, hi), [o]), &device);
        for form in [KernelForm::Separable, KernelForm::Full] {
            let conv = ContinuousConvConfig::new(f, o).with_form(form).init(&device);
            let conv = ContinuousConv { bias: Some(Param::from_tensor(v(&mut rng, -1.0, 1.0))), ..conv };
            let mut norm = BatchNormConfig::new(o).init(&device);
            norm.gamma = Param::from_tensor(v(&mut rng, 0.5, 2.0));
            norm.beta = Param::from_tensor(v(&mut rng, -1.0, 1.0));
            norm.running_mean = RunningState::new(v(&mut rng, -1.0, 1.0));
            norm.running_var = RunningState::new(v(&mut rng, 0.2, 3.0));
            let want = host(norm.forward(conv.forward(features.clone(), positions.clone(), positions.clone(), &neighbors)));
            let folded = fold_batch_norm(&conv, &norm);
            let got = host(folded.forward(features.clone(), positions.clone(), positions.clone(), &neighbors));
            let scale = want.iter().fold(1.0f32, |s, x| s.max(x.abs()));
            for (a, b) in want.iter().zip(&got) {
                assert!((a - b).abs() <= 1e-4 * scale, "{form:?}: {a} vs {b}");
            }
        }
    }
}
