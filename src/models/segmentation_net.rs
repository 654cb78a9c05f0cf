//! Every segmentation network of the paper behind one type, so that training, evaluation and
//! checkpoints treat them alike.

use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::{DrivingPccn, FcnPccn, IndoorPccn, PointNetSegmentation, VoxelFcn};
use crate::data::{SegmentationBatch, SegmentationCloud};
use crate::geometry::{Neighborhood, VoxelGrid};

/// A per-point classifier.
#[derive(Module, Debug)]
pub enum SegmentationNet {
    /// Continuous convolutions with a global feature (S3DIS).
    Indoor(IndoorPccn),
    /// Deep residual continuous convolutions (driving scenes).
    Driving(DrivingPccn),
    /// The voxel baseline.
    Fcn(VoxelFcn),
    /// The voxel baseline refined by continuous convolutions.
    FcnPccn(FcnPccn),
    /// The PointNet baseline.
    PointNet(PointNetSegmentation),
}

impl SegmentationNet {
    /// The occupancy grid and output stride, for the networks that read voxels.
    pub fn voxel_input(&self, grid: Option<&VoxelGrid>) -> Option<(VoxelGrid, usize)> {
        let stride = match self {
            SegmentationNet::Fcn(fcn) => fcn.features.stride(),
            SegmentationNet::FcnPccn(net) => net.fcn.stride(),
            SegmentationNet::Indoor(_) | SegmentationNet::Driving(_) | SegmentationNet::PointNet(_) => return None,
        };
        grid.map(|g| (*g, stride))
    }

    /// A batch of `clouds` on `device` with what this network reads (voxels included).
    pub fn batch(
        &self,
        clouds: &[(&SegmentationCloud, &Neighborhood)],
        classes: usize,
        grid: Option<&VoxelGrid>,
        device: &Device,
    ) -> SegmentationBatch {
        let batch = SegmentationBatch::new(clouds, classes, device);
        match self.voxel_input(grid) {
            Some((grid, stride)) => batch.with_voxels(&clouds.iter().map(|(c, _)| *c).collect::<Vec<_>>(), &grid, stride, device),
            None => batch,
        }
    }

    /// [`SegmentationNet::batch`] of one cloud, its neighbourhood moved into the batch
    /// ([`SegmentationBatch::single`]).
    pub fn batch_single(
        &self,
        cloud: &SegmentationCloud,
        neighborhood: Neighborhood,
        classes: usize,
        grid: Option<&VoxelGrid>,
        device: &Device,
    ) -> SegmentationBatch {
        let batch = SegmentationBatch::single(cloud, neighborhood, classes, device);
        match self.voxel_input(grid) {
            Some((grid, stride)) => batch.with_voxels(&[cloud], &grid, stride, device),
            None => batch,
        }
    }

    /// The network for inference with every batch norm folded into the layer before it (a
    /// continuous, 3D or pointwise linear layer): the same outputs as the network with its norms
    /// in evaluation mode, without the norms' work. Not for training: the norms are gone.
    pub fn fold_batch_norm(&self) -> SegmentationNet {
        match self {
            SegmentationNet::Indoor(net) => SegmentationNet::Indoor(net.fold_batch_norm()),
            SegmentationNet::Driving(net) => SegmentationNet::Driving(net.fold_batch_norm()),
            SegmentationNet::Fcn(net) => SegmentationNet::Fcn(net.fold_batch_norm()),
            SegmentationNet::FcnPccn(net) => SegmentationNet::FcnPccn(net.fold_batch_norm()),
            SegmentationNet::PointNet(net) => SegmentationNet::PointNet(net.fold_batch_norm()),
        }
    }

    /// Floating-point operations of one forward pass over `points` points with `neighbors`
    /// slots each, for the networks of continuous convolutions alone (`None` for the voxel
    /// and PointNet networks, whose counts are not written).
    pub fn flops(&self, points: usize, neighbors: usize, fused: bool) -> Option<u64> {
        match self {
            SegmentationNet::Indoor(net) => Some(net.flops(points, neighbors, fused)),
            SegmentationNet::Driving(net) => Some(net.flops(points, neighbors, fused)),
            SegmentationNet::Fcn(_) | SegmentationNet::FcnPccn(_) | SegmentationNet::PointNet(_) => None,
        }
    }

    /// Per-point logits `[n, classes]` for a batch made by [`SegmentationNet::batch`], and the
    /// network's own regulariser to add to the loss (PointNet's feature transform; `None` for
    /// the others).
    pub fn forward_with_penalty(&self, batch: &SegmentationBatch) -> (Tensor<2>, Option<Tensor<1>>) {
        match self {
            SegmentationNet::PointNet(net) => net.forward_with_penalty(batch.features.clone(), &batch.offsets),
            SegmentationNet::Indoor(_) | SegmentationNet::Driving(_) | SegmentationNet::Fcn(_) | SegmentationNet::FcnPccn(_) => {
                (self.forward(batch), None)
            }
        }
    }

    /// The logits of [`SegmentationNet::forward`] for inference, in less memory where the
    /// network allows it ([`IndoorPccn::infer`]); the same as `forward` for the others.
    pub fn infer(&self, batch: &SegmentationBatch) -> Tensor<2> {
        match self {
            SegmentationNet::Indoor(net) => net.infer(batch.features.clone(), batch.positions.clone(), &batch.neighbors, &batch.offsets),
            _ => self.forward(batch),
        }
    }

    /// Per-point logits `[n, classes]` for a batch made by [`SegmentationNet::batch`].
    pub fn forward(&self, batch: &SegmentationBatch) -> Tensor<2> {
        let voxels = || batch.voxels.as_ref().expect("a voxel network's batch carries voxels (SegmentationNet::batch)");
        match self {
            SegmentationNet::Indoor(net) => net.forward(batch.features.clone(), batch.positions.clone(), &batch.neighbors, &batch.offsets),
            SegmentationNet::Driving(net) => net.forward(batch.features.clone(), batch.positions.clone(), &batch.neighbors),
            SegmentationNet::Fcn(net) => net.forward(voxels().occupancy.clone(), &voxels().sampler),
            SegmentationNet::FcnPccn(net) => net.forward(
                voxels().occupancy.clone(),
                &voxels().sampler,
                batch.features.clone(),
                batch.positions.clone(),
                &batch.neighbors,
            ),
            SegmentationNet::PointNet(net) => net.forward(batch.features.clone(), &batch.offsets),
        }
    }
}
