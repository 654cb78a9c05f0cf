//! The kernel function `g(y_i - x_j; theta)`: an MLP over continuous relative positions.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor, activation};
use serde::{Deserialize, Serialize};

use super::long_axis::linear_rows;

/// The non-linearity between the kernel MLP's layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum KernelActivation {
    /// `max(0, x)`. Our choice, the default: the paper does not name the kernel MLP's
    /// non-linearity.
    #[default]
    Relu,
    /// `tanh(x)`: smooth, for gradient checks and kernels that should be.
    Tanh,
}

impl KernelActivation {
    /// Applies the activation element-wise.
    pub fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            KernelActivation::Relu => activation::relu(x),
            KernelActivation::Tanh => activation::tanh(x),
        }
    }

    /// The name written into dumps for other frameworks.
    pub fn name(self) -> &'static str {
        match self {
            KernelActivation::Relu => "relu",
            KernelActivation::Tanh => "tanh",
        }
    }
}

/// Configuration of a [`KernelMlp`].
#[derive(Config, Debug)]
pub struct KernelMlpConfig {
    /// Dimension `d` of the relative positions (3 for xyz).
    pub input_dim: usize,
    /// Widths of the hidden layers, input side first.
    pub hidden: Vec<usize>,
    /// Width of the output (`o` for the separable form, `f * o` for the full one).
    pub output_dim: usize,
    /// Non-linearity after every hidden layer.
    #[config(default = "KernelActivation::Relu")]
    pub activation: KernelActivation,
}

/// `Linear -> act -> ... -> Linear`, mapping `[e, d]` relative positions to `[e, output_dim]`.
#[derive(Module, Debug)]
pub struct KernelMlp {
    /// The layers, input side first; weights `[in, out]`.
    pub layers: Vec<Linear>,
    /// Applied after every layer but the last.
    #[module(skip)]
    pub activation: KernelActivation,
}

impl KernelMlpConfig {
    /// Builds the MLP with burn's default (Kaiming-uniform) initialisation.
    pub fn init(&self, device: &Device) -> KernelMlp {
        assert!(self.input_dim > 0, "kernel MLP input_dim must be positive, got {}", self.input_dim);
        assert!(self.output_dim > 0, "kernel MLP output_dim must be positive, got {}", self.output_dim);
        assert!(self.hidden.iter().all(|&w| w > 0), "kernel MLP hidden widths must be positive, got {:?}", self.hidden);
        let widths: Vec<usize> = std::iter::once(self.input_dim).chain(self.hidden.iter().copied()).chain([self.output_dim]).collect();
        let layers = widths.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect();
        KernelMlp { layers, activation: self.activation }
    }
}

impl KernelMlp {
    /// Evaluates the kernel (through [`linear_rows`], so that the bias gradients stay right on
    /// wgpu for more than 2^16 rows).
    ///
    /// # Shapes
    /// - relative: `[e, d]`, one row per (output point, neighbour) pair
    /// - output: `[e, output_dim]`
    pub fn forward(&self, relative: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(relative, |x, (i, layer)| {
            let y = linear_rows(x, layer.weight.val(), layer.bias.as_ref().map(|b| b.val()));
            if i < last { self.activation.apply(y) } else { y }
        })
    }

    /// Layer widths, input first: `[d, hidden.., output_dim]`.
    pub fn widths(&self) -> Vec<usize> {
        let mut widths = vec![self.layers[0].weight.dims()[0]];
        widths.extend(self.layers.iter().map(|l| l.weight.dims()[1]));
        widths
    }
}
