//! The dumped networks' inputs, drawn from a seed: clouds in 2 m cubes side by side with the
//! datasets' features, labels and the loss's weights; for flow, frame pairs whose second frame
//! is the first moved by a smooth motion and jittered, in a small voxel grid.

use std::path::Path;

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use serde_json::{Value, json};

use super::{DumpModel, NetworkDump};
use crate::data::{FlowBatch, FlowSample};
use crate::error::Result;
use crate::geometry::{CloudBatch, NeighborWindow, Neighborhood, VoxelGrid, search_neighbors};
use crate::io::{write_npy_f32, write_npy_i64};
use crate::nn::NeighborTensors;
use crate::rng::SplitMix64;
use crate::train::{cross_entropy, multi_layer_squared_error};

/// A point network's inputs.
pub(super) struct PointInputs {
    pub model: DumpModel,
    /// `[n, 3]`.
    pub positions: Vec<f32>,
    /// `[n, f]`: the positions, then colours in 0..1 (indoor) or an intensity (driving).
    pub features: Vec<f32>,
    /// Where each cloud starts (`clouds + 1` entries).
    pub offsets: Vec<usize>,
    /// KNN within each cloud.
    pub neighborhood: Neighborhood,
    /// Per point (segmentation) or per cloud (classification).
    pub labels: Vec<i64>,
    /// Per point: whether its label counts (segmentation only; 10% do not).
    pub labelled: Vec<bool>,
    /// Per class (segmentation only).
    pub class_weights: Vec<f32>,
}

impl PointInputs {
    pub fn in_features(&self) -> usize {
        match self.model {
            DumpModel::Indoor => 6,
            DumpModel::Driving => 4,
            DumpModel::Modelnet | DumpModel::Flow => 3,
        }
    }

    fn classes(&self) -> usize {
        match self.model {
            DumpModel::Indoor => 13,
            DumpModel::Driving => 7,
            DumpModel::Modelnet | DumpModel::Flow => 40,
        }
    }

    fn segmentation(&self) -> bool {
        !self.class_weights.is_empty()
    }

    /// The trainer's loss: class-weighted cross entropy over the labelled points
    /// (`sum_i w[y_i] * -log p_i(y_i) / sum_i w[y_i]`) or the mean cross entropy over the clouds.
    pub fn loss(&self, logits: Tensor<2>, device: &Device) -> Tensor<1> {
        let labels = Tensor::<1, Int>::from_data(TensorData::new(self.labels.clone(), [self.labels.len()]), device);
        if !self.segmentation() {
            return cross_entropy(logits, labels, None, None);
        }
        let weights = Tensor::<1>::from_data(TensorData::new(self.class_weights.clone(), [self.class_weights.len()]), device);
        let labelled = Tensor::<1, Bool>::from_data(TensorData::new(self.labelled.clone(), [self.labelled.len()]), device);
        cross_entropy(logits, labels, Some(weights), Some(labelled))
    }
}

pub(super) fn draw_point_inputs(opts: &NetworkDump) -> Result<PointInputs> {
    let mut rng = SplitMix64::new(opts.seed);
    let n = opts.clouds * opts.points;
    let mut positions = rng.uniform_vec(n * 3, 0.0, 2.0);
    for (i, p) in positions.chunks_exact_mut(3).enumerate() {
        p[0] += 3.0 * (i / opts.points) as f32;
    }
    let mut inputs = PointInputs {
        model: opts.model,
        positions,
        features: Vec::new(),
        offsets: (0..=opts.clouds).map(|c| c * opts.points).collect(),
        neighborhood: Neighborhood { indices: vec![], valid: vec![], queries: 0, k: 1 },
        labels: Vec::new(),
        labelled: Vec::new(),
        class_weights: Vec::new(),
    };
    let extra = inputs.in_features() - 3;
    let values = rng.uniform_vec(n * extra, 0.0, 1.0);
    inputs.features =
        (0..n).flat_map(|i| inputs.positions[i * 3..i * 3 + 3].iter().chain(&values[i * extra..(i + 1) * extra]).copied()).collect();
    let batch = CloudBatch { coords: inputs.positions.clone(), dim: 3, offsets: inputs.offsets.clone() };
    inputs.neighborhood = search_neighbors(&batch, &batch, NeighborWindow::Knn { k: opts.neighbors })?;
    let classes = inputs.classes();
    if opts.model == DumpModel::Modelnet {
        inputs.labels = (0..opts.clouds).map(|_| rng.below(classes) as i64).collect();
    } else {
        inputs.labels = (0..n).map(|_| rng.below(classes) as i64).collect();
        inputs.labelled = (0..n).map(|_| rng.uniform_in(0.0, 1.0) > 0.1).collect();
        inputs.class_weights = rng.uniform_vec(classes, 0.5, 2.0);
    }
    Ok(inputs)
}

/// A flow network's inputs.
pub(super) struct FlowInputs {
    pub pairs: Vec<FlowSample>,
    pub grid: VoxelGrid,
    /// The network's output stride (the sampler reads its coarser volume).
    pub stride: usize,
}

impl FlowInputs {
    /// The pairs as one batch on `device`, as the trainer builds it.
    pub fn batch(&self, device: &Device) -> FlowBatch {
        let pairs: Vec<&FlowSample> = self.pairs.iter().collect();
        FlowBatch::new(&pairs, &self.grid, self.stride, device)
    }

    /// The trainer's loss: the squared error of every layer's flow summed, over the points.
    pub fn loss(&self, flows: Vec<Tensor<2>>, truth: Tensor<2>) -> Tensor<1> {
        let [n, _] = truth.dims();
        multi_layer_squared_error(flows, truth).div_scalar(n as f32)
    }
}

/// Pairs in a 4 x 4 x 2 m box of 0.25 m voxels: the first frame uniform, the second the first
/// turned by a few degrees about the box's vertical axis, moved, and jittered by 1 cm.
pub(super) fn draw_flow_inputs(opts: &NetworkDump, stride: usize) -> Result<FlowInputs> {
    let grid = VoxelGrid { min: [0.0; 3], max: [4.0, 4.0, 2.0], voxel: 0.25 };
    let mut rng = SplitMix64::new(opts.seed);
    let window = NeighborWindow::Knn { k: opts.neighbors };
    let mut pairs = Vec::new();
    for p in 0..opts.clouds {
        let source: Vec<f32> =
            (0..opts.points).flat_map(|_| [rng.uniform_in(0.5, 3.5), rng.uniform_in(0.5, 3.5), rng.uniform_in(0.2, 1.8)]).collect();
        let (angle, shift) = (rng.uniform_in(-0.08, 0.08), [rng.uniform_in(-0.3, 0.3), rng.uniform_in(-0.3, 0.3), 0.0]);
        let (sin, cos) = angle.sin_cos();
        let mut flow = Vec::with_capacity(source.len());
        for q in source.chunks_exact(3) {
            let (x, y) = (q[0] - 2.0, q[1] - 2.0);
            flow.extend([cos * x - sin * y + 2.0 + shift[0] - q[0], sin * x + cos * y + 2.0 + shift[1] - q[1], 0.0]);
        }
        let target: Vec<f32> = source.iter().zip(&flow).map(|(s, f)| s + f + rng.uniform_in(-0.01, 0.01)).collect();
        let own = CloudBatch::single(source.clone(), 3);
        let other = CloudBatch::single(target.clone(), 3);
        let source_neighbors = search_neighbors(&own, &own, window)?;
        let cross_neighbors = search_neighbors(&other, &own, window)?;
        let full_frames = [source.clone(), target.clone()];
        pairs.push(FlowSample { name: format!("pair-{p}"), source, target, flow, source_neighbors, cross_neighbors, full_frames });
    }
    Ok(FlowInputs { pairs, grid, stride })
}

/// The inputs of either kind, as the manifest names them.
pub(super) enum DumpInputs<'a> {
    Points(&'a PointInputs),
    Flow(&'a FlowInputs),
}

/// Writes a neighbour table and its mask; returns its manifest entry.
fn write_table(dir: &Path, name: &str, table: &NeighborTensors, support: &str, queries: &str, k: usize) -> Result<Value> {
    let [m, slots] = table.dims();
    let indices: Vec<i64> = table.indices.clone().into_data().convert::<i64>().try_to_vec::<i64>().expect("int data");
    let mask = match &table.mask {
        Some(mask) => super::to_vec(mask.clone()),
        None => vec![1.0; m * slots],
    };
    write_npy_i64(&dir.join(format!("neighbors.{name}.npy")), &[m, slots], &indices)?;
    write_npy_f32(&dir.join(format!("mask.{name}.npy")), &[m, slots], &mask)?;
    Ok(json!({
        "indices": format!("neighbors.{name}.npy"), "mask": format!("mask.{name}.npy"), "shape": [m, slots],
        "window": { "knn": k }, "support": support, "queries": queries,
        "note": "global row indices into the support value; no row reaches into another cloud or pair",
    }))
}

fn input_entry(file: &str, shape: &[usize], what: &str) -> Value {
    json!({ "file": file, "shape": shape, "what": what })
}

impl DumpInputs<'_> {
    /// Writes the inputs; returns the manifest's `inputs`, `neighbors` and `loss` sections.
    pub fn write(&self, dir: &Path) -> Result<(Value, Value, Value)> {
        let device = Device::flex();
        match self {
            DumpInputs::Points(inputs) => {
                let (n, f) = (inputs.offsets[inputs.offsets.len() - 1], inputs.in_features());
                write_npy_f32(&dir.join("features.npy"), &[n, f], &inputs.features)?;
                write_npy_f32(&dir.join("positions.npy"), &[n, 3], &inputs.positions)?;
                write_npy_i64(&dir.join("labels.npy"), &[inputs.labels.len()], &inputs.labels)?;
                let columns = match inputs.model {
                    DumpModel::Indoor => "x, y, z, red, green, blue",
                    DumpModel::Driving => "x, y, z, intensity",
                    DumpModel::Modelnet | DumpModel::Flow => "x, y, z",
                };
                let values = json!({
                    "features": input_entry("features.npy", &[n, f], columns),
                    "positions": input_entry("positions.npy", &[n, 3], "x, y, z"),
                    "cloud_offsets": inputs.offsets,
                });
                let table = NeighborTensors::new(&inputs.neighborhood, &device);
                let neighbors =
                    json!({ "knn.points": write_table(dir, "points", &table, "positions", "positions", inputs.neighborhood.k)? });
                let loss = if inputs.segmentation() {
                    let labelled: Vec<f32> = inputs.labelled.iter().map(|&l| if l { 1.0 } else { 0.0 }).collect();
                    write_npy_f32(&dir.join("labelled.npy"), &[n], &labelled)?;
                    write_npy_f32(&dir.join("class_weights.npy"), &[inputs.class_weights.len()], &inputs.class_weights)?;
                    json!({
                        "kind": "class-weighted cross entropy over the labelled points",
                        "formula": "sum_i labelled_i * class_weights[y_i] * -log_softmax(logits_i)[y_i] / sum_i labelled_i * class_weights[y_i]",
                        "output": "the graph's one output", "labels": "labels.npy", "labelled": "labelled.npy", "class_weights": "class_weights.npy",
                    })
                } else {
                    json!({
                        "kind": "mean cross entropy over the clouds",
                        "formula": "mean_c -log_softmax(logits_c)[y_c]",
                        "output": "the graph's one output", "labels": "labels.npy",
                    })
                };
                Ok((values, neighbors, loss))
            }
            DumpInputs::Flow(inputs) => {
                let batch = inputs.batch(&device);
                let [n, _] = batch.source.dims();
                let [m, _] = batch.target.dims();
                let dims = batch.voxels.occupancy.dims();
                let volume_len = dims.iter().product::<usize>();
                let volume = super::to_vec(batch.voxels.occupancy.clone().reshape([1, volume_len]));
                write_npy_f32(&dir.join("volume.npy"), &dims, &volume)?;
                let sampler_indices: Vec<i64> =
                    batch.voxels.sampler.indices.clone().into_data().convert::<i64>().try_to_vec::<i64>().expect("int data");
                write_npy_i64(&dir.join("sampler.indices.npy"), &[n, 8], &sampler_indices)?;
                write_npy_f32(&dir.join("sampler.weights.npy"), &[n, 8], &super::to_vec(batch.voxels.sampler.weights.clone()))?;
                write_npy_f32(&dir.join("source.npy"), &[n, 3], &super::to_vec(batch.source.clone()))?;
                write_npy_f32(&dir.join("target.npy"), &[m, 3], &super::to_vec(batch.target.clone()))?;
                write_npy_f32(&dir.join("flow_truth.npy"), &[n, 3], &super::to_vec(batch.flow.clone()))?;
                let k = inputs.pairs[0].source_neighbors.k;
                let values = json!({
                    "volume": input_entry("volume.npy", &dims, "[pairs, 2, X, Y, Z]: occupancy (1 in a voxel holding a point) of each pair's first and second frame"),
                    "sampler.indices": input_entry("sampler.indices.npy", &[n, 8], "per first-frame point, the rows of its 8 corner voxels in the network's output volume (see sample_points)"),
                    "sampler.weights": input_entry("sampler.weights.npy", &[n, 8], "their trilinear weights"),
                    "source": input_entry("source.npy", &[n, 3], "first-frame points, the pairs one after the other"),
                    "target": input_entry("target.npy", &[m, 3], "second-frame points"),
                    "cloud_offsets": batch.offsets,
                    "grid": { "min": inputs.grid.min, "max": inputs.grid.max, "voxel": inputs.grid.voxel },
                });
                let neighbors = json!({
                    "knn.source": write_table(dir, "source", &batch.source_neighbors, "source", "source", k)?,
                    "knn.cross": write_table(dir, "cross", &batch.cross_neighbors, "target", "source", k)?,
                });
                let loss = json!({
                    "kind": "every layer's squared flow error, summed, over the first-frame points",
                    "formula": "sum_l sum_i |outputs_l[i] - flow_truth[i]|^2 / n",
                    "output": "every graph output", "truth": "flow_truth.npy",
                });
                Ok((values, neighbors, loss))
            }
        }
    }
}
