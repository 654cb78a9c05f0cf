//! The paper's 3D-FCN baseline: a ResNet over an occupancy volume whose last pooling and fully
//! connected layers are replaced by two fully convolutional (1x1x1) layers, with the coarse
//! predictions upsampled trilinearly to the voxels and read off at the points.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv3d, Conv3dConfig};
use burn::nn::{BatchNorm, BatchNormConfig};
use burn::tensor::{Device, Tensor, activation};

use crate::nn::{PointSampler, ResNet3d, ResNet3dConfig};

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
    /// Its batch norm.
    pub norm: BatchNorm,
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
        VoxelFeatures { backbone, fc, norm: BatchNormConfig::new(self.hidden).init(device) }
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
        activation::relu(self.norm.forward(self.fc.forward(self.backbone.forward(volume))))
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
