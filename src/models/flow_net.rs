//! The paper's lidar flow networks over two consecutive frames. The 3D-FCN baseline reads both
//! frames' occupancy (one channel each) and regresses 3 flow values per voxel, read out at the
//! first frame's points ("the same architecture and volumetric representation" as the driving
//! 3D-FCN). The 3D-FCN + PCCN adds a polishing network of residual continuous convolutions
//! without ReLU (7 in the paper) on the first frame's points, fed the 3D-FCN's features and flow
//! carried to the points; every layer predicts the flow and is supervised, and the 3D-FCN part
//! starts from a trained 3D-FCN. Ours, where the paper is silent: each layer's flow is the
//! 3D-FCN's plus that layer's correction (read-outs start at zero), so polishing starts from
//! the 3D-FCN's answer. Optional, ours: a continuous convolution from the second
//! frame's points onto the first frame's (the paper's polishing network sees only the first).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use super::voxel_fcn::{VoxelFcn, VoxelFcnConfig, VoxelFcnSpec};
use crate::config::{ConfigCheck, ConfigError};
use crate::nn::{ContinuousConv, ContinuousConvConfig, NeighborTensors, PointSampler, ResidualBlock, ResidualBlockConfig, linear_rows};

/// `FlowFcn(fcn: (...))` in an experiment file: the paper's 3D-FCN flow baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowFcnSpec {
    /// The 3D-FCN over the two frames' occupancy.
    pub fcn: VoxelFcnSpec,
}

impl FlowFcnSpec {
    /// Checks the values (errors locate the field under `model`).
    pub fn check(&self, check: &ConfigCheck) -> Result<(), ConfigError> {
        self.fcn.check(check, &["model", "fcn"])
    }

    /// The network's config: the 3D-FCN alone, no polishing layer.
    pub fn config(&self) -> FlowNetConfig {
        FlowNetConfig::new(self.fcn.config(2, 3)).with_layers(0)
    }
}

/// `FlowNet(fcn: (...), layers: 7, hidden: 32, kernel_hidden: [32], init_from: "...")` in an
/// experiment file: the paper's 3D-FCN + PCCN for lidar flow.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowNetSpec {
    /// The 3D-FCN over the two frames' occupancy (the same settings as the `FlowFcn` run that
    /// `init_from` names).
    pub fcn: VoxelFcnSpec,
    /// Polishing layers (7 in the paper).
    pub layers: usize,
    /// Features of every continuous convolution layer.
    pub hidden: usize,
    /// Hidden widths of each layer's kernel MLP.
    pub kernel_hidden: Vec<usize>,
    /// Batch norm in the polishing layers (default on: the paper removes only the ReLU). Off
    /// helps batches of very few pairs, where it subtracts each pair's mean motion in training
    /// but not in evaluation.
    #[serde(default = "yes")]
    pub batch_norm: bool,
    /// Ours, off by default: a continuous convolution from the second frame's points onto the
    /// first frame's, feeding the polishing network.
    #[serde(default)]
    pub cross_frame: bool,
    /// Ours, on by default: the polishing layers read the 3D-FCN's flow too and each layer's
    /// flow is the 3D-FCN's plus a correction (the 3D-FCN's flow is supervised as well). Off:
    /// the polishing layers read only the 3D-FCN's features and predict the flow afresh, and
    /// only they are supervised.
    #[serde(default = "yes")]
    pub refine_fcn_flow: bool,
    /// A trained `FlowFcn` (run folder or checkpoint) whose weights start the 3D-FCN part, as in
    /// the paper; `None` starts from random weights.
    #[serde(default)]
    pub init_from: Option<PathBuf>,
}

fn yes() -> bool {
    true
}

impl FlowNetSpec {
    /// Checks the values (errors locate the field under `model`).
    pub fn check(&self, check: &ConfigCheck) -> Result<(), ConfigError> {
        check.require(self.layers >= 1, &["model", "layers"], || "must be at least 1 (the 3D-FCN alone is FlowFcn)".to_string())?;
        check.positive(&["model", "layers"], self.layers)?;
        check.positive(&["model", "hidden"], self.hidden)?;
        check.widths(&["model", "kernel_hidden"], &self.kernel_hidden)?;
        self.fcn.check(check, &["model", "fcn"])
    }

    /// The network's config: two occupancy channels (one per frame), 3 outputs per point.
    pub fn config(&self) -> FlowNetConfig {
        FlowNetConfig::new(self.fcn.config(2, 3))
            .with_layers(self.layers)
            .with_hidden(self.hidden)
            .with_kernel_hidden(self.kernel_hidden.clone())
            .with_batch_norm(self.batch_norm)
            .with_cross_frame(self.cross_frame)
            .with_refine_fcn_flow(self.refine_fcn_flow)
    }
}

/// Configuration of a [`FlowNet`].
#[derive(Config, Debug)]
pub struct FlowNetConfig {
    /// The 3D-FCN over the two frames (its backbone's `in_channels` is 2, `outputs` 3).
    pub fcn: VoxelFcnConfig,
    /// Residual continuous convolution layers of the polishing network (7 in the paper; 0: the
    /// 3D-FCN alone).
    #[config(default = 7)]
    pub layers: usize,
    /// Features of every continuous convolution layer.
    #[config(default = 32)]
    pub hidden: usize,
    /// Hidden widths of each kernel MLP.
    #[config(default = "vec![32]")]
    pub kernel_hidden: Vec<usize>,
    /// Batch norm in the polishing layers.
    #[config(default = true)]
    pub batch_norm: bool,
    /// A continuous convolution from the second frame's points onto the first's.
    #[config(default = false)]
    pub cross_frame: bool,
    /// Polishing layers correct the 3D-FCN's flow (which is supervised too) rather than predict
    /// the flow afresh.
    #[config(default = true)]
    pub refine_fcn_flow: bool,
}

/// Flow of every point of the first frame.
#[derive(Module, Debug)]
pub struct FlowNet {
    /// The 3D-FCN over both frames: a flow per voxel, read out at the points.
    pub fcn: VoxelFcn,
    /// Second-frame points onto first-frame points, `1 -> hidden` (when `cross_frame`).
    pub cross: Option<ContinuousConv>,
    /// The polishing network: residual, no ReLU.
    pub blocks: Vec<ResidualBlock>,
    /// One read-out `[hidden, 3]` per block: its correction to the 3D-FCN's flow, or its flow.
    pub heads: Vec<Linear>,
    /// Whether the polishing layers correct the 3D-FCN's flow.
    pub refine_fcn_flow: bool,
}

impl FlowNetConfig {
    /// Builds the network with a fresh 3D-FCN.
    pub fn init(&self, device: &Device) -> FlowNet {
        self.init_with(self.fcn.init(device), device)
    }

    /// Builds the network around `fcn` (a trained 3D-FCN of the same settings).
    pub fn init_with(&self, fcn: VoxelFcn, device: &Device) -> FlowNet {
        assert_eq!(self.fcn.outputs, 3, "the 3D-FCN of a flow network predicts 3 values");
        let conv = |from: usize| ContinuousConvConfig::new(from, self.hidden).with_kernel_hidden(self.kernel_hidden.clone());
        let cross = (self.cross_frame && self.layers > 0)
            .then(|| ContinuousConvConfig::new(1, self.hidden).with_kernel_hidden(self.kernel_hidden.clone()).init(device));
        let refine = self.refine_fcn_flow || self.layers == 0;
        let input = self.fcn.hidden + if refine { 3 } else { 0 } + if cross.is_some() { self.hidden } else { 0 };
        let blocks = (0..self.layers)
            .map(|i| {
                ResidualBlockConfig::new(conv(if i == 0 { input } else { self.hidden }))
                    .with_relu(false)
                    .with_batch_norm(self.batch_norm)
                    .init(device)
            })
            .collect();
        // Zero corrections: before training every layer answers the 3D-FCN's flow.
        let head = |_| match refine {
            true => LinearConfig::new(self.hidden, 3).with_initializer(Initializer::Zeros).init(device),
            false => LinearConfig::new(self.hidden, 3).init(device),
        };
        let heads = (0..self.layers).map(head).collect();
        FlowNet { fcn, cross, blocks, heads, refine_fcn_flow: refine }
    }
}

impl FlowNet {
    /// How many times coarser than the input grid the 3D-FCN's output volume is.
    pub fn stride(&self) -> usize {
        self.fcn.features.stride()
    }

    /// [`FlowNet::forward`] on a batch of pairs.
    pub fn forward_batch(&self, batch: &crate::data::FlowBatch) -> Vec<Tensor<2>> {
        self.forward(
            batch.voxels.occupancy.clone(),
            &batch.voxels.sampler,
            batch.source.clone(),
            batch.target.clone(),
            &batch.source_neighbors,
            &batch.cross_neighbors,
        )
    }

    /// The flow predicted by the 3D-FCN and then after every polishing layer; the last is the
    /// network's answer.
    ///
    /// # Shapes
    /// - volume: `[pairs, 2, X, Y, Z]`; sampler: the `n` first-frame points in the coarse volume
    /// - source: `[n, 3]` first-frame points; target: `[m, 3]` second-frame points
    /// - source_neighbors: `[n, k]` among the first frame; cross_neighbors: `[n, k]` into the second
    /// - output: `1 + layers` tensors `[n, 3]` (`layers` without `refine_fcn_flow`)
    pub fn forward(
        &self,
        volume: Tensor<5>,
        sampler: &PointSampler,
        source: Tensor<2>,
        target: Tensor<2>,
        source_neighbors: &NeighborTensors,
        cross_neighbors: &NeighborTensors,
    ) -> Vec<Tensor<2>> {
        let features = self.fcn.features.forward(volume);
        if !self.refine_fcn_flow {
            return self.polish(vec![sampler.sample(features)], None, source, target, source_neighbors, cross_neighbors);
        }
        let fcn_flow = sampler.sample(self.fcn.classifier.forward(features.clone()));
        if self.blocks.is_empty() {
            return vec![fcn_flow];
        }
        self.polish(vec![sampler.sample(features), fcn_flow.clone()], Some(fcn_flow), source, target, source_neighbors, cross_neighbors)
    }

    /// The polishing layers over the point features `parts` (concatenated, the cross-frame
    /// features added), each layer's flow its read-out plus `base` when given; `base` first.
    fn polish(
        &self,
        mut parts: Vec<Tensor<2>>,
        base: Option<Tensor<2>>,
        source: Tensor<2>,
        target: Tensor<2>,
        source_neighbors: &NeighborTensors,
        cross_neighbors: &NeighborTensors,
    ) -> Vec<Tensor<2>> {
        if let Some(cross) = &self.cross {
            let [m, _] = target.dims();
            parts.push(cross.forward_fused(Tensor::ones([m, 1], &target.device()), target, source.clone(), cross_neighbors));
        }
        let mut h = Tensor::cat(parts, 1);
        let mut flows: Vec<Tensor<2>> = base.iter().cloned().collect();
        for (block, head) in self.blocks.iter().zip(&self.heads) {
            h = block.forward(h, source.clone(), source_neighbors);
            let read_out = linear_rows(h.clone(), head.weight.val(), head.bias.as_ref().map(|b| b.val()));
            flows.push(match &base {
                Some(base) => base.clone() + read_out,
                None => read_out,
            });
        }
        flows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{CloudBatch, NeighborWindow, VoxelGrid, search_neighbors};
    use crate::models::BackboneSpec;

    const GRID: VoxelGrid = VoxelGrid { min: [0.0; 3], max: [4.0, 4.0, 2.0], voxel: 0.5 };

    fn spec(layers: usize, cross_frame: bool) -> FlowNetConfig {
        let fcn = VoxelFcnSpec {
            grid: GRID,
            backbone: BackboneSpec {
                stem_channels: 4,
                stem_stride: 1,
                stem_kernel: 3,
                stem_pool: false,
                blocks: vec![1],
                widths: vec![4],
                strides: vec![1],
                bottleneck: false,
            },
            hidden: 8,
        };
        if layers == 0 {
            return FlowFcnSpec { fcn }.config();
        }
        FlowNetSpec {
            fcn,
            layers,
            hidden: 8,
            kernel_hidden: vec![8],
            batch_norm: true,
            cross_frame,
            refine_fcn_flow: layers != 3,
            init_from: None,
        }
        .config()
    }

    #[test]
    fn the_fcn_alone_gives_one_flow_and_each_polishing_layer_one_more() {
        let device = crate::DeviceChoice::FLEX.device();
        let source: Vec<f32> = (0..12).flat_map(|i| [0.3 * i as f32, 0.2 * (i % 5) as f32, 0.1 * (i % 3) as f32]).collect();
        let target: Vec<f32> = source.iter().map(|v| v + 0.05).collect();
        let sample = crate::data::FlowSample {
            name: "p".into(),
            flow: vec![0.05; source.len()],
            source_neighbors: search_neighbors(
                &CloudBatch::single(source.clone(), 3),
                &CloudBatch::single(source.clone(), 3),
                NeighborWindow::Knn { k: 4 },
            )
            .unwrap(),
            cross_neighbors: search_neighbors(
                &CloudBatch::single(target.clone(), 3),
                &CloudBatch::single(source.clone(), 3),
                NeighborWindow::Knn { k: 4 },
            )
            .unwrap(),
            full_frames: [source.clone(), target.clone()],
            source,
            target,
        };
        for (layers, cross) in [(0, false), (2, false), (2, true), (3, true)] {
            let config = spec(layers, cross);
            let net = config.init(&device);
            assert_eq!(net.cross.is_some(), cross && layers > 0);
            let batch = crate::data::FlowBatch::new(&[&sample], &GRID, net.stride(), &device);
            let flows = net.forward_batch(&batch);
            // 3 layers: no refining, so no 3D-FCN flow in the list.
            assert_eq!(flows.len(), if layers == 3 { 3 } else { 1 + layers });
            assert!(flows.iter().all(|f| f.dims() == [12, 3]));
        }
    }
}
