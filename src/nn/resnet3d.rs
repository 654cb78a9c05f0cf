//! A 3D residual network over voxel volumes: the 3D-FCN's backbone.
//!
//! He et al.'s ResNet with 3x3x3 convolutions: a stem (a convolution, optionally followed by
//! ResNet's 3x3x3 stride-2 max pool), then stages of basic blocks
//! (3x3x3, 3x3x3) or bottleneck blocks (1x1x1, 3x3x3, 1x1x1 with 4x expansion, as in
//! ResNet-50), the first block of a stage striding. The classifier head of the original (global
//! pooling and a fully connected layer) is left out: the output is a feature volume.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv3d, Conv3dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig3d};
use burn::tensor::{Device, Tensor, activation};

/// Configuration of a [`ResNet3d`].
#[derive(Config, Debug)]
pub struct ResNet3dConfig {
    /// Channels of the input volume (1 for occupancy, 2 for two frames).
    pub in_channels: usize,
    /// Channels of the stem convolution.
    #[config(default = 64)]
    pub stem_channels: usize,
    /// Stride of the stem convolution.
    #[config(default = 1)]
    pub stem_stride: usize,
    /// Kernel size of the stem convolution (ResNet's is 7, padded by 3).
    #[config(default = 3)]
    pub stem_kernel: usize,
    /// A 3x3x3 max pool of stride 2 after the stem (ResNet's), halving the volume again.
    #[config(default = false)]
    pub stem_pool: bool,
    /// Blocks per stage (`[3, 4, 6, 3]` for ResNet-50).
    #[config(default = "vec![3, 4, 6, 3]")]
    pub blocks: Vec<usize>,
    /// Width of each stage (`[64, 128, 256, 512]` for ResNet-50; bottleneck blocks output 4x).
    #[config(default = "vec![64, 128, 256, 512]")]
    pub widths: Vec<usize>,
    /// Stride of each stage's first block.
    #[config(default = "vec![1, 2, 2, 2]")]
    pub strides: Vec<usize>,
    /// Bottleneck blocks (ResNet-50 and deeper) instead of basic blocks (ResNet-18/34).
    #[config(default = true)]
    pub bottleneck: bool,
}

/// One residual block: `relu(shortcut(x) + bn(conv(...)))`.
#[derive(Module, Debug)]
pub struct ResBlock3d {
    /// The convolutions, input first.
    pub convs: Vec<Conv3d>,
    /// Batch norm after each convolution (none once folded into them for inference).
    pub norms: Vec<BatchNorm>,
    /// A strided 1x1x1 projection when the shape changes.
    pub shortcut: Option<Conv3d>,
    /// Its batch norm.
    pub shortcut_norm: Option<BatchNorm>,
}

/// The backbone.
#[derive(Module, Debug)]
pub struct ResNet3d {
    /// The stem convolution.
    pub stem: Conv3d,
    /// The stem's batch norm (`None` once folded into the stem for inference).
    pub stem_norm: Option<BatchNorm>,
    /// Whether the stem ends with a 3x3x3 stride-2 max pool.
    pub stem_pool: bool,
    /// Every block of every stage, in order.
    pub blocks: Vec<ResBlock3d>,
    /// Total stride (input voxels per output cell along each axis).
    pub stride: usize,
    /// Output channels.
    pub out_channels: usize,
}

fn conv(channels: [usize; 2], size: usize, stride: usize, device: &Device) -> Conv3d {
    let pad = size / 2;
    Conv3dConfig::new(channels, [size; 3])
        .with_stride([stride; 3])
        .with_padding(PaddingConfig3d::Explicit(pad, pad, pad))
        .with_bias(false)
        .init(device)
}

impl ResNet3dConfig {
    /// Output channels of the backbone.
    pub fn out_channels(&self) -> usize {
        let last = self.widths.last().copied().unwrap_or(self.stem_channels);
        if self.bottleneck && !self.widths.is_empty() { 4 * last } else { last }
    }

    /// Builds the backbone.
    pub fn init(&self, device: &Device) -> ResNet3d {
        assert!(self.in_channels > 0, "in_channels must be positive");
        assert!(
            self.blocks.len() == self.widths.len() && self.widths.len() == self.strides.len(),
            "blocks {:?}, widths {:?} and strides {:?} must have one entry per stage",
            self.blocks,
            self.widths,
            self.strides
        );
        assert!(self.stem_stride >= 1 && self.strides.iter().all(|&s| s >= 1), "strides must be at least 1");
        assert!(self.stem_kernel % 2 == 1, "the stem kernel must be odd (it is padded by half its size)");
        let mut blocks = Vec::new();
        let mut channels = self.stem_channels;
        for ((&count, &width), &stride) in self.blocks.iter().zip(&self.widths).zip(&self.strides) {
            let out = if self.bottleneck { 4 * width } else { width };
            for b in 0..count {
                let s = if b == 0 { stride } else { 1 };
                let convs = if self.bottleneck {
                    vec![conv([channels, width], 1, 1, device), conv([width, width], 3, s, device), conv([width, out], 1, 1, device)]
                } else {
                    vec![conv([channels, width], 3, s, device), conv([width, out], 3, 1, device)]
                };
                let norms = convs.iter().map(|c| BatchNormConfig::new(c.weight.dims()[0]).init(device)).collect();
                let project = s != 1 || channels != out;
                blocks.push(ResBlock3d {
                    convs,
                    norms,
                    shortcut: project.then(|| conv([channels, out], 1, s, device)),
                    shortcut_norm: project.then(|| BatchNormConfig::new(out).init(device)),
                });
                channels = out;
            }
        }
        ResNet3d {
            stem: conv([self.in_channels, self.stem_channels], self.stem_kernel, self.stem_stride, device),
            stem_norm: Some(BatchNormConfig::new(self.stem_channels).init(device)),
            stem_pool: self.stem_pool,
            blocks,
            stride: self.stem_stride * if self.stem_pool { 2 } else { 1 } * self.strides.iter().product::<usize>(),
            out_channels: channels,
        }
    }
}

impl ResBlock3d {
    /// `[b, c, x, y, z] -> [b, c', x / s, y / s, z / s]`.
    pub fn forward(&self, input: Tensor<5>) -> Tensor<5> {
        let last = self.convs.len() - 1;
        let mut h = input.clone();
        for (i, conv) in self.convs.iter().enumerate() {
            h = conv.forward(h);
            if let Some(norm) = self.norms.get(i) {
                h = crate::nn::batch_norm(norm, h);
            }
            if i < last {
                h = activation::relu(h);
            }
        }
        let skip = match (&self.shortcut, &self.shortcut_norm) {
            (Some(conv), Some(norm)) => crate::nn::batch_norm(norm, conv.forward(input)),
            (Some(conv), None) => conv.forward(input),
            (None, _) => input,
        };
        activation::relu(h + skip)
    }

    /// The block for inference with every batch norm folded into its convolution.
    ///
    /// # Panics
    /// When some but not all convolutions have a norm.
    pub fn fold_batch_norm(&self) -> ResBlock3d {
        assert!(self.norms.is_empty() || self.norms.len() == self.convs.len(), "a norm after every convolution, or none");
        let convs = match self.norms.is_empty() {
            true => self.convs.clone(),
            false => self.convs.iter().zip(&self.norms).map(|(c, n)| fold_batch_norm_conv3d(c, n)).collect(),
        };
        let shortcut = match (&self.shortcut, &self.shortcut_norm) {
            (Some(conv), Some(norm)) => Some(fold_batch_norm_conv3d(conv, norm)),
            (shortcut, _) => shortcut.clone(),
        };
        ResBlock3d { convs, norms: Vec::new(), shortcut, shortcut_norm: None }
    }
}

/// `norm(conv(·))` (norm in evaluation mode) as one convolution: output channel `c`'s weights
/// `[c, ..]` and bias scaled by the norm's `s_c`, its shift `t_c` added to the bias.
///
/// # Panics
/// When `norm` does not have the convolution's output channels.
pub fn fold_batch_norm_conv3d(conv: &Conv3d, norm: &BatchNorm) -> Conv3d {
    let [out, i, x, y, z] = conv.weight.dims();
    let [channels] = norm.gamma.dims();
    assert_eq!(channels, out, "a batch norm over {channels} channels cannot follow a convolution with {out} outputs");
    let (scale, shift) = super::batch_norm_affine(norm);
    let mut folded = conv.clone();
    let weight = conv.weight.val() * scale.clone().reshape([out, 1, 1, 1, 1]).expand([out, i, x, y, z]);
    folded.weight = burn::module::Param::from_tensor(weight);
    let bias = match &conv.bias {
        Some(b) => b.val() * scale + shift,
        None => shift,
    };
    folded.bias = Some(burn::module::Param::from_tensor(bias));
    folded
}

impl ResNet3d {
    /// # Shapes
    /// - volume: `[clouds, in_channels, X, Y, Z]`
    /// - output: `[clouds, out_channels, ceil(X / stride), ceil(Y / stride), ceil(Z / stride)]`
    pub fn forward(&self, volume: Tensor<5>) -> Tensor<5> {
        let h = self.stem.forward(volume);
        let h = activation::relu(match &self.stem_norm {
            Some(norm) => crate::nn::batch_norm(norm, h),
            None => h,
        });
        let h = if self.stem_pool { super::max_pool3d(h, 3, 2, 1) } else { h };
        self.blocks.iter().fold(h, |h, block| block.forward(h))
    }

    /// The backbone for inference with every batch norm folded into its convolution.
    pub fn fold_batch_norm(&self) -> ResNet3d {
        ResNet3d {
            stem: match &self.stem_norm {
                Some(norm) => fold_batch_norm_conv3d(&self.stem, norm),
                None => self.stem.clone(),
            },
            stem_norm: None,
            stem_pool: self.stem_pool,
            blocks: self.blocks.iter().map(ResBlock3d::fold_batch_norm).collect(),
            stride: self.stride,
            out_channels: self.out_channels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_and_widths_shape_the_output() {
        let device = Device::flex();
        let config = ResNet3dConfig::new(2)
            .with_stem_channels(4)
            .with_blocks(vec![1, 1])
            .with_widths(vec![4, 8])
            .with_strides(vec![1, 2])
            .with_bottleneck(false);
        let net = config.init(&device);
        assert_eq!(net.stride, 2);
        let out = net.forward(Tensor::zeros([1, 2, 5, 4, 3], &device));
        assert_eq!(out.dims(), [1, 8, 3, 2, 2]);
        assert_eq!(config.out_channels(), 8);
    }

    #[test]
    fn folding_batch_norm_keeps_the_output_volume() {
        use burn::module::{Param, RunningState};
        use burn::tensor::TensorData;
        let device = Device::flex();
        device.seed(4);
        let mut net = ResNet3dConfig::new(1)
            .with_stem_channels(3)
            .with_blocks(vec![1, 1])
            .with_widths(vec![2, 4])
            .with_strides(vec![1, 2])
            .init(&device);
        let mut rng = crate::rng::SplitMix64::new(11);
        let mut perturb = |norm: &mut BatchNorm| {
            let [c] = norm.gamma.dims();
            let mut v = |lo, hi| Tensor::<1>::from_data(TensorData::new(rng.uniform_vec(c, lo, hi), [c]), &device);
            norm.gamma = Param::from_tensor(v(0.5, 2.0));
            norm.beta = Param::from_tensor(v(-1.0, 1.0));
            norm.running_mean = RunningState::new(v(-1.0, 1.0));
            norm.running_var = RunningState::new(v(0.2, 3.0));
        };
        perturb(net.stem_norm.as_mut().unwrap());
        for block in &mut net.blocks {
            block.norms.iter_mut().chain(block.shortcut_norm.iter_mut()).for_each(&mut perturb);
        }
        let volume: Vec<f32> = (0..6 * 5 * 4).map(|i| ((i * 7) % 3) as f32).collect();
        let volume = Tensor::<1>::from_floats(volume.as_slice(), &device).reshape([1, 1, 6, 5, 4]);
        let host = |t: Tensor<5>| t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
        let want = host(net.forward(volume.clone()));
        let folded = net.fold_batch_norm();
        assert!(folded.stem_norm.is_none() && folded.blocks.iter().all(|b| b.norms.is_empty() && b.shortcut_norm.is_none()));
        let got = host(folded.forward(volume));
        let scale = want.iter().fold(1.0f32, |s, x| s.max(x.abs()));
        for (a, b) in want.iter().zip(&got) {
            assert!((a - b).abs() <= 1e-4 * scale, "{a} vs {b}");
        }
    }

    #[test]
    fn resnets_stem_pool_halves_the_volume_again() {
        let device = Device::flex();
        let config = ResNet3dConfig::new(1)
            .with_stem_channels(2)
            .with_stem_kernel(7)
            .with_stem_stride(2)
            .with_stem_pool(true)
            .with_blocks(vec![1, 1])
            .with_widths(vec![2, 2])
            .with_strides(vec![1, 2])
            .with_bottleneck(false);
        let net = config.init(&device);
        assert_eq!(net.stride, 8);
        assert_eq!(net.stem.weight.dims(), [2, 1, 7, 7, 7]);
        // The paper's 800 x 400 x 32 grid at stride 32 is 25 x 13 x 1 cells; here 17 x 9 x 3 at
        // stride 8: every step rounds up.
        let out = net.forward(Tensor::zeros([1, 1, 17, 9, 3], &device));
        assert_eq!(out.dims(), [1, 2, 3, 2, 1]);
    }

    #[test]
    fn resnet50_stages_have_resnet50s_block_counts() {
        let config = ResNet3dConfig::new(1);
        assert_eq!(config.blocks.iter().sum::<usize>(), 16);
        assert_eq!(config.out_channels(), 2048);
    }
}
