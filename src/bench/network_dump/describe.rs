//! pccn's modules as graph ops: each function appends the ops of one module, reading the named
//! value `x`, and returns the name of its output. Names of parameters follow burn's module tree.

use burn::nn::conv::Conv3d;
use burn::nn::{BatchNorm, Linear, PaddingConfig3d};
use serde_json::json;

use super::graph::Graph;
use crate::bench::layer_dump::{layer_formula, layer_structure};
use crate::models::{FlowNet, VoxelFeatures};
use crate::nn::{ContinuousConv, ResNet3d, ResidualBlock};

/// `x @ weight + bias`.
pub(super) fn linear(g: &mut Graph, layer: &Linear, name: &str, x: &str) -> String {
    let weight = g.parameter(&format!("{name}.weight"), layer.weight.val());
    let bias = layer.bias.as_ref().map(|b| g.parameter(&format!("{name}.bias"), b.val()));
    g.push(name, json!({ "op": "linear", "input": x, "weight": weight, "bias": bias }))
}

/// A batch norm over axis 1.
pub(super) fn batch_norm(g: &mut Graph, norm: &BatchNorm, name: &str, x: &str) -> String {
    let op = json!({
        "op": "batch_norm",
        "input": x,
        "gamma": g.parameter(&format!("{name}.gamma"), norm.gamma.val()),
        "beta": g.parameter(&format!("{name}.beta"), norm.beta.val()),
        "running_mean": g.statistic(&format!("{name}.running_mean"), &norm.running_mean),
        "running_var": g.statistic(&format!("{name}.running_var"), &norm.running_var),
        "epsilon": norm.epsilon,
        "momentum": norm.momentum,
    });
    g.push(name, op)
}

pub(super) fn relu(g: &mut Graph, name: &str, x: &str) -> String {
    g.push(&format!("{name}.relu"), json!({ "op": "relu", "input": x }))
}

pub(super) fn add(g: &mut Graph, name: &str, a: &str, b: &str) -> String {
    g.push(name, json!({ "op": "add", "inputs": [a, b] }))
}

/// A continuous convolution of `features` on `support` onto `queries` over `table`.
pub(super) fn continuous_conv(g: &mut Graph, conv: &ContinuousConv, name: &str, features: &str, points: [&str; 2], table: &str) -> String {
    let mut parameters = serde_json::Map::new();
    for (i, layer) in conv.kernel.layers.iter().enumerate() {
        let short = format!("kernel.layers.{i}.weight");
        parameters.insert(short.clone(), json!(g.parameter(&format!("{name}.{short}"), layer.weight.val())));
        if let Some(bias) = &layer.bias {
            let short = format!("kernel.layers.{i}.bias");
            parameters.insert(short.clone(), json!(g.parameter(&format!("{name}.{short}"), bias.val())));
        }
    }
    if let Some(linear) = &conv.weight {
        parameters.insert("weight.weight".into(), json!(g.parameter(&format!("{name}.weight.weight"), linear.weight.val())));
    }
    if let Some(bias) = &conv.bias {
        parameters.insert("bias".into(), json!(g.parameter(&format!("{name}.bias"), bias.val())));
    }
    let op = json!({
        "op": "continuous_conv",
        "features": features,
        "support": points[0],
        "queries": points[1],
        "neighbors": table,
        "structure": layer_structure(conv),
        "formula": layer_formula(conv),
        "parameters": parameters,
    });
    g.push(name, op)
}

/// `y = conv(x); y = batch_norm(y); y = relu(y); out = skip(x) + y` as the block has them.
pub(super) fn residual_block(g: &mut Graph, block: &ResidualBlock, name: &str, x: &str, positions: &str, table: &str) -> String {
    let mut y = continuous_conv(g, &block.conv, &format!("{name}.conv"), x, [positions, positions], table);
    if let Some(norm) = &block.norm {
        y = batch_norm(g, norm, &format!("{name}.norm"), &y);
    }
    if block.relu {
        y = relu(g, name, &y);
    }
    if !block.skip {
        return y;
    }
    let skip = match &block.projection {
        Some(projection) => linear(g, projection, &format!("{name}.projection"), x),
        None => x.to_string(),
    };
    add(g, name, &skip, &y)
}

/// A 3D convolution (PyTorch's conv3d arguments).
pub(super) fn conv3d(g: &mut Graph, conv: &Conv3d, name: &str, x: &str) -> String {
    let padding = match conv.padding {
        PaddingConfig3d::Valid => [0; 3],
        PaddingConfig3d::Explicit(a, b, c) => [a, b, c],
        PaddingConfig3d::Same => conv.kernel_size.map(|k| k / 2),
    };
    let op = json!({
        "op": "conv3d",
        "input": x,
        "weight": g.parameter(&format!("{name}.weight"), conv.weight.val()),
        "bias": conv.bias.as_ref().map(|b| g.parameter(&format!("{name}.bias"), b.val())),
        "stride": conv.stride,
        "padding": padding,
        "dilation": conv.dilation,
        "groups": conv.groups,
    });
    g.push(name, op)
}

/// A cubic max pool (PyTorch's max_pool3d arguments).
pub(super) fn max_pool3d(g: &mut Graph, name: &str, x: &str, size: usize, stride: usize, padding: usize) -> String {
    g.push(name, json!({ "op": "max_pool3d", "input": x, "kernel_size": size, "stride": stride, "padding": padding }))
}

/// The 3D ResNet: stem (conv, batch norm, ReLU, the max pool if it has one), then its residual
/// blocks.
pub(super) fn resnet3d(g: &mut Graph, net: &ResNet3d, name: &str, x: &str) -> String {
    let mut h = conv3d(g, &net.stem, &format!("{name}.stem"), x);
    if let Some(norm) = &net.stem_norm {
        h = batch_norm(g, norm, &format!("{name}.stem_norm"), &h);
    }
    h = relu(g, &format!("{name}.stem"), &h);
    if net.stem_pool {
        h = max_pool3d(g, &format!("{name}.stem_pool"), &h, 3, 2, 1);
    }
    for (b, block) in net.blocks.iter().enumerate() {
        let prefix = format!("{name}.blocks.{b}");
        let input = h.clone();
        let last = block.convs.len() - 1;
        for (i, conv) in block.convs.iter().enumerate() {
            h = conv3d(g, conv, &format!("{prefix}.convs.{i}"), &h);
            if let Some(norm) = block.norms.get(i) {
                h = batch_norm(g, norm, &format!("{prefix}.norms.{i}"), &h);
            }
            if i < last {
                h = relu(g, &format!("{prefix}.convs.{i}"), &h);
            }
        }
        let skip = match (&block.shortcut, &block.shortcut_norm) {
            (Some(conv), norm) => {
                let s = conv3d(g, conv, &format!("{prefix}.shortcut"), &input);
                match norm {
                    Some(norm) => batch_norm(g, norm, &format!("{prefix}.shortcut_norm"), &s),
                    None => s,
                }
            }
            (None, _) => input,
        };
        let sum = add(g, &prefix, &h, &skip);
        h = relu(g, &prefix, &sum);
    }
    h
}

/// The 3D-FCN's feature volume: backbone, 1x1x1 convolution, batch norm, ReLU.
pub(super) fn voxel_features(g: &mut Graph, features: &VoxelFeatures, name: &str, x: &str) -> String {
    let h = resnet3d(g, &features.backbone, &format!("{name}.backbone"), x);
    let mut h = conv3d(g, &features.fc, &format!("{name}.fc"), &h);
    if let Some(norm) = &features.norm {
        h = batch_norm(g, norm, &format!("{name}.norm"), &h);
    }
    relu(g, name, &h)
}

/// `FlowNet::forward`: the flows, first the 3D-FCN's (when it refines it), then one per block.
pub(super) fn flow_net(g: &mut Graph, net: &FlowNet) -> Vec<String> {
    let features = voxel_features(g, &net.fcn.features, "fcn.features", "volume");
    let sample = |g: &mut Graph, name: &str, volume: &str| {
        g.push(name, json!({ "op": "sample_points", "input": volume, "indices": "sampler.indices", "weights": "sampler.weights" }))
    };
    let point_features = sample(g, "fcn.features.at_points", &features);
    let (mut parts, base) = match net.refine_fcn_flow {
        true => {
            let volume = conv3d(g, &net.fcn.classifier, "fcn.classifier", &features);
            let fcn_flow = sample(g, "fcn.flow", &volume);
            (vec![point_features, fcn_flow.clone()], Some(fcn_flow))
        }
        false => (vec![point_features], None),
    };
    if net.blocks.is_empty() {
        return base.into_iter().collect();
    }
    if let Some(cross) = &net.cross {
        let ones = g.push("cross.ones", json!({ "op": "ones", "rows_of": "target" }));
        parts.push(continuous_conv(g, cross, "cross", &ones, ["target", "source"], "knn.cross"));
    }
    let mut h = g.push("polish.input", json!({ "op": "concat", "inputs": parts }));
    let mut flows: Vec<String> = base.iter().cloned().collect();
    for (i, (block, head)) in net.blocks.iter().zip(&net.heads).enumerate() {
        h = residual_block(g, block, &format!("blocks.{i}"), &h, "source", "knn.source");
        let read_out = linear(g, head, &format!("heads.{i}"), &h);
        flows.push(match &base {
            Some(base) => add(g, &format!("flow.{}", i + 1), base, &read_out),
            None => read_out,
        });
    }
    flows
}
