//! [`ContinuousConv::forward_fused`]: the layer routed through the fused backend extension.

use burn::backend::{Dispatch, DispatchDevice};
use burn::tensor::{Device, Int, Tensor};

use super::extension::FusedConvBackend;
use super::rows_matmul::rows_matmul;
use crate::nn::{ContinuousConv, KernelActivation, NeighborTensors, add_row_bias};

/// Whether the fused kernel runs on `device`: Flex and NdArray (the host kernel) and the CubeCL
/// devices, wgpu among them (the CubeCL kernels), with or without autodiff.
pub fn fused_supported(device: &Device) -> bool {
    #[allow(deprecated)]
    let supported =
        matches!(device.clone().inner().as_dispatch(), DispatchDevice::Flex(_) | DispatchDevice::NdArray(_) | DispatchDevice::Cube(_));
    supported
}

/// The fused edge sum `h_i = sum_s w_is * (act(A_i - B_j) W1 + b1) ⊙ P_j`, `j = indices[i, s]`.
///
/// Differentiable in every float input but `weights`.
///
/// # Shapes
/// - query_terms `A`: `[m, h]`, support_terms `B`: `[n, h]`, projected `P`: `[n, o]`
/// - w1: `[h, o]`, b1: `[o]`, indices: `[m, k]`
/// - weights: `[m, k]` (per slot) or `[m, 1]` (per row)
/// - output: `[m, o]`
///
/// # Panics
/// On a device where [`fused_supported`] is false, on inconsistent shapes, or on an index
/// outside `0..n`.
#[allow(clippy::too_many_arguments)]
pub fn fused_edge_conv(
    query_terms: Tensor<2>,
    support_terms: Tensor<2>,
    projected: Tensor<2>,
    w1: Tensor<2>,
    b1: Tensor<1>,
    indices: Tensor<2, Int>,
    weights: Tensor<2>,
    activation: KernelActivation,
) -> Tensor<2> {
    let device = query_terms.device();
    assert!(fused_supported(&device), "the fused continuous convolution runs on flex, ndarray and CubeCL (wgpu) devices, not {device:?}");
    Tensor::from_dispatch(<Dispatch as FusedConvBackend>::fused_edge_conv(
        query_terms.into_dispatch(),
        support_terms.into_dispatch(),
        projected.into_dispatch(),
        w1.into_dispatch(),
        b1.into_dispatch(),
        indices.into_dispatch(),
        weights.into_dispatch(),
        activation == KernelActivation::Tanh,
    ))
}

impl ContinuousConv {
    /// Whether [`forward_fused`](Self::forward_fused) takes the fused path for this layer on
    /// `device`: the separable form with one hidden kernel layer, on a backend with a fused kernel
    /// ([`fused_supported`]).
    pub fn fuses_on(&self, device: &Device) -> bool {
        self.weight.is_some() && self.kernel.layers.len() == 2 && fused_supported(device)
    }

    /// The same result as [`forward`](Self::forward), through the fused kernel when
    /// [`fuses_on`](Self::fuses_on) the inputs' device (and through `forward` otherwise).
    ///
    /// The kernel's first layer is split into `A = y W0 + b0` `[m, h]` and `B = x W0` `[n, h]`
    /// and the separable projection `P = f W` `[n, o]` is computed once; the fused kernel then
    /// walks every output point's neighbours without storing anything per edge. Gradients flow
    /// to the features, both position sets and every parameter.
    ///
    /// # Shapes
    /// - features: `[n, f]`, support: `[n, d]`, queries: `[m, d]`
    /// - neighbors: `[m, k]`
    /// - output: `[m, o]`
    pub fn forward_fused(&self, features: Tensor<2>, support: Tensor<2>, queries: Tensor<2>, neighbors: &NeighborTensors) -> Tensor<2> {
        let device = features.device();
        if !self.fuses_on(&device) {
            return self.forward(features, support, queries, neighbors);
        }
        let [m, k] = neighbors.dims();
        let [n, f] = features.dims();
        let [n2, d] = support.dims();
        assert_eq!(f, self.in_features, "features have {f} channels, the layer expects {}", self.in_features);
        assert_eq!(n, n2, "features ({n} rows) and support positions ({n2} rows) must match");
        assert_eq!(queries.dims(), [m, d], "queries must be [m = {m}, d = {d}]");
        let o = self.out_features;
        let (first, second) = (&self.kernel.layers[0], &self.kernel.layers[1]);
        let weight = self.weight.as_ref().expect("fuses_on checked the separable form");

        // The projection first: the features are freed here unless the caller keeps them.
        let projected = rows_matmul(features, weight.weight.val());
        let w0 = first.weight.val();
        let query_terms = rows_matmul(queries, w0.clone());
        let query_terms = match &first.bias {
            Some(b0) => add_row_bias(query_terms, b0.val()),
            None => query_terms,
        };
        let support_terms = rows_matmul(support, w0);
        let b1 = match &second.bias {
            Some(b1) => b1.val(),
            None => Tensor::zeros([o], &device),
        };
        let weights = match (&neighbors.mask, self.normalize) {
            (Some(mask), true) => mask.clone() * neighbors.inverse_count.clone(),
            (Some(mask), false) => mask.clone(),
            (None, true) => neighbors.inverse_count.clone(),
            (None, false) => Tensor::ones([m, 1], &device),
        };
        debug_assert!(k > 0);
        let output = fused_edge_conv(
            query_terms,
            support_terms,
            projected,
            second.weight.val(),
            b1,
            neighbors.indices.clone(),
            weights,
            self.kernel.activation,
        );
        match &self.bias {
            Some(bias) => add_row_bias(output, bias.val()),
            None => output,
        }
    }
}
