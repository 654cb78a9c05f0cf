//! Several scene-flow pairs as tensors on one device.

use burn::tensor::{Device, Tensor, TensorData};

use super::flow_splits::FlowSample;
use super::voxel_input::VoxelInput;
use crate::geometry::{Neighborhood, VoxelGrid};
use crate::nn::NeighborTensors;

/// Pairs concatenated: first frames back to back, second frames back to back.
#[derive(Clone, Debug)]
pub struct FlowBatch {
    /// First-frame points `[n, 3]`.
    pub source: Tensor<2>,
    /// Second-frame points `[m, 3]`.
    pub target: Tensor<2>,
    /// True flow `[n, 3]`.
    pub flow: Tensor<2>,
    /// Neighbours of every first-frame point among its own frame, `[n, k]`.
    pub source_neighbors: NeighborTensors,
    /// Neighbours of every first-frame point among its pair's second frame, `[n, k]`.
    pub cross_neighbors: NeighborTensors,
    /// Both whole frames' occupancy `[pairs, 2, X, Y, Z]`, first-frame points in the coarse volume.
    pub voxels: VoxelInput,
    /// `pairs + 1` first-frame point offsets.
    pub offsets: Vec<usize>,
}

fn merge(parts: &[(&Neighborhood, u32)]) -> Neighborhood {
    let k = parts[0].0.k;
    let mut merged = Neighborhood { indices: vec![], valid: vec![], queries: 0, k };
    for (n, base) in parts {
        assert_eq!(n.k, k, "pairs of one batch share their window");
        merged.indices.extend(n.indices.iter().map(|&i| i + base));
        merged.valid.extend_from_slice(&n.valid);
        merged.queries += n.queries;
    }
    merged
}

impl FlowBatch {
    /// Uploads `pairs` to `device`, with their occupancy in `grid` at the network's `stride`.
    pub fn new(pairs: &[&FlowSample], grid: &VoxelGrid, stride: usize, device: &Device) -> Self {
        let (mut source, mut target, mut flow) = (vec![], vec![], vec![]);
        let (mut own, mut cross) = (vec![], vec![]);
        let mut offsets = vec![0];
        for pair in pairs {
            own.push((&pair.source_neighbors, (source.len() / 3) as u32));
            cross.push((&pair.cross_neighbors, (target.len() / 3) as u32));
            source.extend_from_slice(&pair.source);
            target.extend_from_slice(&pair.target);
            flow.extend_from_slice(&pair.flow);
            offsets.push(source.len() / 3);
        }
        // The occupancy of the whole frames, not of the points drawn from them.
        let frames: Vec<Vec<&[f32]>> = pairs.iter().map(|p| p.full_frames.iter().map(Vec::as_slice).collect()).collect();
        let points: Vec<&[f32]> = pairs.iter().map(|p| p.source.as_slice()).collect();
        let voxels = VoxelInput::new(grid, &frames, &points, stride, device);
        let (n, m) = (source.len() / 3, target.len() / 3);
        FlowBatch {
            source: Tensor::from_data(TensorData::new(source, [n, 3]), device),
            target: Tensor::from_data(TensorData::new(target, [m, 3]), device),
            flow: Tensor::from_data(TensorData::new(flow, [n, 3]), device),
            source_neighbors: NeighborTensors::from_owned(merge(&own), device),
            cross_neighbors: NeighborTensors::from_owned(merge(&cross), device),
            voxels,
            offsets,
        }
    }
}
