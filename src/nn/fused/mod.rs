//! The fused continuous convolution: the same layer as [`ContinuousConv::forward`], computed
//! without materialising any per-edge tensor, as a burn backend extension with a hand-written
//! backward. See [`ContinuousConv::forward_fused`].
//!
//! [`ContinuousConv::forward`]: super::ContinuousConv::forward
//! [`ContinuousConv::forward_fused`]: super::ContinuousConv::forward_fused

// The kernels walk several arrays (activations, gradients, weights) by one slot or channel
// index; an iterator over one of them would hide that the others are indexed the same way.
#![allow(clippy::needless_range_loop)]

mod cube_backend;
mod cube_kernels;
mod edge_avx512;
mod edge_kernel;
mod edge_problem;
mod edge_simd;
mod extension;
mod flipped_units;
mod fused_conv;
mod host_kernel;
mod rows_matmul;
mod tensor_reads;

pub use edge_kernel::{edge_backward, edge_forward};
pub use edge_problem::{EdgeActivation, EdgeGradients, EdgeProblem};
pub use extension::{FusedConvBackend, FusedConvGradients};
pub use fused_conv::{fused_edge_conv, fused_supported};
pub use host_kernel::{
    FORCED_HOST_KERNELS, ForcedKernel, HostKernel, KernelTrace, force_host_kernel, kernel_trace, reset_kernel_trace, selected_host_kernel,
};
pub use rows_matmul::{RowsMatmulBackend, rows_matmul};
