//! Carrying a feature volume back to points: trilinear interpolation as a gather and a weighted
//! sum (differentiable in the volume).

use burn::tensor::{Device, Int, Tensor, TensorData};

/// The 8 corners and weights of every point in a `[clouds, X', Y', Z']` volume (see
/// [`crate::geometry::VoxelGrid::trilinear_corners`]), on a device.
#[derive(Clone, Debug)]
pub struct PointSampler {
    /// Flat cell indices, `[n, 8]`.
    pub indices: Tensor<2, Int>,
    /// Interpolation weights, `[n, 8]` (each row sums to 1).
    pub weights: Tensor<2>,
}

impl PointSampler {
    /// Uploads `[n * 8]` corner indices and weights.
    pub fn new(indices: Vec<i64>, weights: Vec<f32>, device: &Device) -> Self {
        assert_eq!(indices.len(), weights.len(), "one weight per corner index");
        assert_eq!(indices.len() % 8, 0, "8 corners per point");
        let n = indices.len() / 8;
        PointSampler {
            indices: Tensor::<2, Int>::from_data(TensorData::new(indices, [n, 8]), device),
            weights: Tensor::<2>::from_data(TensorData::new(weights, [n, 8]), device),
        }
    }

    /// Points sampled.
    pub fn points(&self) -> usize {
        self.indices.dims()[0]
    }

    /// Interpolates `volume` at every point.
    ///
    /// # Shapes
    /// - volume: `[clouds, c, X', Y', Z']`
    /// - output: `[n, c]`
    pub fn sample(&self, volume: Tensor<5>) -> Tensor<2> {
        let [b, c, x, y, z] = volume.dims();
        let rows = volume.permute([0, 2, 3, 4, 1]).reshape([b * x * y * z, c]);
        let n = self.points();
        // gather, not select: select's backward sums wrongly on wgpu past 2^16 indices.
        let index = self.indices.clone().reshape([n * 8, 1]).expand([n * 8, c]);
        let corners = rows.gather(0, index) * self.weights.clone().reshape([n * 8, 1]);
        corners.reshape([n, 8, c]).sum_dim(1).reshape([n, c])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::VoxelGrid;

    #[test]
    fn sampling_a_volume_at_voxel_centres_reads_the_voxels() {
        let device = Device::flex();
        let grid = VoxelGrid { min: [0.0; 3], max: [2.0, 2.0, 2.0], voxel: 1.0 };
        let values: Vec<f32> = (0..16).map(|v| v as f32).collect();
        // Two clouds, two channels: channel 1 is channel 0 plus 100.
        let volume = Tensor::<1>::from_data(TensorData::new(values, [16]), &device).reshape([2, 1, 2, 2, 2]);
        let volume = Tensor::cat(vec![volume.clone(), volume + 100.0], 1);
        let (mut indices, mut weights) = grid.trilinear_corners(&[1.5, 0.5, 1.5], 0, 1);
        let (i2, w2) = grid.trilinear_corners(&[0.5, 0.5, 0.5], 1, 1);
        indices.extend(i2);
        weights.extend(w2);
        let sampler = PointSampler::new(indices, weights, &device);
        let out = sampler.sample(volume).into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
        let expected = [5.0, 105.0, 8.0, 108.0];
        for (o, e) in out.iter().zip(expected) {
            assert!((o - e).abs() < 1e-5, "{out:?}");
        }
    }
}
