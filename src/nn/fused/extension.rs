//! The fused edge convolution as a burn backend extension: a host (Rust + rayon) kernel for the
//! Flex and NdArray backends, CubeCL kernels for the CubeCL backend (wgpu; see
//! [`super::cube_backend`]), lazily recorded under Fusion, and a hand-written Autodiff backward
//! that recomputes the kernel MLP instead of storing it.

#![allow(deprecated)] // NdArray is deprecated in burn 0.22 but still supported here.

use std::borrow::Cow;

use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::fusion::custom::TensorSpec;
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{AutodiffBackend, Backend, ExtensionType, Flex, NdArray, Shape, TensorMetadata, backend_extension};
use burn::tensor::TensorData;
use rayon::prelude::*;

use super::edge_kernel::{edge_backward, edge_forward};
use super::edge_problem::{EdgeActivation, EdgeProblem};
use super::tensor_reads::{dims2, read_floats, read_indices};
use crate::profile::{Phase, timed};

/// The gradients of [`FusedConvBackend::fused_edge_conv_backward`], each shaped like its input.
#[derive(ExtensionType, Debug)]
#[extension_type(fusion)]
pub struct FusedConvGradients<B: Backend> {
    /// `[m, h]`.
    pub query_terms: FloatTensor<B>,
    /// `[n, h]`.
    pub support_terms: FloatTensor<B>,
    /// `[n, o]`.
    pub projected: FloatTensor<B>,
    /// `[h, o]`.
    pub w1: FloatTensor<B>,
    /// `[o]`.
    pub b1: FloatTensor<B>,
}

/// The fused separable continuous convolution (see `nn/fused/edge_kernel.rs` for the maths).
#[backend_extension(Flex, NdArray, Cube, Fusion, Autodiff)]
pub trait FusedConvBackend: Backend {
    /// `h_i = sum_s w_is * (act(A_i - B_j) W1 + b1) ⊙ P_j` with `j = indices[i, s]`.
    ///
    /// # Shapes
    /// - query_terms `A`: `[m, h]`, support_terms `B`: `[n, h]`, projected `P`: `[n, o]`
    /// - w1: `[h, o]`, b1: `[o]`
    /// - indices: `[m, k]` (int, each `< n`)
    /// - weights: `[m, k]` per slot or `[m, 1]` per row (a constant: no gradient)
    /// - tanh: the hidden activation is tanh (ReLU otherwise)
    /// - output: `[m, o]`
    #[allow(clippy::too_many_arguments)]
    #[fusion(dtype = query_terms, shape = output_shape(query_terms, projected))]
    fn fused_edge_conv(
        query_terms: FloatTensor<Self>,
        support_terms: FloatTensor<Self>,
        projected: FloatTensor<Self>,
        w1: FloatTensor<Self>,
        b1: FloatTensor<Self>,
        indices: IntTensor<Self>,
        weights: FloatTensor<Self>,
        tanh: bool,
    ) -> FloatTensor<Self>;

    /// The gradients of [`fused_edge_conv`](Self::fused_edge_conv)'s float inputs (all but
    /// `weights`) for the output gradient `grad_out` `[m, o]`, each shaped like its input.
    /// Itself not differentiable (no second derivatives).
    #[allow(clippy::too_many_arguments)]
    #[fusion(meta = gradient_specs)]
    fn fused_edge_conv_backward(
        query_terms: FloatTensor<Self>,
        support_terms: FloatTensor<Self>,
        projected: FloatTensor<Self>,
        w1: FloatTensor<Self>,
        b1: FloatTensor<Self>,
        indices: IntTensor<Self>,
        weights: FloatTensor<Self>,
        tanh: bool,
        grad_out: FloatTensor<Self>,
    ) -> FusedConvGradients<Self>;
}

/// The forward output's shape, `[m, o]`, for Fusion's lazy recording.
fn output_shape(query_terms: &Shape, projected: &Shape) -> Shape {
    Shape::from(vec![query_terms[0], projected[1]])
}

/// The backward outputs' shapes and types: those of the five differentiated inputs.
#[allow(clippy::too_many_arguments)]
fn gradient_specs(
    query_terms: &TensorSpec,
    support_terms: &TensorSpec,
    projected: &TensorSpec,
    w1: &TensorSpec,
    b1: &TensorSpec,
    _indices: &TensorSpec,
    _weights: &TensorSpec,
    _tanh: &bool,
    _grad_out: &TensorSpec,
) -> FusedConvGradientsMetadata {
    FusedConvGradientsMetadata {
        query_terms: query_terms.clone(),
        support_terms: support_terms.clone(),
        projected: projected.clone(),
        w1: w1.clone(),
        b1: b1.clone(),
    }
}

/// The host kernel on a CPU backend whose tensors read back synchronously.
macro_rules! host_fused_conv_backend {
    ($backend:ty) => {
        impl FusedConvBackend for $backend {
            fn fused_edge_conv(
                query_terms: FloatTensor<Self>,
                support_terms: FloatTensor<Self>,
                projected: FloatTensor<Self>,
                w1: FloatTensor<Self>,
                b1: FloatTensor<Self>,
                indices: IntTensor<Self>,
                weights: FloatTensor<Self>,
                tanh: bool,
            ) -> FloatTensor<Self> {
                host_forward::<Self>(&HostInputs { query_terms, support_terms, projected, w1, b1, indices, weights, tanh })
            }

            fn fused_edge_conv_backward(
                query_terms: FloatTensor<Self>,
                support_terms: FloatTensor<Self>,
                projected: FloatTensor<Self>,
                w1: FloatTensor<Self>,
                b1: FloatTensor<Self>,
                indices: IntTensor<Self>,
                weights: FloatTensor<Self>,
                tanh: bool,
                grad_out: FloatTensor<Self>,
            ) -> FusedConvGradients<Self> {
                let inputs = HostInputs { query_terms, support_terms, projected, w1, b1, indices, weights, tanh };
                host_backward::<Self>(&inputs, grad_out)
            }
        }
    };
}

host_fused_conv_backend!(Flex);
host_fused_conv_backend!(NdArray);

/// The inputs of one call, on backend `B`.
#[derive(Clone, Debug)]
struct HostInputs<B: Backend> {
    query_terms: FloatTensor<B>,
    support_terms: FloatTensor<B>,
    projected: FloatTensor<B>,
    w1: FloatTensor<B>,
    b1: FloatTensor<B>,
    indices: IntTensor<B>,
    weights: FloatTensor<B>,
    tanh: bool,
}

/// Host-memory views of a CPU backend's tensors: borrowed from the backend's own buffer where
/// it can be read in place (Flex), copied out otherwise (NdArray, or a strided Flex view).
trait HostTensors: Backend {
    /// The values of `t` as row-major f32.
    fn host_floats(t: &FloatTensor<Self>) -> Cow<'_, [f32]>;
    /// The values of `t` as `u32`, each checked to be in `0..n`.
    fn host_indices(t: &IntTensor<Self>, n: usize) -> Cow<'_, [u32]>;
}

impl HostTensors for Flex {
    fn host_floats(t: &FlexTensor) -> Cow<'_, [f32]> {
        match t.as_slice::<f32>() {
            Some(values) => Cow::Borrowed(values),
            None => Cow::Owned(read_floats::<Flex>(t.clone())),
        }
    }

    fn host_indices(t: &FlexTensor, n: usize) -> Cow<'_, [u32]> {
        match t.as_slice::<i32>() {
            Some(values) => {
                check_indices(values, n);
                // SAFETY: i32 and u32 have the same size and alignment, every bit pattern is a
                // valid u32, and the check above found every value in 0..n (so none negative).
                Cow::Borrowed(unsafe { std::slice::from_raw_parts(values.as_ptr() as *const u32, values.len()) })
            }
            None => Cow::Owned(read_indices::<Flex>(t.clone(), n)),
        }
    }
}

impl HostTensors for NdArray {
    fn host_floats(t: &FloatTensor<Self>) -> Cow<'_, [f32]> {
        Cow::Owned(read_floats::<NdArray>(t.clone()))
    }

    fn host_indices(t: &IntTensor<Self>, n: usize) -> Cow<'_, [u32]> {
        Cow::Owned(read_indices::<NdArray>(t.clone(), n))
    }
}

/// Panics naming the first index outside `0..n` (checked in parallel: a lidar frame's table
/// has millions of entries, checked once per layer).
fn check_indices(values: &[i32], n: usize) {
    // A negative index reads as a large unsigned one; counting (not finding) lets the loop
    // vectorise, and the first bad index is looked up only when there is one.
    // (Every i32 is below n = 2^31 or more: the limit stops there, where negatives start.)
    let limit = n.min(1 << 31) as u32;
    let outside = values.par_chunks(1 << 16).map(|chunk| chunk.iter().filter(|&&x| x as u32 >= limit).count()).sum::<usize>();
    if outside > 0 {
        let x = values.iter().find(|&&x| x < 0 || x as usize >= n).copied().unwrap_or_default();
        panic!("neighbour index {x} is outside the {n} support points");
    }
}

/// The inputs in host memory, with their sizes.
struct HostData<'a> {
    query_terms: Cow<'a, [f32]>,
    support_terms: Cow<'a, [f32]>,
    projected: Cow<'a, [f32]>,
    w1: Cow<'a, [f32]>,
    b1: Cow<'a, [f32]>,
    indices: Cow<'a, [u32]>,
    weights: Cow<'a, [f32]>,
    row_weights: bool,
    activation: EdgeActivation,
    dims: [usize; 5],
}

impl HostData<'_> {
    fn problem(&self) -> EdgeProblem<'_> {
        let [m, n, k, h, o] = self.dims;
        EdgeProblem {
            query_terms: &self.query_terms,
            support_terms: &self.support_terms,
            projected: &self.projected,
            w1: &self.w1,
            b1: &self.b1,
            indices: &self.indices,
            weights: &self.weights,
            row_weights: self.row_weights,
            activation: self.activation,
            m,
            n,
            k,
            h,
            o,
        }
    }
}

/// The sizes of one call, with whether the weights are one per row.
#[derive(Clone, Copy, Debug)]
pub(super) struct CallShape {
    pub m: usize,
    pub n: usize,
    pub k: usize,
    pub h: usize,
    pub o: usize,
    pub row_weights: bool,
}

/// Checks the inputs' shapes against each other (see [`FusedConvBackend::fused_edge_conv`]),
/// on any backend.
pub(super) fn call_shape(
    query_terms: &impl TensorMetadata,
    support_terms: &impl TensorMetadata,
    projected: &impl TensorMetadata,
    w1: &impl TensorMetadata,
    b1: &impl TensorMetadata,
    indices: &impl TensorMetadata,
    weights: &impl TensorMetadata,
) -> CallShape {
    let [m, h] = dims2(query_terms, "query terms");
    let [n, h2] = dims2(support_terms, "support terms");
    let [n2, o] = dims2(projected, "projected features");
    let [m2, k] = dims2(indices, "indices");
    let [m3, wk] = dims2(weights, "weights");
    assert!(h == h2 && n == n2 && m == m2 && m == m3, "fused conv: inconsistent sizes m = {m}, n = {n}, h = {h}");
    assert!(wk == k || wk == 1, "fused conv: weights must be [m, k] or [m, 1], got [{m3}, {wk}]");
    assert_eq!(dims2(w1, "kernel weight"), [h, o], "the kernel's second weight must be [h = {h}, o = {o}]");
    assert_eq!(b1.shape().num_elements(), o, "the kernel's second bias must be [o = {o}]");
    CallShape { m, n, k, h, o, row_weights: wk == 1 && k != 1 }
}

fn host_data<B: HostTensors>(inputs: &HostInputs<B>) -> HostData<'_> {
    let CallShape { m, n, k, h, o, row_weights } =
        call_shape(&inputs.query_terms, &inputs.support_terms, &inputs.projected, &inputs.w1, &inputs.b1, &inputs.indices, &inputs.weights);
    let indices = timed(Phase::FusedIndicesToHost, || B::host_indices(&inputs.indices, n));
    timed(Phase::FusedInputsToHost, || HostData {
        query_terms: B::host_floats(&inputs.query_terms),
        support_terms: B::host_floats(&inputs.support_terms),
        projected: B::host_floats(&inputs.projected),
        w1: B::host_floats(&inputs.w1),
        b1: B::host_floats(&inputs.b1),
        indices,
        weights: B::host_floats(&inputs.weights),
        row_weights,
        activation: if inputs.tanh { EdgeActivation::Tanh } else { EdgeActivation::Relu },
        dims: [m, n, k, h, o],
    })
}

fn upload<B: Backend>(values: Vec<f32>, shape: Vec<usize>, device: &B::Device) -> FloatTensor<B> {
    B::float_from_data(TensorData::new(values, shape), device)
}

/// Forward on a CPU backend.
fn host_forward<B: HostTensors>(inputs: &HostInputs<B>) -> FloatTensor<B> {
    let device = inputs.query_terms.device();
    let host = host_data(inputs);
    let [m, _, _, _, o] = host.dims;
    let out = timed(Phase::FusedForwardKernel, || edge_forward(&host.problem()));
    timed(Phase::FusedUpload, || upload::<B>(out, vec![m, o], &device))
}

/// Gradients for (query terms, support terms, projected, w1, b1) on a CPU backend.
fn host_backward<B: HostTensors>(inputs: &HostInputs<B>, grad: FloatTensor<B>) -> FusedConvGradients<B> {
    let device = inputs.query_terms.device();
    let host = host_data(inputs);
    let grad = timed(Phase::FusedInputsToHost, || B::host_floats(&grad));
    let [m, n, _, h, o] = host.dims;
    let g = timed(Phase::FusedBackwardKernel, || edge_backward(&host.problem(), &grad));
    timed(Phase::FusedUpload, || FusedConvGradients {
        query_terms: upload::<B>(g.query_terms, vec![m, h], &device),
        support_terms: upload::<B>(g.support_terms, vec![n, h], &device),
        projected: upload::<B>(g.projected, vec![n, o], &device),
        w1: upload::<B>(g.w1, vec![h, o], &device),
        b1: upload::<B>(g.b1, vec![o], &device),
    })
}

/// Backward of [`FusedConvBackend::fused_edge_conv`]: keeps only the (small) inputs and
/// recomputes every per-edge value.
#[derive(Debug)]
struct FusedEdgeConvBackward;

impl<B: Backend + FusedConvBackend> Backward<B, 5> for FusedEdgeConvBackward {
    type State = HostInputs<B>;

    fn backward(self, ops: Ops<Self::State, 5>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let grad = grads.consume::<B>(&ops.node);
        let x = ops.state;
        let g = B::fused_edge_conv_backward(x.query_terms, x.support_terms, x.projected, x.w1, x.b1, x.indices, x.weights, x.tanh, grad);
        let computed = [g.query_terms, g.support_terms, g.projected, g.w1, g.b1];
        for (parent, gradient) in ops.parents.into_iter().zip(computed) {
            if let Some(node) = parent {
                grads.register::<B>(node.id, gradient);
            }
        }
    }
}

impl<B: Backend + FusedConvBackend, C: CheckpointStrategy> FusedConvBackend for Autodiff<B, C> {
    fn fused_edge_conv(
        query_terms: FloatTensor<Self>,
        support_terms: FloatTensor<Self>,
        projected: FloatTensor<Self>,
        w1: FloatTensor<Self>,
        b1: FloatTensor<Self>,
        indices: IntTensor<Self>,
        weights: FloatTensor<Self>,
        tanh: bool,
    ) -> FloatTensor<Self> {
        let nodes = [query_terms.node(), support_terms.node(), projected.node(), w1.node(), b1.node()];
        let weights = weights.into_primitive();
        match FusedEdgeConvBackward.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let state = HostInputs::<B> {
                    query_terms: query_terms.primitive().clone(),
                    support_terms: support_terms.primitive().clone(),
                    projected: projected.primitive().clone(),
                    w1: w1.primitive().clone(),
                    b1: b1.primitive().clone(),
                    indices: indices.clone(),
                    weights: weights.clone(),
                    tanh,
                };
                let output = B::fused_edge_conv(
                    query_terms.into_primitive(),
                    support_terms.into_primitive(),
                    projected.into_primitive(),
                    w1.into_primitive(),
                    b1.into_primitive(),
                    indices,
                    weights,
                    tanh,
                );
                prep.finish(state, output)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::fused_edge_conv(
                query_terms.into_primitive(),
                support_terms.into_primitive(),
                projected.into_primitive(),
                w1.into_primitive(),
                b1.into_primitive(),
                indices,
                weights,
                tanh,
            )),
        }
    }

    fn fused_edge_conv_backward(
        query_terms: FloatTensor<Self>,
        support_terms: FloatTensor<Self>,
        projected: FloatTensor<Self>,
        w1: FloatTensor<Self>,
        b1: FloatTensor<Self>,
        indices: IntTensor<Self>,
        weights: FloatTensor<Self>,
        tanh: bool,
        grad_out: FloatTensor<Self>,
    ) -> FusedConvGradients<Self> {
        // Not tracked: the gradients come back as constants.
        let g = B::fused_edge_conv_backward(
            Self::inner(query_terms),
            Self::inner(support_terms),
            Self::inner(projected),
            Self::inner(w1),
            Self::inner(b1),
            indices,
            Self::inner(weights),
            tanh,
            Self::inner(grad_out),
        );
        FusedConvGradients {
            query_terms: Self::from_inner(g.query_terms),
            support_terms: Self::from_inner(g.support_terms),
            projected: Self::from_inner(g.projected),
            w1: Self::from_inner(g.w1),
            b1: Self::from_inner(g.b1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::check_indices;

    #[test]
    fn indices_inside_the_support_pass() {
        let values: Vec<i32> = (0..200_000).map(|x| x % 1000).collect();
        check_indices(&values, 1000);
        check_indices(&[], 0);
    }

    #[test]
    #[should_panic(expected = "neighbour index 1000 is outside the 1000 support points")]
    fn an_index_past_the_end_is_named() {
        let mut values: Vec<i32> = (0..200_000).map(|x| x % 1000).collect();
        values[150_001] = 1000;
        check_indices(&values, 1000);
    }

    #[test]
    #[should_panic(expected = "neighbour index -3 is outside the 1000 support points")]
    fn a_negative_index_is_named() {
        let mut values: Vec<i32> = (0..200_000).map(|x| x % 1000).collect();
        values[70_000] = -3;
        check_indices(&values, 1000);
    }
}
