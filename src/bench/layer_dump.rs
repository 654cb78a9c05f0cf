//! A self-describing record of one layer evaluation, for checking pccn's numbers in another
//! framework: inputs, neighbours, every parameter by name, the output, and the gradients of
//! `L = sum(output^2) / 2` with respect to the features, both position sets and every
//! parameter, as `.npy` files, plus `layer.json` naming files, shapes, the kernel's structure,
//! and which path and host kernels computed them.

use std::path::Path;

use burn::tensor::{Tensor, TensorData};
use serde_json::json;

use super::layer_case::{LayerBench, LayerCase, path_taken};
use super::to_vec;
use crate::error::{PccnError, Result};
use crate::io::{write_atomically, write_npy_f32, write_npy_i64};
use crate::nn::{ContinuousConv, KernelForm, kernel_trace, reset_kernel_trace};

/// A parameter's name, its value and its gradient, each as `[rows, cols]` (a vector is `[1, len]`
/// in memory but written with its own 1-d shape).
pub(crate) struct NamedTensor {
    /// Dotted name, as burn's module tree names it.
    pub name: String,
    /// Its shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub value: Vec<f32>,
    /// Row-major gradient.
    pub grad: Vec<f32>,
}

/// The parameters of `layer` under `prefix` with their gradients from `grads`.
pub(crate) fn layer_parameters(layer: &ContinuousConv, prefix: &str, grads: &burn::tensor::Gradients) -> Vec<NamedTensor> {
    let mut params = Vec::new();
    let matrix = |name: String, weight: Tensor<2>| NamedTensor {
        name,
        shape: weight.dims().to_vec(),
        grad: to_vec(weight.grad(grads).expect("every weight has a gradient")),
        value: to_vec(weight),
    };
    let vector = |name: String, bias: Tensor<1>| NamedTensor {
        name,
        shape: bias.dims().to_vec(),
        grad: to_vec(bias.grad(grads).expect("every bias has a gradient").unsqueeze_dim(0)),
        value: to_vec(bias.unsqueeze_dim(0)),
    };
    for (i, linear) in layer.kernel.layers.iter().enumerate() {
        params.push(matrix(format!("{prefix}kernel.layers.{i}.weight"), linear.weight.val()));
        if let Some(bias) = &linear.bias {
            params.push(vector(format!("{prefix}kernel.layers.{i}.bias"), bias.val()));
        }
    }
    if let Some(linear) = &layer.weight {
        params.push(matrix(format!("{prefix}weight.weight"), linear.weight.val()));
    }
    if let Some(bias) = &layer.bias {
        params.push(vector(format!("{prefix}bias"), bias.val()));
    }
    params
}

/// The structure of `layer`, as a reader in another framework needs it.
pub(crate) fn layer_structure(layer: &ContinuousConv) -> serde_json::Value {
    json!({
        "form": format!("{:?}", layer.form()).to_lowercase(),
        "in_features": layer.in_features,
        "out_features": layer.out_features,
        "widths": layer.kernel.widths(),
        "activation": layer.kernel.activation.name(),
        "activation_after": "every kernel layer except the last",
        "linear_convention": "y = x @ weight + bias, weight stored [in, out]",
        "normalize": layer.normalize,
        "bias": layer.bias.is_some(),
    })
}

/// The formula of `layer`'s form, in the record's names.
pub(crate) fn layer_formula(layer: &ContinuousConv) -> &'static str {
    match layer.form() {
        KernelForm::Separable => {
            "h_i = s_i * sum_j mask_ij * g(queries_i - support_{nbr_ij}) * (features_{nbr_ij} @ weight.weight) + bias, \
             s_i = 1/sum_j mask_ij if normalize else 1 (and 1 for a row with no real neighbour)"
        }
        KernelForm::Full => {
            "h_i = s_i * sum_j mask_ij * features_{nbr_ij} @ reshape(g(queries_i - support_{nbr_ij}), [f, o]) + bias, \
             s_i = 1/sum_j mask_ij if normalize else 1 (and 1 for a row with no real neighbour); g's output is row-major [f, o]"
        }
    }
}

/// Evaluates the layer once along `opts.path` with gradients and writes the record into `dir`.
pub(crate) fn dump_layer_evaluation(dir: &Path, layer: &ContinuousConv, case: &LayerCase, opts: &LayerBench) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let device = case.support_tensor.device();
    let (n, m, c) = (case.n(), case.m(), opts.channels);
    let d = 3;
    let input = Tensor::<2>::from_data(TensorData::new(case.features.clone(), [n, c]), &device).require_grad();
    let support = case.support_tensor.clone().require_grad();
    let queries = case.query_tensor.clone().require_grad();
    reset_kernel_trace();
    let output = opts.path.forward(layer, input.clone(), support.clone(), queries.clone(), &case.neighbors);
    let loss = output.clone().square().sum().div_scalar(2.0);
    let grads = loss.backward();
    let trace = kernel_trace();
    let params = layer_parameters(layer, "", &grads);

    let k = case.neighborhood.k;
    let indices: Vec<i64> = case.neighborhood.indices.iter().map(|&i| i as i64).collect();
    let mask: Vec<f32> = case.neighborhood.valid.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect();
    let padded = mask.iter().filter(|&&v| v == 0.0).count();
    let output_host = to_vec(output);
    let grad = |t: &Tensor<2>, what: &str| to_vec(t.grad(&grads).unwrap_or_else(|| panic!("the {what} require a gradient")));

    write_npy_f32(&dir.join("features.npy"), &[n, c], &case.features)?;
    write_npy_f32(&dir.join("support.npy"), &[n, d], &case.support)?;
    write_npy_f32(&dir.join("queries.npy"), &[m, d], &case.queries)?;
    write_npy_i64(&dir.join("neighbors.npy"), &[m, k], &indices)?;
    write_npy_f32(&dir.join("mask.npy"), &[m, k], &mask)?;
    write_npy_f32(&dir.join("output.npy"), &[m, layer.out_features], &output_host)?;
    write_npy_f32(&dir.join("grad.features.npy"), &[n, c], &grad(&input, "features"))?;
    write_npy_f32(&dir.join("grad.support.npy"), &[n, d], &grad(&support, "support positions"))?;
    write_npy_f32(&dir.join("grad.queries.npy"), &[m, d], &grad(&queries, "query positions"))?;
    let mut param_entries = Vec::new();
    for p in &params {
        write_npy_f32(&dir.join(format!("param.{}.npy", p.name)), &p.shape, &p.value)?;
        write_npy_f32(&dir.join(format!("grad.{}.npy", p.name)), &p.shape, &p.grad)?;
        param_entries.push(json!({
            "name": p.name,
            "shape": p.shape,
            "value": format!("param.{}.npy", p.name),
            "grad": format!("grad.{}.npy", p.name),
        }));
    }

    let taken = path_taken(opts.path, layer, &device);
    let host = opts.device.backend.is_host();
    let kernels = match (taken, host) {
        ("fused", true) => trace.to_json(),
        ("fused", false) => json!({ "forward": ["cubecl"], "backward": ["cubecl"], "row_products": ["matmul"] }),
        _ => json!("none: burn tensor ops"),
    };
    let record = json!({
        "what": "one evaluation of a pccn ContinuousConv layer",
        "formula": layer_formula(layer),
        "kernel": layer_structure(layer),
        "normalize": layer.normalize,
        "loss": "sum(output^2) / 2",
        "gradients": "of the loss, with respect to every input file and parameter named here",
        "path": taken,
        "path_asked": opts.path.name(),
        "host_kernel_asked": opts.kernel.name(),
        "kernels_ran": kernels,
        "fused_weights": if case.neighbors.mask.is_some() { "per slot (mask, times 1/|S_i| if normalize)" } else { "per row (1/|S_i| if normalize, else 1)" },
        "device": opts.device.to_string(),
        "window": match opts.radius {
            Some(radius) => json!({ "radius": radius, "max_neighbors": opts.neighbors }),
            None => json!({ "knn": opts.neighbors }),
        },
        "padded_slots": padded,
        "support_offsets": case.support_offsets,
        "query_offsets": case.query_offsets,
        "seed": opts.seed,
        "shapes": { "n": n, "m": m, "k": k, "d": d, "f": c, "o": layer.out_features },
        "files": {
            "features": "features.npy", "support": "support.npy", "queries": "queries.npy",
            "neighbors": "neighbors.npy", "mask": "mask.npy", "output": "output.npy",
            "grad_features": "grad.features.npy", "grad_support": "grad.support.npy", "grad_queries": "grad.queries.npy",
        },
        "parameters": param_entries,
    });
    let text = serde_json::to_string_pretty(&record).expect("JSON value");
    write_atomically(&dir.join("layer.json"), text.as_bytes())
}
