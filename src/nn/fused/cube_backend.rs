//! [`FusedConvBackend`] on burn's CubeCL backend (wgpu here; CUDA and the other CubeCL
//! runtimes through the same code): launches the kernels of [`super::cube_kernels`].
//!
//! The backward pass gathers each support point's incoming edges from a transposed neighbour
//! table built on the host from the indices (one read-back of `[m, k]` integers per backward
//! call), so no kernel needs a float atomic.

use burn::backend::ops::IntTensorOps;
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{DType, IntDType, Shape};
use burn_cubecl::CubeBackend;
use burn_cubecl::kernel::into_contiguous;
use burn_cubecl::ops::numeric::empty_device_dtype;
use burn_cubecl::tensor::CubeTensor;
use cubecl::calculate_cube_count_elemwise;
use cubecl::prelude::*;

use super::cube_kernels::{
    forward_kernel, grad_kernel_weight_partial_kernel, grad_projected_kernel, grad_query_kernel, grad_support_kernel,
    sum_kernel_weight_partials_kernel,
};
use super::extension::{CallShape, FusedConvBackend, FusedConvGradients, call_shape};
use super::tensor_reads::{dims2, read_indices};

/// Output rows per block of the kernel-weight gradient's partial sums.
const ROWS_PER_BLOCK: usize = 64;

/// The sizes and options of one call.
#[derive(Clone, Copy, Debug)]
struct CubeProblem {
    m: usize,
    n: usize,
    k: usize,
    h: usize,
    o: usize,
    row_weights: bool,
    tanh: bool,
}

/// The float inputs, contiguous f32, and the indices as contiguous i32.
struct CubeInputs {
    query_terms: CubeTensor,
    support_terms: CubeTensor,
    projected: CubeTensor,
    w1: CubeTensor,
    b1: CubeTensor,
    indices: CubeTensor,
    weights: CubeTensor,
    problem: CubeProblem,
}

fn contiguous_f32(t: CubeTensor, what: &str) -> CubeTensor {
    assert_eq!(t.dtype, DType::F32, "the fused convolution's wgpu kernel reads f32 {what}, got {:?}", t.dtype);
    into_contiguous(t)
}

fn contiguous_i32(t: CubeTensor) -> CubeTensor {
    let t = if t.dtype == DType::I32 { t } else { CubeBackend::int_cast(t, IntDType::I32) };
    into_contiguous(t)
}

#[allow(clippy::too_many_arguments)]
fn prepare(
    query_terms: CubeTensor,
    support_terms: CubeTensor,
    projected: CubeTensor,
    w1: CubeTensor,
    b1: CubeTensor,
    indices: CubeTensor,
    weights: CubeTensor,
    tanh: bool,
) -> CubeInputs {
    let CallShape { m, n, k, h, o, row_weights } = call_shape(&query_terms, &support_terms, &projected, &w1, &b1, &indices, &weights);
    CubeInputs {
        query_terms: contiguous_f32(query_terms, "query terms"),
        support_terms: contiguous_f32(support_terms, "support terms"),
        projected: contiguous_f32(projected, "projected features"),
        w1: contiguous_f32(w1, "kernel weights"),
        b1: contiguous_f32(b1, "kernel biases"),
        indices: contiguous_i32(indices),
        weights: contiguous_f32(weights, "weights"),
        problem: CubeProblem { m, n, k, h, o, row_weights, tanh },
    }
}

/// A kernel argument reading all of `t`.
fn arg(t: &CubeTensor) -> BufferArg {
    // SAFETY: the length is the tensor's own element count, and `t` is contiguous.
    unsafe { BufferArg::from_raw_parts(t.handle.clone(), t.meta.shape().num_elements()) }
}

/// A new f32 tensor of `shape` on `like`'s device.
fn empty_like(like: &CubeTensor, shape: Vec<usize>) -> CubeTensor {
    empty_device_dtype(like.client.clone(), like.device.clone(), Shape::from(shape), DType::F32)
}

/// Cube count and size for one thread per element.
fn grid(t: &CubeTensor, elements: usize) -> (CubeCount, CubeDim) {
    let dim = CubeDim::new(&t.client, elements);
    (calculate_cube_count_elemwise(&t.client, elements, dim), dim)
}

/// An i32 tensor of `values` on `like`'s device.
fn upload_i32(like: &CubeTensor, values: &[i32]) -> CubeTensor {
    let handle = like.client.create_from_slice(i32::as_bytes(values));
    CubeTensor::new_contiguous(like.client.clone(), like.device.clone(), Shape::from(vec![values.len()]), handle, DType::I32)
}

/// Every support point's incoming edges: `offsets` `[n + 1]` and the flat slots `i * k + s`
/// grouped by support point (a counting sort of the neighbour table).
fn transpose_neighbors(indices: &[u32], n: usize) -> (Vec<i32>, Vec<i32>) {
    let mut offsets = vec![0i32; n + 1];
    for &j in indices {
        offsets[j as usize + 1] += 1;
    }
    for j in 0..n {
        offsets[j + 1] += offsets[j];
    }
    let mut next: Vec<i32> = offsets[..n].to_vec();
    let mut edges = vec![0i32; indices.len()];
    for (slot, &j) in indices.iter().enumerate() {
        let at = &mut next[j as usize];
        edges[*at as usize] = slot as i32;
        *at += 1;
    }
    (offsets, edges)
}

fn launch_forward(x: &CubeInputs) -> CubeTensor {
    let p = x.problem;
    let output = empty_like(&x.query_terms, vec![p.m, p.o]);
    let elements = p.m * p.o;
    if elements == 0 {
        return output;
    }
    let (count, dim) = grid(&output, elements);
    forward_kernel::launch(
        &output.client,
        count,
        dim,
        arg(&x.query_terms),
        arg(&x.support_terms),
        arg(&x.projected),
        arg(&x.w1),
        arg(&x.b1),
        arg(&x.indices),
        arg(&x.weights),
        arg(&output),
        p.h,
        p.o,
        p.k,
        p.row_weights,
        p.tanh,
    );
    output
}

/// Gradients for (query terms, support terms, projected, w1, b1).
fn launch_backward(x: &CubeInputs, host_indices: &[u32], grad_out: CubeTensor) -> [CubeTensor; 5] {
    let p = x.problem;
    let grad_out = contiguous_f32(grad_out, "output gradient");
    assert_eq!(dims2(&grad_out, "output gradient"), [p.m, p.o], "the output gradient must be [m, o]");
    let like = &x.query_terms;
    let d_query = empty_like(like, vec![p.m, p.h]);
    let d_support = empty_like(like, vec![p.n, p.h]);
    let d_projected = empty_like(like, vec![p.n, p.o]);
    let d_w1 = empty_like(like, vec![p.h, p.o]);
    let d_b1 = empty_like(like, vec![p.o]);

    let (offsets, edges) = transpose_neighbors(host_indices, p.n);
    let offsets = upload_i32(like, &offsets);
    let edges = upload_i32(like, &edges);

    if p.m * p.h > 0 {
        let (count, dim) = grid(like, p.m * p.h);
        grad_query_kernel::launch(
            &like.client,
            count,
            dim,
            arg(&x.query_terms),
            arg(&x.support_terms),
            arg(&x.projected),
            arg(&x.w1),
            arg(&x.indices),
            arg(&x.weights),
            arg(&grad_out),
            arg(&d_query),
            p.h,
            p.o,
            p.k,
            p.row_weights,
            p.tanh,
        );
    }
    if p.n * p.h > 0 {
        let (count, dim) = grid(like, p.n * p.h);
        grad_support_kernel::launch(
            &like.client,
            count,
            dim,
            arg(&x.query_terms),
            arg(&x.support_terms),
            arg(&x.projected),
            arg(&x.w1),
            arg(&x.weights),
            arg(&grad_out),
            arg(&offsets),
            arg(&edges),
            arg(&d_support),
            p.h,
            p.o,
            p.k,
            p.row_weights,
            p.tanh,
        );
    }
    if p.n * p.o > 0 {
        let (count, dim) = grid(like, p.n * p.o);
        grad_projected_kernel::launch(
            &like.client,
            count,
            dim,
            arg(&x.query_terms),
            arg(&x.support_terms),
            arg(&x.w1),
            arg(&x.b1),
            arg(&x.weights),
            arg(&grad_out),
            arg(&offsets),
            arg(&edges),
            arg(&d_projected),
            p.h,
            p.o,
            p.k,
            p.row_weights,
            p.tanh,
        );
    }
    if p.o > 0 {
        let blocks = p.m.div_ceil(ROWS_PER_BLOCK).max(1);
        let partial = empty_like(like, vec![blocks, p.h + 1, p.o]);
        let (count, dim) = grid(like, blocks * (p.h + 1) * p.o);
        grad_kernel_weight_partial_kernel::launch(
            &like.client,
            count,
            dim,
            arg(&x.query_terms),
            arg(&x.support_terms),
            arg(&x.projected),
            arg(&x.indices),
            arg(&x.weights),
            arg(&grad_out),
            arg(&partial),
            p.h,
            p.o,
            p.k,
            ROWS_PER_BLOCK,
            p.row_weights,
            p.tanh,
        );
        let (count, dim) = grid(like, (p.h + 1) * p.o);
        sum_kernel_weight_partials_kernel::launch(&like.client, count, dim, arg(&partial), arg(&d_w1), arg(&d_b1), p.h, p.o);
    }
    [d_query, d_support, d_projected, d_w1, d_b1]
}

impl FusedConvBackend for CubeBackend {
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
        launch_forward(&prepare(query_terms, support_terms, projected, w1, b1, indices, weights, tanh))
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
        let inputs = prepare(query_terms, support_terms, projected, w1, b1, indices, weights, tanh);
        let host_indices = read_indices::<Self>(inputs.indices.clone(), inputs.problem.n);
        let [query_terms, support_terms, projected, w1, b1] = launch_backward(&inputs, &host_indices, grad_out);
        FusedConvGradients { query_terms, support_terms, projected, w1, b1 }
    }
}

#[cfg(test)]
mod tests {
    use super::transpose_neighbors;

    #[test]
    fn transposed_table_lists_every_slot_under_its_support_point() {
        // m = 3, k = 2, n = 4.
        let indices = [2u32, 0, 2, 3, 0, 2];
        let (offsets, edges) = transpose_neighbors(&indices, 4);
        assert_eq!(offsets, vec![0, 2, 2, 5, 6]);
        assert_eq!(edges, vec![1, 4, 0, 2, 5, 3]);
    }
}
