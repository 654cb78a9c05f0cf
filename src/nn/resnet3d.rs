//! A 3D residual network over voxel volumes: the 3D-FCN's backbone.
//!
//! He et al.'s ResNet with 3x3x3 convolutions: a stem, then stages of basic blocks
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
    /// Batch norm after each convolution.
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
    /// The stem's batch norm.
    pub stem_norm: BatchNorm,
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
            stem: conv([self.in_channels, self.stem_channels], 3, self.stem_stride, device),
            stem_norm: BatchNormConfig::new(self.stem_channels).init(device),
            blocks,
            stride: self.stem_stride * self.strides.iter().product::<usize>(),
            out_channels: channels,
        }
    }
}

impl ResBlock3d {
    /// `[b, c, x, y, z] -> [b, c', x / s, y / s, z / s]`.
    pub fn forward(&self, input: Tensor<5>) -> Tensor<5> {
        let last = self.convs.len() - 1;
        let mut h = input.clone();
        for (i, (conv, norm)) in self.convs.iter().zip(&self.norms).enumerate() {
            h = norm.forward(conv.forward(h));
            if i < last {
                h = activation::relu(h);
            }
        }
        let skip = match (&self.shortcut, &self.shortcut_norm) {
            (Some(conv), Some(norm)) => norm.forward(conv.forward(input)),
            _ => input,
        };
        activation::relu(h + skip)
    }
}

impl ResNet3d {
    /// # Shapes
    /// - volume: `[clouds, in_channels, X, Y, Z]`
    /// - output: `[clouds, out_channels, ceil(X / stride), ceil(Y / stride), ceil(Z / stride)]`
    pub fn forward(&self, volume: Tensor<5>) -> Tensor<5> {
        let h = activation::relu(self.stem_norm.forward(self.stem.forward(volume)));
        self.blocks.iter().fold(h, |h, block| block.forward(h))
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
    fn resnet50_stages_have_resnet50s_block_counts() {
        let config = ResNet3dConfig::new(1);
        assert_eq!(config.blocks.iter().sum::<usize>(), 16);
        assert_eq!(config.out_channels(), 2048);
    }
}
