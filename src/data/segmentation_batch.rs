//! Labelled clouds and batches of them, with their neighbourhoods, ready for a device.

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};

use crate::geometry::{CloudBatch, NeighborError, NeighborWindow, Neighborhood, search_neighbors};
use crate::nn::NeighborTensors;

/// The label a point gets when its raw id maps to no class; skipped by the metrics and the loss.
pub const IGNORE_LABEL: u32 = u32::MAX;

/// One cloud with a label per point.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentationCloud {
    /// A name for reports and prediction files.
    pub name: String,
    /// Positions `[n, 3]` in metres.
    pub positions: Vec<f32>,
    /// Input features `[n, feature_dim]`.
    pub features: Vec<f32>,
    /// Features per point.
    pub feature_dim: usize,
    /// When the first three features are the position minus this origin, augmentation moves
    /// them with the positions.
    pub xyz_feature_origin: Option<[f32; 3]>,
    /// Class per point `[n]`.
    pub labels: Vec<u32>,
}

impl SegmentationCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True when the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The first NaN or infinite value of the cloud, described ("point 7 has x = NaN"), so
    /// that a damaged file is an error naming the point before anything reaches a loss.
    pub fn first_non_finite(&self) -> Option<String> {
        use super::finite_values::{first_non_finite_feature, first_non_finite_xyz};
        first_non_finite_xyz(&self.positions).or_else(|| first_non_finite_feature(&self.features, self.feature_dim))
    }

    /// The neighbourhood of every point among the cloud's own points.
    pub fn neighborhood(&self, window: NeighborWindow) -> Result<Neighborhood, NeighborError> {
        let cloud = CloudBatch::single(self.positions.clone(), 3);
        search_neighbors(&cloud, &cloud, window)
    }
}

/// The neighbourhood of every cloud, computed once and shared by every layer and epoch.
/// Errors name the cloud.
pub fn cloud_neighborhoods(clouds: &[SegmentationCloud], window: NeighborWindow) -> crate::Result<Vec<Neighborhood>> {
    clouds.iter().map(|c| c.neighborhood(window).map_err(|e| crate::PccnError::format(&c.name, e.to_string()))).collect()
}

/// Several clouds concatenated, as tensors on one device.
#[derive(Clone, Debug)]
pub struct SegmentationBatch {
    /// `[n, 3]`
    pub positions: Tensor<2>,
    /// `[n, feature_dim]`
    pub features: Tensor<2>,
    /// `[n]`
    pub labels: Tensor<1, Int>,
    /// `[n]`, true where a point has a class (`None` when every point has one); points with
    /// [`IGNORE_LABEL`](super::IGNORE_LABEL) or any label of `classes` or more are false.
    pub labelled: Option<Tensor<1, Bool>>,
    /// Neighbours of every point within its own cloud, global indices, `[n, k]`.
    pub neighbors: NeighborTensors,
    /// `clouds + 1` point offsets.
    pub offsets: Vec<usize>,
    /// Occupancy volumes, for the voxel networks (see [`SegmentationBatch::with_voxels`]).
    pub voxels: Option<super::VoxelInput>,
}

impl SegmentationBatch {
    /// Concatenates `clouds` (with their precomputed neighbourhoods) onto `device`; labels of
    /// `classes` or more (an ignore label) are masked out of the loss.
    pub fn new(clouds: &[(&SegmentationCloud, &Neighborhood)], classes: usize, device: &Device) -> Self {
        let n: usize = clouds.iter().map(|(c, _)| c.len()).sum();
        let feature_dim = clouds[0].0.feature_dim;
        let k = clouds[0].1.k;
        let mut positions = Vec::with_capacity(n * 3);
        let mut features = Vec::with_capacity(n * feature_dim);
        let mut labels: Vec<i64> = Vec::with_capacity(n);
        let mut merged = Neighborhood { indices: Vec::with_capacity(n * k), valid: Vec::with_capacity(n * k), queries: n, k };
        let mut offsets = vec![0];
        for (cloud, neighborhood) in clouds {
            assert_eq!(cloud.feature_dim, feature_dim, "clouds of one batch share their features");
            assert_eq!(neighborhood.k, k, "clouds of one batch share their window");
            let base = *offsets.last().unwrap() as u32;
            positions.extend_from_slice(&cloud.positions);
            features.extend_from_slice(&cloud.features);
            labels.extend(cloud.labels.iter().map(|&l| l as i64));
            merged.indices.extend(neighborhood.indices.iter().map(|&i| i + base));
            merged.valid.extend_from_slice(&neighborhood.valid);
            offsets.push(offsets.last().unwrap() + cloud.len());
        }
        Self::assemble(positions, features, feature_dim, labels, merged, offsets, classes, device)
    }

    /// A batch of one cloud, its neighbourhood moved into the batch's neighbour table rather
    /// than copied (a 2 M-point cloud's `[n, 32]` table is 256 MB on the host).
    pub fn single(cloud: &SegmentationCloud, neighborhood: Neighborhood, classes: usize, device: &Device) -> Self {
        let labels = cloud.labels.iter().map(|&l| l as i64).collect();
        let offsets = vec![0, cloud.len()];
        Self::assemble(cloud.positions.clone(), cloud.features.clone(), cloud.feature_dim, labels, neighborhood, offsets, classes, device)
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        positions: Vec<f32>,
        features: Vec<f32>,
        feature_dim: usize,
        mut labels: Vec<i64>,
        merged: Neighborhood,
        offsets: Vec<usize>,
        classes: usize,
        device: &Device,
    ) -> Self {
        let n = labels.len();
        // Ignored points are uploaded as -1 (devices store Int as i32) and masked.
        let limit = i64::try_from(classes).unwrap_or(i64::MAX).min(i32::MAX as i64);
        labels.iter_mut().filter(|l| **l >= limit).for_each(|l| *l = -1);
        let labelled = labels.contains(&-1).then(|| {
            let mask: Vec<bool> = labels.iter().map(|&l| l >= 0).collect();
            Tensor::<1, Bool>::from_data(TensorData::new(mask, [n]), device)
        });
        SegmentationBatch {
            labelled,
            positions: Tensor::from_data(TensorData::new(positions, [n, 3]), device),
            features: Tensor::from_data(TensorData::new(features, [n, feature_dim]), device),
            labels: Tensor::from_data(TensorData::new(labels, [n]), device),
            neighbors: NeighborTensors::from_owned(merged, device),
            offsets,
            voxels: None,
        }
    }

    /// The batch with the occupancy volume of every cloud in `grid` added, its points located in
    /// a volume `stride` times coarser (what a voxel network's output is).
    pub fn with_voxels(mut self, clouds: &[&SegmentationCloud], grid: &crate::geometry::VoxelGrid, stride: usize, device: &Device) -> Self {
        let frames: Vec<Vec<&[f32]>> = clouds.iter().map(|c| vec![c.positions.as_slice()]).collect();
        let points: Vec<&[f32]> = clouds.iter().map(|c| c.positions.as_slice()).collect();
        self.voxels = Some(super::VoxelInput::new(grid, &frames, &points, stride, device));
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_value_is_named_by_point_and_field() {
        let mut cloud = SegmentationCloud {
            name: "c".into(),
            positions: vec![0.0; 6],
            features: vec![0.0; 8],
            feature_dim: 4,
            xyz_feature_origin: None,
            labels: vec![0, 0],
        };
        assert_eq!(cloud.first_non_finite(), None);
        cloud.features[7] = f32::INFINITY;
        assert_eq!(cloud.first_non_finite().as_deref(), Some("point 1 has input feature 3 of 4 = inf"));
        cloud.positions[5] = f32::NAN;
        assert_eq!(cloud.first_non_finite().as_deref(), Some("point 1 has z = NaN"));
    }
}
