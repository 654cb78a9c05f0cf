//! The manifest's graph: ops in order, each reading named values and writing one, and the
//! parameters and running statistics they name (with their gradients where the graph was
//! described after a backward pass).

use burn::module::RunningState;
use burn::tensor::{Gradients, Tensor};
use serde_json::{Value, json};

use crate::bench::to_vec;

/// A parameter by name: its shape, values and (after a backward pass) gradient.
pub(crate) struct GraphParameter {
    /// Dotted name (burn's module tree).
    pub name: String,
    /// Its shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub value: Vec<f32>,
    /// Row-major gradient, when the graph was described with gradients.
    pub grad: Option<Vec<f32>>,
}

/// A network written as ops over named values.
pub(crate) struct Graph<'g> {
    /// The ops, in the order they run.
    pub ops: Vec<Value>,
    /// Every parameter an op names.
    pub parameters: Vec<GraphParameter>,
    /// Every running statistic a batch norm names, as it stands.
    pub statistics: Vec<(String, Vec<f32>)>,
    grads: Option<&'g Gradients>,
    values: usize,
}

impl<'g> Graph<'g> {
    /// An empty graph; parameters get their gradient from `grads` when given.
    pub fn new(grads: Option<&'g Gradients>) -> Self {
        Graph { ops: Vec::new(), parameters: Vec::new(), statistics: Vec::new(), grads, values: 0 }
    }

    /// A fresh value name, `hint` kept readable (`blocks.0.norm:3`).
    pub fn value(&mut self, hint: &str) -> String {
        self.values += 1;
        format!("{hint}:{}", self.values)
    }

    /// Records the parameter `name` and returns the name.
    pub fn parameter<const D: usize>(&mut self, name: &str, tensor: Tensor<D>) -> String {
        let shape = tensor.dims().to_vec();
        let len = shape.iter().product::<usize>();
        let flat = |t: Tensor<D>| to_vec(t.reshape([1, len]));
        let grad = self.grads.map(|grads| flat(tensor.grad(grads).unwrap_or_else(|| panic!("{name} has no gradient"))));
        self.parameters.push(GraphParameter { name: name.to_string(), shape, value: flat(tensor), grad });
        name.to_string()
    }

    /// Records the running statistic `name` and returns the name.
    pub fn statistic(&mut self, name: &str, state: &RunningState<Tensor<1>>) -> String {
        self.statistics.push((name.to_string(), to_vec(state.value_sync().unsqueeze_dim(0))));
        name.to_string()
    }

    /// Appends `op` (a JSON object with `"op"`) writing a fresh value named after `hint`.
    pub fn push(&mut self, hint: &str, mut op: Value) -> String {
        let output = self.value(hint);
        op["output"] = json!(output);
        self.ops.push(op);
        output
    }
}

/// What each op computes, for the manifest (`x @ w` multiplies rows by `[in, out]` weights).
pub(crate) fn op_semantics() -> Value {
    json!({
        "continuous_conv": "h_i = s_i * sum_j mask_ij * g(queries_i - support_{nbr_ij}) * (features_{nbr_ij} @ weight.weight) + bias \
            over the named neighbour table (separable form; the full form multiplies features_j by g reshaped [f, o]), \
            g = the kernel MLP (structure.widths, structure.activation between its layers), s_i = 1 / max(1, sum_j mask_ij) \
            if structure.normalize else 1; parameters maps the layer's own names to the graph's",
        "batch_norm": "over axis 1 (channels) of a [rows, c] or [b, c, x, y, z] value: eval: (x - running_mean) / sqrt(running_var + epsilon) \
            * gamma + beta; train: the same with the batch's mean and biased variance over every other axis, and then \
            running = (1 - momentum) * running + momentum * batch (burn updates with the biased variance; PyTorch with the unbiased)",
        "relu": "max(0, x)",
        "add": "inputs[0] + inputs[1]",
        "linear": "input @ weight + bias (weight [in, out]; no bias when bias is null)",
        "concat": "the inputs side by side along axis 1",
        "cloud_max": "[clouds, c]: the max over each cloud's rows (cloud_offsets)",
        "to_points": "[n, c]: each cloud's row repeated for each of its points (cloud_offsets)",
        "conv3d": "PyTorch's conv3d(input, weight, bias, stride, padding, dilation, groups): input [b, c, x, y, z], weight [out, in, kx, ky, kz]",
        "max_pool3d": "PyTorch's max_pool3d(input, kernel_size, stride, padding): input [b, c, x, y, z]",
        "sample_points": "[n, c]: out_i = sum_{t < 8} weights_it * volume_row[indices_it], volume [b, c, x, y, z] flattened to rows \
            ((b * X + x) * Y + y) * Z + z of c values (trilinear read-out at the points)",
        "ones": "[rows, 1] of ones, as many rows as the value named rows_of",
    })
}
