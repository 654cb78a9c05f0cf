//! The paper's 3D-FCN baseline: a ResNet over an occupancy volume whose last pooling and fully
//! connected layers are replaced by two fully convolutional (1x1x1) layers, with the coarse
//! predictions upsampled trilinearly to the voxels and read off at the points.

use serde::{Deserialize, Serialize};

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv3d, Conv3dConfig};
use burn::nn::{BatchNorm, BatchNormConfig};
use burn::tensor::{Device, Tensor, activation};

use crate::config::{ConfigCheck, ConfigError, MAX_LAYERS, MAX_WIDTH};
use crate::nn::{PointSampler, ResNet3d, ResNet3dConfig, fold_batch_norm_conv3d};

/// `VoxelFcn(fcn: (grid: ..., backbone: ..., hidden: 256))` in an experiment file: the 3D-FCN
/// baseline over an occupancy grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoxelFcnNetSpec {
    /// The grid, the backbone and the head.
    pub fcn: VoxelFcnSpec,
}

/// A 3D-FCN: the grid it reads, its ResNet backbone and its fully convolutional head.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoxelFcnSpec {
    /// The occupancy grid (the paper: 0.2 m voxels over 160 m x 80 m x 6.4 m).
    pub grid: crate::geometry::VoxelGrid,
    /// The ResNet backbone.
    #[serde(default)]
    pub backbone: BackboneSpec,
    /// Width of the first fully convolutional layer.
    #[serde(default = "default_fcn_hidden")]
    pub hidden: usize,
}

fn default_fcn_hidden() -> usize {
    256
}

/// A 3D ResNet; the defaults are ResNet-50's stages behind the stem of pccn's first 3D-FCN (a
/// 3x3x3 stride-2 convolution, no pool), which runs checkpoints written before the stem was
/// configurable; the full configs spell out ResNet-50's stem (7x7x7, stride 2, max pool).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BackboneSpec {
    /// Channels of the stem convolution.
    pub stem_channels: usize,
    /// Stride of the stem convolution.
    pub stem_stride: usize,
    /// Kernel size of the stem convolution (odd; ResNet's is 7).
    pub stem_kernel: usize,
    /// ResNet's 3x3x3 stride-2 max pool after the stem.
    pub stem_pool: bool,
    /// Blocks per stage.
    pub blocks: Vec<usize>,
    /// Width of each stage.
    pub widths: Vec<usize>,
    /// Stride of each stage's first block.
    pub strides: Vec<usize>,
    /// Bottleneck blocks (ResNet-50) instead of basic ones (ResNet-18/34).
    pub bottleneck: bool,
}

impl Default for BackboneSpec {
    fn default() -> Self {
        BackboneSpec {
            stem_channels: 64,
            stem_stride: 2,
            stem_kernel: 3,
            stem_pool: false,
            blocks: vec![3, 4, 6, 3],
            widths: vec![64, 128, 256, 512],
            strides: vec![1, 2, 2, 2],
            bottleneck: true,
        }
    }
}

impl VoxelFcnSpec {
    /// Checks the values; errors locate the field under `at` (`["model", "fcn"]`).
    pub fn check(&self, check: &ConfigCheck, at: &[&str]) -> Result<(), ConfigError> {
        let key = |k: &'static str| -> Vec<&str> { at.iter().copied().chain([k]).collect() };
        if let Some(problem) = self.grid.problem() {
            return Err(check.invalid(&key("grid"), &key("grid").join("."), problem));
        }
        let b = &self.backbone;
        check.require(b.blocks.len() == b.widths.len() && b.widths.len() == b.strides.len(), &key("backbone"), || {
            format!("blocks {:?}, widths {:?} and strides {:?} need one entry per stage", b.blocks, b.widths, b.strides)
        })?;
        check.require(
            b.stem_channels >= 1 && b.stem_stride >= 1 && b.widths.iter().chain(&b.strides).all(|v| *v >= 1),
            &key("backbone"),
            || "channels, widths and strides must be at least 1".to_string(),
        )?;
        check.require(b.stem_kernel % 2 == 1 && b.stem_kernel <= 11, &key("backbone"), || {
            format!("stem_kernel {} must be odd and at most 11 (it is padded by half its size)", b.stem_kernel)
        })?;
        check.require(
            b.widths.len() <= MAX_LAYERS && b.blocks.iter().all(|n| *n <= MAX_LAYERS) && b.widths.iter().chain([&b.stem_channels]).all(|v| *v <= MAX_WIDTH),
            &key("backbone"),
            || format!("at most {MAX_LAYERS} stages of at most {MAX_LAYERS} blocks, channels and widths at most {MAX_WIDTH} (the largest network pccn builds)"),
        )?;
        check.positive(&key("hidden"), self.hidden)
    }

    /// The 3D-FCN's config, reading `channels` occupancy channels and predicting `outputs` per
    /// point.
    pub fn config(&self, channels: usize, outputs: usize) -> VoxelFcnConfig {
        let b = &self.backbone;
        let backbone = ResNet3dConfig::new(channels)
            .with_stem_channels(b.stem_channels)
            .with_stem_stride(b.stem_stride)
            .with_stem_kernel(b.stem_kernel)
            .with_stem_pool(b.stem_pool)
            .with_blocks(b.blocks.clone())
            .with_widths(b.widths.clone())
            .with_strides(b.strides.clone())
            .with_bottleneck(b.bottleneck);
        VoxelFcnConfig::new(backbone, outputs).with_hidden(self.hidden)
    }
}

impl VoxelFcnNetSpec {
    /// Checks the values (errors locate the field under `model.fcn`).
    pub fn check(&self, check: &ConfigCheck) -> Result<(), ConfigError> {
        self.fcn.check(check, &["model", "fcn"])
    }
}

/// Configuration of a [`VoxelFcn`].
#[derive(Config, Debug)]
pub struct VoxelFcnConfig {
    /// The backbone (its `in_channels` is the volume's channel count).
    pub backbone: ResNet3dConfig,
    /// Outputs per point (classes, or 3 for flow).
    pub outputs: usize,
    /// Width of the first fully convolutional layer.
    #[config(default = 256)]
    pub hidden: usize,
}

/// The backbone and the first fully convolutional layer: a feature volume, shared by the
/// 3D-FCN, the 3D-FCN + PCCN and the flow network.
#[derive(Module, Debug)]
pub struct VoxelFeatures {
    /// The ResNet.
    pub backbone: ResNet3d,
    /// 1x1x1 convolution to `hidden` channels.
    pub fc: Conv3d,
    /// Its batch norm (`None` once folded into `fc` for inference).
    pub norm: Option<BatchNorm>,
}

/// The 3D-FCN.
#[derive(Module, Debug)]
pub struct VoxelFcn {
    /// Backbone and first fully convolutional layer.
    pub features: VoxelFeatures,
    /// The second fully convolutional layer, `hidden -> outputs`.
    pub classifier: Conv3d,
}

impl VoxelFcnConfig {
    /// Builds the feature part alone.
    pub fn init_features(&self, device: &Device) -> VoxelFeatures {
        let backbone = self.backbone.init(device);
        let fc = Conv3dConfig::new([backbone.out_channels, self.hidden], [1, 1, 1]).init(device);
        VoxelFeatures { backbone, fc, norm: Some(BatchNormConfig::new(self.hidden).init(device)) }
    }

    /// Builds the network.
    pub fn init(&self, device: &Device) -> VoxelFcn {
        assert!(self.outputs > 0 && self.hidden > 0, "outputs and hidden must be positive");
        VoxelFcn {
            features: self.init_features(device),
            classifier: Conv3dConfig::new([self.hidden, self.outputs], [1, 1, 1]).init(device),
        }
    }
}

impl VoxelFeatures {
    /// Input voxels per output cell along each axis.
    pub fn stride(&self) -> usize {
        self.backbone.stride
    }

    /// Channels of the feature volume.
    pub fn channels(&self) -> usize {
        self.fc.weight.dims()[0]
    }

    /// # Shapes
    /// - volume: `[clouds, c, X, Y, Z]`
    /// - output: `[clouds, hidden, X / stride, Y / stride, Z / stride]`
    pub fn forward(&self, volume: Tensor<5>) -> Tensor<5> {
        let h = self.fc.forward(self.backbone.forward(volume));
        activation::relu(match &self.norm {
            Some(norm) => crate::nn::batch_norm(norm, h),
            None => h,
        })
    }

    /// The feature part for inference with every batch norm folded into its convolution.
    pub fn fold_batch_norm(&self) -> VoxelFeatures {
        VoxelFeatures {
            backbone: self.backbone.fold_batch_norm(),
            fc: match &self.norm {
                Some(norm) => fold_batch_norm_conv3d(&self.fc, norm),
                None => self.fc.clone(),
            },
            norm: None,
        }
    }
}

impl VoxelFcn {
    /// # Shapes
    /// - volume: `[clouds, c, X, Y, Z]`
    /// - sampler: the `n` points of the batch in the coarse volume
    /// - output: `[n, outputs]`
    pub fn forward(&self, volume: Tensor<5>, sampler: &PointSampler) -> Tensor<2> {
        sampler.sample(self.classifier.forward(self.features.forward(volume)))
    }

    /// The network for inference with every batch norm folded into its convolution.
    pub fn fold_batch_norm(&self) -> VoxelFcn {
        VoxelFcn { features: self.features.fold_batch_norm(), classifier: self.classifier.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::VoxelGrid;

    #[test]
    fn every_point_gets_a_prediction() {
        let device = Device::flex();
        let backbone = ResNet3dConfig::new(1)
            .with_stem_channels(4)
            .with_blocks(vec![1, 1])
            .with_widths(vec![4, 4])
            .with_bottleneck(false)
            .with_strides(vec![1, 2]);
        let fcn = VoxelFcnConfig::new(backbone, 5).with_hidden(8).init(&device);
        let grid = VoxelGrid { min: [0.0; 3], max: [4.0, 4.0, 2.0], voxel: 0.5 };
        let points = [0.1, 0.2, 0.3, 3.9, 3.9, 1.9, 2.0, 1.0, 1.0];
        let volume = Tensor::<1>::from_floats(grid.occupancy(&points).as_slice(), &device).reshape([1, 1, 8, 8, 4]);
        let (indices, weights) = grid.trilinear_corners(&points, 0, fcn.features.stride());
        let out = fcn.forward(volume, &PointSampler::new(indices, weights, &device));
        assert_eq!(out.dims(), [3, 5]);
    }
}
