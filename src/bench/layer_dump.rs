//! A self-describing record of one layer evaluation, for checking pccn's numbers in another
//! framework: inputs, neighbours, every parameter by name, the output, and the gradients of
//! `L = sum(output^2) / 2` with respect to the features and every parameter, as `.npy` files,
//! plus `layer.json` naming files, shapes and the kernel's structure.

use std::path::Path;

use burn::tensor::{Tensor, TensorData};
use serde_json::json;

use super::layer::LayerBench;
use super::to_vec;
use crate::error::{PccnError, Result};
use crate::geometry::Neighborhood;
use crate::io::{write_atomically, write_npy_f32, write_npy_i64};
use crate::nn::{ContinuousConv, NeighborTensors};

/// A parameter's name, its value and its gradient, each as `[rows, cols]` (a vector is `[1, len]`
/// in memory but written with its own 1-d shape).
struct NamedTensor {
    name: String,
    shape: Vec<usize>,
    value: Vec<f32>,
    grad: Vec<f32>,
}

/// Evaluates the layer once with gradients and writes the record into `dir`.
pub(crate) fn dump_layer_evaluation(
    dir: &Path,
    layer: &ContinuousConv,
    features: &[f32],
    positions: &Tensor<2>,
    neighborhood: &Neighborhood,
    neighbors: &NeighborTensors,
    opts: &LayerBench,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let device = positions.device();
    let [n, d] = positions.dims();
    let c = opts.channels;
    let input = Tensor::<2>::from_data(TensorData::new(features.to_vec(), [n, c]), &device).require_grad();
    let output = layer.forward(input.clone(), positions.clone(), positions.clone(), neighbors);
    let loss = output.clone().square().sum().div_scalar(2.0);
    let grads = loss.backward();

    let mut params = Vec::new();
    for (i, linear) in layer.kernel.layers.iter().enumerate() {
        let weight = linear.weight.val();
        params.push(NamedTensor {
            name: format!("kernel.layers.{i}.weight"),
            shape: weight.dims().to_vec(),
            grad: to_vec(weight.grad(&grads).expect("kernel weight gradient")),
            value: to_vec(weight),
        });
        if let Some(bias) = &linear.bias {
            let bias = bias.val();
            params.push(NamedTensor {
                name: format!("kernel.layers.{i}.bias"),
                shape: bias.dims().to_vec(),
                grad: to_vec(bias.grad(&grads).expect("kernel bias gradient").unsqueeze_dim(0)),
                value: to_vec(bias.unsqueeze_dim(0)),
            });
        }
    }
    if let Some(linear) = &layer.weight {
        let weight = linear.weight.val();
        params.push(NamedTensor {
            name: "weight.weight".into(),
            shape: weight.dims().to_vec(),
            grad: to_vec(weight.grad(&grads).expect("linear weight gradient")),
            value: to_vec(weight),
        });
    }
    if let Some(bias) = &layer.bias {
        let bias = bias.val();
        params.push(NamedTensor {
            name: "bias".into(),
            shape: bias.dims().to_vec(),
            grad: to_vec(bias.grad(&grads).expect("bias gradient").unsqueeze_dim(0)),
            value: to_vec(bias.unsqueeze_dim(0)),
        });
    }

    let [m, k] = [neighborhood.queries, neighborhood.k];
    let positions_host = to_vec(positions.clone());
    let indices: Vec<i64> = neighborhood.indices.iter().map(|&i| i as i64).collect();
    let mask: Vec<f32> = neighborhood.valid.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect();
    let output_host = to_vec(output);
    let grad_features = to_vec(input.grad(&grads).expect("feature gradient"));

    write_npy_f32(&dir.join("features.npy"), &[n, c], features)?;
    write_npy_f32(&dir.join("support.npy"), &[n, d], &positions_host)?;
    write_npy_f32(&dir.join("queries.npy"), &[m, d], &positions_host)?;
    write_npy_i64(&dir.join("neighbors.npy"), &[m, k], &indices)?;
    write_npy_f32(&dir.join("mask.npy"), &[m, k], &mask)?;
    write_npy_f32(&dir.join("output.npy"), &[m, layer.out_features], &output_host)?;
    write_npy_f32(&dir.join("grad.features.npy"), &[n, c], &grad_features)?;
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

    let record = json!({
        "what": "one evaluation of a pccn ContinuousConv layer",
        "formula": "h_i = s_i * sum_j mask_ij * g(queries_i - support_{nbr_ij}) * (features_{nbr_ij} @ weight.weight) + bias, \
                    s_i = 1/sum_j mask_ij if normalize else 1",
        "kernel": {
            "form": format!("{:?}", layer.form()).to_lowercase(),
            "widths": layer.kernel.widths(),
            "activation": layer.kernel.activation.name(),
            "activation_after": "every kernel layer except the last",
            "linear_convention": "y = x @ weight + bias, weight stored [in, out]",
        },
        "normalize": layer.normalize,
        "loss": "sum(output^2) / 2",
        "device": opts.device.to_string(),
        "shapes": { "n": n, "m": m, "k": k, "d": d, "f": c, "o": layer.out_features },
        "files": {
            "features": "features.npy", "support": "support.npy", "queries": "queries.npy",
            "neighbors": "neighbors.npy", "mask": "mask.npy", "output": "output.npy",
            "grad_features": "grad.features.npy",
        },
        "parameters": param_entries,
    });
    let text = serde_json::to_string_pretty(&record).expect("JSON value");
    write_atomically(&dir.join("layer.json"), text.as_bytes())
}
