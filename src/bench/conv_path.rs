//! Which implementation of the continuous convolution a measurement runs.

use crate::nn::{ContinuousConv, NeighborTensors};
use burn::tensor::Tensor;

/// The fused kernel or the plain-tensor-op reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum ConvPath {
    // Plain sentences: clap prints these lines in `--help`.
    /// The fused kernel (ContinuousConv::forward_fused), or the reference where it does not apply.
    Fused,
    /// The plain tensor ops of ContinuousConv::forward.
    Reference,
}

impl ConvPath {
    /// The name written into the JSON line.
    pub fn name(self) -> &'static str {
        match self {
            ConvPath::Fused => "fused",
            ConvPath::Reference => "reference",
        }
    }

    /// Runs `conv` along this path.
    ///
    /// # Shapes
    /// - features `[n, f]`, support `[n, d]`, queries `[m, d]`, neighbors `[m, k]`, output `[m, o]`
    pub fn forward(
        self,
        conv: &ContinuousConv,
        features: Tensor<2>,
        support: Tensor<2>,
        queries: Tensor<2>,
        neighbors: &NeighborTensors,
    ) -> Tensor<2> {
        match self {
            ConvPath::Fused => conv.forward_fused(features, support, queries, neighbors),
            ConvPath::Reference => conv.forward(features, support, queries, neighbors),
        }
    }
}
