//! What the voxel networks read: occupancy volumes of a batch, and where its points sit in
//! the network's coarse output volume.

use burn::tensor::{Device, Tensor, TensorData};

use crate::geometry::VoxelGrid;
use crate::nn::PointSampler;

/// Occupancy volumes and the points' trilinear corners, on a device.
#[derive(Clone, Debug)]
pub struct VoxelInput {
    /// `[clouds, frames, X, Y, Z]`: one occupancy channel per frame.
    pub occupancy: Tensor<5>,
    /// The batch's points in the `stride`-times coarser output volume.
    pub sampler: PointSampler,
}

impl VoxelInput {
    /// `frames[c]` are the frames of cloud `c` (each `[n_f, 3]`; one channel each), `points[c]`
    /// (`[n_c, 3]`) the points whose features are read back, in batch order.
    pub fn new(grid: &VoxelGrid, frames: &[Vec<&[f32]>], points: &[&[f32]], stride: usize, device: &Device) -> Self {
        assert_eq!(frames.len(), points.len(), "one list of frames per cloud");
        let channels = frames.first().map_or(1, |f| f.len());
        let [x, y, z] = grid.dims();
        let mut volume = Vec::with_capacity(frames.len() * channels * x * y * z);
        let (mut indices, mut weights) = (Vec::new(), Vec::new());
        for (c, (cloud_frames, cloud_points)) in frames.iter().zip(points).enumerate() {
            assert_eq!(cloud_frames.len(), channels, "every cloud of a batch has the same frames");
            for frame in cloud_frames {
                volume.extend(grid.occupancy(frame));
            }
            let (i, w) = grid.trilinear_corners(cloud_points, c, stride);
            indices.extend(i);
            weights.extend(w);
        }
        let occupancy = Tensor::<5>::from_data(TensorData::new(volume, [frames.len(), channels, x, y, z]), device);
        VoxelInput { occupancy, sampler: PointSampler::new(indices, weights, device) }
    }
}
