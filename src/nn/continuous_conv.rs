//! The parametric continuous convolution layer (Wang et al., CVPR 2018, eq. 3-4):
//! `h_i = sum_{j in S_i} g(y_i - x_j; theta) f_j`, optionally divided by `|S_i|` (our choice,
//! see [`ContinuousConvConfig::normalize`]).

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::kernel_mlp::{KernelActivation, KernelMlp, KernelMlpConfig};
use super::long_axis::add_row_bias;
use super::neighbor_tensors::NeighborTensors;

/// How the kernel maps a relative position to weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum KernelForm {
    /// The paper's efficient form: a linear `f -> o` weight shared by all points, times an
    /// MLP-evaluated `[m, k, o]` weight, `h_i = sum_j g(y_i - x_j) ⊙ (W f_j)`.
    #[default]
    Separable,
    /// The general form: `g: R^d -> R^{f x o}`, `h_i = sum_j f_j^T G(y_i - x_j)`. Costs
    /// `f * o` kernel outputs per neighbour; meant for small `f` and `o`.
    Full,
}

/// Configuration of a [`ContinuousConv`].
#[derive(Config, Debug)]
pub struct ContinuousConvConfig {
    /// Input features per support point `f`.
    pub in_features: usize,
    /// Output features per output point `o`.
    pub out_features: usize,
    /// Dimension `d` of the positions (3 for xyz, 2 for an image plane).
    #[config(default = 3)]
    pub position_dim: usize,
    /// Hidden widths of the kernel MLP.
    #[config(default = "vec![32]")]
    pub kernel_hidden: Vec<usize>,
    /// Non-linearity inside the kernel MLP.
    #[config(default = "KernelActivation::Relu")]
    pub kernel_activation: KernelActivation,
    /// Separable (the paper's default) or full kernel.
    #[config(default = "KernelForm::Separable")]
    pub form: KernelForm,
    /// Divide the sum by the number of real neighbours `|S_i|`. Our choice, on by default: the
    /// paper's layer equation (eq. 3-4) has no normalisation, and its Monte Carlo estimate (eq. 2)
    /// divides by the number of support points `N`, not by a neighbourhood's size.
    #[config(default = true)]
    pub normalize: bool,
    /// Add a learned per-output-feature bias.
    #[config(default = true)]
    pub bias: bool,
}

/// A parametric continuous convolution: features on support points `x_j` to features on output
/// points `y_i` (which may be the same points, a subset, or points never seen in the input).
#[derive(Module, Debug)]
pub struct ContinuousConv {
    /// The kernel `g`: `d -> o` (separable) or `d -> f * o` (full, row-major `[f, o]`).
    pub kernel: KernelMlp,
    /// The separable form's linear weight `[f, o]` (no bias); `None` for the full form.
    pub weight: Option<Linear>,
    /// Output bias `[o]`.
    pub bias: Option<Param<Tensor<1>>>,
    /// `f`.
    pub in_features: usize,
    /// `o`.
    pub out_features: usize,
    /// Whether the sum is divided by the neighbour count.
    pub normalize: bool,
}

impl ContinuousConvConfig {
    /// Builds the layer.
    pub fn init(&self, device: &Device) -> ContinuousConv {
        assert!(self.in_features > 0, "in_features must be positive, got {}", self.in_features);
        assert!(self.out_features > 0, "out_features must be positive, got {}", self.out_features);
        assert!(self.position_dim > 0, "position_dim must be positive, got {}", self.position_dim);
        let (kernel_out, weight) = match self.form {
            KernelForm::Separable => {
                (self.out_features, Some(LinearConfig::new(self.in_features, self.out_features).with_bias(false).init(device)))
            }
            KernelForm::Full => (self.in_features * self.out_features, None),
        };
        let kernel = KernelMlpConfig::new(self.position_dim, self.kernel_hidden.clone(), kernel_out)
            .with_activation(self.kernel_activation)
            .init(device);
        let bias = self.bias.then(|| Initializer::Zeros.init([self.out_features], device));
        ContinuousConv { kernel, weight, bias, in_features: self.in_features, out_features: self.out_features, normalize: self.normalize }
    }
}

impl ContinuousConv {
    /// The kernel form of this layer.
    pub fn form(&self) -> KernelForm {
        if self.weight.is_some() { KernelForm::Separable } else { KernelForm::Full }
    }

    /// Convolves support features onto the output points.
    ///
    /// Several clouds are batched by concatenation: `neighbors` holds global indices that never
    /// cross clouds, so nothing mixes.
    ///
    /// # Shapes
    /// - features: `[n, f]`, on the support points
    /// - support: `[n, d]`, support positions `x_j`
    /// - queries: `[m, d]`, output positions `y_i`
    /// - neighbors: `[m, k]` indices into the `n` support points (and their mask)
    /// - output: `[m, o]`
    pub fn forward(&self, features: Tensor<2>, support: Tensor<2>, queries: Tensor<2>, neighbors: &NeighborTensors) -> Tensor<2> {
        let [m, k] = neighbors.dims();
        let [_, f] = features.dims();
        let [_, d] = support.dims();
        assert_eq!(f, self.in_features, "features have {f} channels, the layer expects {}", self.in_features);
        assert_eq!(queries.dims(), [m, d], "queries must be [m = {m}, d = {d}]");
        let o = self.out_features;

        // y_i - x_j for every slot: [m * k, d].
        let relative = queries.unsqueeze_dim::<3>(1).expand([m, k, d]).reshape([m * k, d]) - neighbors.gather_rows(support);
        let kernel = self.kernel.forward(relative);

        // Per-slot contributions: [m * k, o].
        let contributions = match &self.weight {
            Some(weight) => neighbors.gather_rows(weight.forward(features)) * kernel,
            None => {
                let gathered = neighbors.gather_rows(features).reshape([m * k, 1, f]);
                gathered.matmul(kernel.reshape([m * k, f, o])).reshape([m * k, o])
            }
        };
        let contributions = match &neighbors.mask {
            Some(mask) => contributions * mask.clone().reshape([m * k, 1]),
            None => contributions,
        };
        let mut output = contributions.reshape([m, k, o]).sum_dim(1).reshape([m, o]);
        if self.normalize {
            output = output * neighbors.inverse_count.clone();
        }
        match &self.bias {
            Some(bias) => add_row_bias(output, bias.val()),
            None => output,
        }
    }
}
