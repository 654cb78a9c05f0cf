//! `pccn-bench network --dump DIR --model NAME`: one whole network, as it evaluates and as it
//! trains, written so that a reader in another framework can rebuild it from the manifest
//! (`network.json`) alone: the inputs, the neighbour tables, the ops in order over named values
//! ([`graph`]), every parameter and running statistic by name, and for each mode the outputs,
//! the loss the trainer uses and (training) every parameter's gradient. The layers run the fused
//! convolution, as training and `pccn-eval` do.
//!
//! Modes, in the order they run: `eval` (batch norm with the running statistics, no autodiff,
//! as `pccn-eval`), `folded` (each batch norm folded into its convolution, as inference runs;
//! its own graph and parameters), `train` (batch statistics, autodiff; that forward also updates
//! the running statistics, written as `train/state.*`).

mod describe;
mod graph;
mod inputs;

use std::path::{Path, PathBuf};

use burn::module::{Module, Param, RunningState};
use burn::nn::BatchNorm;
use burn::tensor::{Device, Tensor, TensorData};
use serde_json::{Value, json};

use self::graph::{Graph, op_semantics};
use self::inputs::{DumpInputs, PointInputs, draw_flow_inputs, draw_point_inputs};
use super::kernel_choice::run_with_kernel;
use super::to_vec;
use crate::device::DeviceChoice;
use crate::error::{PccnError, Result};
use crate::io::{write_atomically, write_npy_f32};
use crate::models::{DrivingPccnConfig, FlowNet, FlowNetConfig, IndoorPccnConfig, ShapeClassifierConfig, VoxelFcnConfig};
use crate::nn::{HostKernel, NeighborTensors, ResNet3d, ResNet3dConfig, ResidualBlock, linear_rows};
use crate::rng::SplitMix64;

/// Which of the paper's networks to dump.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum DumpModel {
    /// `IndoorPccn` (S3DIS): residual blocks, the cloud's max joined to every point, a linear head.
    Indoor,
    /// `DrivingPccn`: residual blocks (a projected skip on the first), a linear head.
    Driving,
    /// `ShapeClassifier` (ModelNet40): blocks without skips, the max per cloud, two linear layers.
    Modelnet,
    /// `FlowNet` (lidar flow): a 3D-FCN over both frames' occupancy, read out at the first
    /// frame's points, a cross-frame convolution, PCCN blocks each refining the flow.
    Flow,
}

impl DumpModel {
    fn name(self) -> &'static str {
        match self {
            DumpModel::Indoor => "indoor",
            DumpModel::Driving => "driving",
            DumpModel::Modelnet => "modelnet",
            DumpModel::Flow => "flow",
        }
    }
}

/// Options of one network dump.
#[derive(Clone, Debug)]
pub struct NetworkDump {
    /// The network.
    pub model: DumpModel,
    /// The folder written (created; files in it are replaced).
    pub dir: PathBuf,
    /// Clouds (flow: frame pairs) in the batch.
    pub clouds: usize,
    /// Points per cloud (flow: per frame).
    pub points: usize,
    /// K nearest neighbours per point.
    pub neighbors: usize,
    /// Continuous convolution layers.
    pub layers: usize,
    /// Features of the hidden layers (the indoor network's last layer and the classifier's last
    /// have twice as many).
    pub width: usize,
    /// Hidden units of every kernel MLP.
    pub kernel_hidden: usize,
    /// Seed of the clouds, labels, weights and statistics.
    pub seed: u64,
    /// Where to run.
    pub device: DeviceChoice,
    /// The host kernel of the fused path.
    pub kernel: HostKernel,
}

/// The point networks: continuous convolution blocks on one point set and a head.
#[derive(Module, Debug)]
struct PointNet {
    blocks: Vec<ResidualBlock>,
    /// The head's linear layers, in order.
    head: Vec<burn::nn::Linear>,
}

/// What follows a point network's blocks.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Head {
    /// Each cloud's max over its points joined to every point, then a linear layer.
    GlobalConcatLinear,
    /// A linear layer per point.
    Linear,
    /// Each cloud's max over its points, linear, ReLU, linear: one row per cloud.
    PoolLinearReluLinear,
}

impl PointNet {
    /// Logits `[n, classes]` or `[clouds, classes]`, as the models' own forward computes them.
    fn forward(&self, head: Head, features: Tensor<2>, positions: Tensor<2>, neighbors: &NeighborTensors, offsets: &[usize]) -> Tensor<2> {
        let h = self.blocks.iter().fold(features, |h, block| block.forward(h, positions.clone(), neighbors));
        let linear = |x: Tensor<2>, layer: &burn::nn::Linear| linear_rows(x, layer.weight.val(), layer.bias.as_ref().map(|b| b.val()));
        match head {
            Head::GlobalConcatLinear => {
                let global = crate::nn::global_max_pool(h.clone(), offsets);
                linear(crate::nn::concat_global_feature(h, global, offsets), &self.head[0])
            }
            Head::Linear => linear(h, &self.head[0]),
            Head::PoolLinearReluLinear => {
                let pooled = crate::nn::global_max_pool(h, offsets);
                linear(burn::tensor::activation::relu(linear(pooled, &self.head[0])), &self.head[1])
            }
        }
    }

    fn fold_batch_norm(&self) -> PointNet {
        PointNet { blocks: self.blocks.iter().map(ResidualBlock::fold_batch_norm).collect(), head: self.head.clone() }
    }

    /// The graph of [`forward`](Self::forward); its output is `logits`.
    fn describe<'g>(&self, head: Head, grads: Option<&'g burn::tensor::Gradients>) -> (Graph<'g>, Vec<String>) {
        let mut g = Graph::new(grads);
        let mut h = "features".to_string();
        for (i, block) in self.blocks.iter().enumerate() {
            h = describe::residual_block(&mut g, block, &format!("blocks.{i}"), &h, "positions", "knn.points");
        }
        let logits = match head {
            Head::GlobalConcatLinear => {
                let pooled = g.push("cloud_max", json!({ "op": "cloud_max", "input": h }));
                let spread = g.push("to_points", json!({ "op": "to_points", "input": pooled }));
                let joined = g.push("joined", json!({ "op": "concat", "inputs": [h, spread] }));
                describe::linear(&mut g, &self.head[0], "head.0", &joined)
            }
            Head::Linear => describe::linear(&mut g, &self.head[0], "head.0", &h),
            Head::PoolLinearReluLinear => {
                let pooled = g.push("cloud_max", json!({ "op": "cloud_max", "input": h }));
                let hidden = describe::linear(&mut g, &self.head[0], "head.0", &pooled);
                let hidden = describe::relu(&mut g, "head.0", &hidden);
                describe::linear(&mut g, &self.head[1], "head.1", &hidden)
            }
        };
        (g, vec![logits])
    }
}

/// Writes the dump of `opts` and returns a JSON line describing it.
///
/// # Errors
/// Sizes of zero, a kernel that cannot run (see `--kernel`), a failed search or write.
pub fn run_network_dump(opts: &NetworkDump) -> Result<Value> {
    if opts.clouds == 0 || opts.points == 0 || opts.neighbors == 0 || opts.layers == 0 || opts.width == 0 || opts.kernel_hidden == 0 {
        return Err(PccnError::Unsupported(
            "--clouds, --points, --neighbors, --layers, --width and --kernel-hidden must be at least 1".into(),
        ));
    }
    let mut widths = vec![(opts.width, opts.kernel_hidden, false)];
    if matches!(opts.model, DumpModel::Indoor | DumpModel::Modelnet) {
        widths.push((2 * opts.width, opts.kernel_hidden, false));
    }
    run_with_kernel(opts.kernel, opts.device, &widths, || match opts.model {
        DumpModel::Flow => dump_flow(opts),
        _ => dump_point_net(opts),
    })
}

/// A batch norm's scale, shift and running statistics drawn from `rng` (fresh ones are 1, 0,
/// 0 and 1, which would hide a mix-up between them).
fn randomise_norm(norm: &mut BatchNorm, rng: &mut SplitMix64, device: &Device) {
    let [c] = norm.gamma.dims();
    let vector = |rng: &mut SplitMix64, lo: f32, hi: f32| Tensor::<1>::from_data(TensorData::new(rng.uniform_vec(c, lo, hi), [c]), device);
    norm.gamma = Param::from_tensor(vector(rng, 0.5, 1.5));
    norm.beta = Param::from_tensor(vector(rng, -0.5, 0.5));
    norm.running_mean = RunningState::new(vector(rng, -0.5, 0.5));
    norm.running_var = RunningState::new(vector(rng, 0.5, 2.0));
}

/// Every output bias and batch norm of the blocks drawn from `rng`.
fn randomise_blocks(blocks: &mut [ResidualBlock], rng: &mut SplitMix64, device: &Device) {
    for block in blocks {
        if let Some(bias) = block.conv.bias.as_mut() {
            let [o] = bias.dims();
            *bias = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(o, -0.5, 0.5), [o]), device));
        }
        if let Some(norm) = block.norm.as_mut() {
            randomise_norm(norm, rng, device);
        }
    }
}

fn randomise_resnet(net: &mut ResNet3d, rng: &mut SplitMix64, device: &Device) {
    if let Some(norm) = net.stem_norm.as_mut() {
        randomise_norm(norm, rng, device);
    }
    for block in &mut net.blocks {
        for norm in block.norms.iter_mut().chain(block.shortcut_norm.as_mut()) {
            randomise_norm(norm, rng, device);
        }
    }
}

fn build_point_net(opts: &NetworkDump, in_features: usize, device: &Device) -> (PointNet, Head) {
    let (w, hidden) = (opts.width, vec![opts.kernel_hidden]);
    match opts.model {
        DumpModel::Indoor => {
            let net = IndoorPccnConfig::new(in_features, 13)
                .with_layers(opts.layers)
                .with_hidden(w)
                .with_last(2 * w)
                .with_kernel_hidden(hidden)
                .with_residual(true)
                .init(device);
            (PointNet { blocks: net.blocks, head: vec![net.head] }, Head::GlobalConcatLinear)
        }
        DumpModel::Driving => {
            let net =
                DrivingPccnConfig::new(in_features, 7).with_layers(opts.layers).with_hidden(w).with_kernel_hidden(hidden).init(device);
            (PointNet { blocks: net.blocks, head: vec![net.head] }, Head::Linear)
        }
        DumpModel::Modelnet | DumpModel::Flow => {
            let widths: Vec<usize> = (0..opts.layers).map(|i| if i + 1 == opts.layers { 2 * w } else { w }).collect();
            let net = ShapeClassifierConfig::new(in_features, 40)
                .with_widths(widths)
                .with_fc_hidden(2 * w)
                .with_kernel_hidden(hidden)
                .init(device);
            (PointNet { blocks: net.blocks, head: vec![net.fc1, net.fc2] }, Head::PoolLinearReluLinear)
        }
    }
}

/// What one mode computed: its outputs (logits, or each layer's flow) and its loss.
struct ModeResult {
    outputs: Vec<Tensor<2>>,
    loss: f32,
}

fn dump_point_net(opts: &NetworkDump) -> Result<Value> {
    let inputs = draw_point_inputs(opts)?;
    let train_device = opts.device.try_autodiff_device()?;
    train_device.seed(opts.seed);
    let (mut net, head) = build_point_net(opts, inputs.in_features(), &train_device);
    randomise_blocks(&mut net.blocks, &mut SplitMix64::new(opts.seed ^ 0xba7c4), &train_device);

    let run = |net: &PointNet, device: &Device| -> ModeResult {
        let (features, positions, neighbors) = inputs.upload(device);
        let logits = net.forward(head, features, positions, &neighbors, &inputs.offsets);
        let loss = inputs.loss(logits.clone(), device).into_scalar::<f32>();
        ModeResult { outputs: vec![logits], loss }
    };
    let valid = net.valid();
    let eval_device = valid.blocks[0].conv.kernel.layers[0].weight.val().device();
    let eval = run(&valid, &eval_device);
    let folded_net = valid.fold_batch_norm();
    let folded = run(&folded_net, &eval_device);
    let (before, _) = net.describe(head, None);

    let (features, positions, neighbors) = inputs.upload(&train_device);
    let logits = net.forward(head, features, positions, &neighbors, &inputs.offsets);
    let loss = inputs.loss(logits.clone(), &train_device);
    let grads = loss.backward();
    let train = ModeResult { outputs: vec![logits], loss: loss.into_scalar::<f32>() };
    let (after, outputs) = net.describe(head, Some(&grads));
    let (folded_graph, folded_outputs) = folded_net.describe(head, None);

    let dump_inputs = DumpInputs::Points(&inputs);
    write_dump(
        opts,
        &dump_inputs,
        Dumped { before, after, folded_graph, outputs, folded_outputs, modes: [eval, folded, train], parameters: net.num_params() },
    )
}

fn build_flow_net(opts: &NetworkDump, device: &Device) -> FlowNet {
    // ResNet's stem (a wide stride-2 convolution and a max pool) so the checker sees both.
    let backbone = ResNet3dConfig::new(2)
        .with_stem_channels(8)
        .with_stem_kernel(5)
        .with_stem_stride(2)
        .with_stem_pool(true)
        .with_blocks(vec![1, 1])
        .with_widths(vec![4, 8])
        .with_strides(vec![1, 2]);
    let fcn = VoxelFcnConfig::new(backbone, 3).with_hidden(opts.width);
    FlowNetConfig::new(fcn)
        .with_layers(opts.layers)
        .with_hidden(opts.width)
        .with_kernel_hidden(vec![opts.kernel_hidden])
        .with_cross_frame(true)
        .init(device)
}

fn dump_flow(opts: &NetworkDump) -> Result<Value> {
    let train_device = opts.device.try_autodiff_device()?;
    train_device.seed(opts.seed);
    let mut net = build_flow_net(opts, &train_device);
    let rng = &mut SplitMix64::new(opts.seed ^ 0xf10);
    randomise_resnet(&mut net.fcn.features.backbone, rng, &train_device);
    if let Some(norm) = net.fcn.features.norm.as_mut() {
        randomise_norm(norm, rng, &train_device);
    }
    randomise_blocks(&mut net.blocks, rng, &train_device);
    // The heads start at zero (each layer first keeps the 3D-FCN's flow): drawn, so that every
    // layer's read-out shows in the dump.
    for head in &mut net.heads {
        let [i, o] = head.weight.dims();
        head.weight = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(i * o, -0.3, 0.3), [i, o]), &train_device));
    }
    let inputs = draw_flow_inputs(opts, net.stride())?;

    let run = |net: &FlowNet, device: &Device| -> ModeResult {
        let batch = inputs.batch(device);
        let flows = net.forward_batch(&batch);
        let loss = inputs.loss(flows.clone(), batch.flow.clone()).into_scalar::<f32>();
        ModeResult { outputs: flows, loss }
    };
    let valid = net.valid();
    let eval_device = valid.heads[0].weight.val().device();
    let eval = run(&valid, &eval_device);
    let folded_net = fold_flow_net(&valid);
    let folded = run(&folded_net, &eval_device);
    let before = describe_flow(&net, None).0;

    let batch = inputs.batch(&train_device);
    let flows = net.forward_batch(&batch);
    let loss = inputs.loss(flows.clone(), batch.flow.clone());
    let grads = loss.backward();
    let train = ModeResult { outputs: flows, loss: loss.into_scalar::<f32>() };
    let (after, outputs) = describe_flow(&net, Some(&grads));
    let (folded_graph, folded_outputs) = describe_flow(&folded_net, None);

    let dump_inputs = DumpInputs::Flow(&inputs);
    write_dump(
        opts,
        &dump_inputs,
        Dumped { before, after, folded_graph, outputs, folded_outputs, modes: [eval, folded, train], parameters: net.num_params() },
    )
}

fn describe_flow<'g>(net: &FlowNet, grads: Option<&'g burn::tensor::Gradients>) -> (Graph<'g>, Vec<String>) {
    let mut g = Graph::new(grads);
    let outputs = describe::flow_net(&mut g, net);
    (g, outputs)
}

/// The flow network with every batch norm folded (the 3D-FCN's and the blocks').
fn fold_flow_net(net: &FlowNet) -> FlowNet {
    let mut folded = net.clone();
    folded.fcn = net.fcn.fold_batch_norm();
    folded.blocks = net.blocks.iter().map(ResidualBlock::fold_batch_norm).collect();
    folded
}

/// Everything one dump writes besides its inputs.
struct Dumped<'g> {
    /// The graph before the training forward (its running statistics are eval's).
    before: Graph<'g>,
    /// The graph after the training backward (gradients, updated statistics).
    after: Graph<'g>,
    /// The folded network's graph.
    folded_graph: Graph<'g>,
    /// The graph's output names.
    outputs: Vec<String>,
    /// The folded graph's output names (the same outputs, in the same order).
    folded_outputs: Vec<String>,
    /// eval, folded, train.
    modes: [ModeResult; 3],
    /// Parameter count.
    parameters: usize,
}

fn create(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))
}

fn write_dump(opts: &NetworkDump, inputs: &DumpInputs, dumped: Dumped) -> Result<Value> {
    let dir = &opts.dir;
    for sub in ["eval", "folded", "train"] {
        create(&dir.join(sub))?;
    }
    let (inputs_json, neighbors_json, loss_json) = inputs.write(dir)?;

    let mut parameter_entries = Vec::new();
    for p in &dumped.after.parameters {
        write_npy_f32(&dir.join(format!("param.{}.npy", p.name)), &p.shape, &p.value)?;
        let grad = p.grad.as_ref().expect("the training graph has gradients");
        write_npy_f32(&dir.join(format!("train/grad.{}.npy", p.name)), &p.shape, grad)?;
        parameter_entries.push(json!({
            "name": p.name, "shape": p.shape,
            "value": format!("param.{}.npy", p.name), "train_grad": format!("train/grad.{}.npy", p.name),
        }));
    }
    let mut state_entries = Vec::new();
    for ((name, value), (after_name, updated)) in dumped.before.statistics.iter().zip(&dumped.after.statistics) {
        assert_eq!(name, after_name, "one walk names the statistics");
        write_npy_f32(&dir.join(format!("state.{name}.npy")), &[value.len()], value)?;
        write_npy_f32(&dir.join(format!("train/state.{name}.npy")), &[updated.len()], updated)?;
        state_entries.push(json!({
            "name": name, "shape": [value.len()],
            "value": format!("state.{name}.npy"), "after_train_forward": format!("train/state.{name}.npy"),
        }));
    }
    let mut folded_entries = Vec::new();
    for p in &dumped.folded_graph.parameters {
        write_npy_f32(&dir.join(format!("folded/param.{}.npy", p.name)), &p.shape, &p.value)?;
        folded_entries.push(json!({ "name": p.name, "shape": p.shape, "value": format!("folded/param.{}.npy", p.name) }));
    }
    let mut results = serde_json::Map::new();
    let mut losses = serde_json::Map::new();
    for (mode, result) in ["eval", "folded", "train"].iter().zip(dumped.modes) {
        let mut files = Vec::new();
        let single = dumped.outputs.len() == 1;
        for (i, (name, output)) in dumped.outputs.iter().zip(result.outputs).enumerate() {
            let [rows, cols] = output.dims();
            let file = if single { format!("{mode}/logits.npy") } else { format!("{mode}/flow.{i}.npy") };
            write_npy_f32(&dir.join(&file), &[rows, cols], &to_vec(output))?;
            files.push(json!({ "name": name, "file": file, "shape": [rows, cols] }));
        }
        results.insert(mode.to_string(), json!({ "outputs": files, "loss": result.loss }));
        losses.insert(mode.to_string(), json!(result.loss));
    }

    let manifest = json!({
        "what": "one pccn network evaluated three ways: eval (batch norm with running statistics), \
                 folded (batch norms folded into the convolutions: its own graph and parameters), \
                 train (batch statistics, with every parameter's gradient of the loss)",
        "model": opts.model.name(),
        "device": opts.device.to_string(),
        "host_kernel_asked": opts.kernel.name(),
        "seed": opts.seed,
        "conventions": {
            "linear": "y = x @ weight + bias, weight stored [in, out]",
            "arrays": "row-major .npy, float32 (int64 for indices and labels)",
            "values": "ops read and write named values; the inputs and neighbour tables below are the named values they start from",
        },
        "op_semantics": op_semantics(),
        "inputs": inputs_json,
        "neighbors": neighbors_json,
        "graph": { "ops": dumped.after.ops, "outputs": dumped.outputs },
        "loss": loss_json,
        "parameters": parameter_entries,
        "running_statistics": state_entries,
        "folded": { "ops": dumped.folded_graph.ops, "outputs": dumped.folded_outputs, "parameters": folded_entries },
        "results": results,
    });
    let text = serde_json::to_string_pretty(&manifest).expect("JSON value");
    write_atomically(&dir.join("network.json"), text.as_bytes())?;
    Ok(json!({
        "bench": "network-dump",
        "model": opts.model.name(),
        "dir": dir.display().to_string(),
        "parameters": dumped.parameters,
        "losses": losses,
    }))
}

impl PointInputs {
    fn upload(&self, device: &Device) -> (Tensor<2>, Tensor<2>, NeighborTensors) {
        let n = self.offsets[self.offsets.len() - 1];
        (
            Tensor::<2>::from_data(TensorData::new(self.features.clone(), [n, self.in_features()]), device),
            Tensor::<2>::from_data(TensorData::new(self.positions.clone(), [n, 3]), device),
            NeighborTensors::new(&self.neighborhood, device),
        )
    }
}
