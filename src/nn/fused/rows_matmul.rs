//! `x W` for many rows against a small matrix (`[n, d] x [d, o]`, `d` and `o` a few dozen at
//! most): the three per-layer products of the fused convolution (`y W0`, `x W0`, `f W`). Flex
//! hands a matmul to the gemm crate, which takes about 2 ms for 16,384 x 32 outputs whatever
//! `d` is (3, 8 or 32: measured here, 2-core AMD EPYC); rows in parallel blocks against a `W`
//! held in cache take a fraction of that. Other backends use their own matmul (the trait's
//! default body), lazily recorded under Fusion; the Autodiff backward is written here.

#![allow(deprecated)] // NdArray is deprecated in burn 0.22 but still supported here.

use std::borrow::Cow;

use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, DType, Dispatch, Flex, NdArray, TensorMetadata, backend_extension};
use burn::tensor::{Tensor, TensorData};
use burn_cubecl::CubeBackend;
use rayon::prelude::*;

use super::host_kernel::{HostKernel, note_row_products, selected_host_kernel};
use super::tensor_reads::read_floats;
use crate::profile::{Phase, timed};

/// Rows per rayon task.
const ROWS_PER_TASK: usize = 512;

/// `x W` with many rows and a small `W`.
#[backend_extension(Flex, NdArray, Cube, Fusion, Autodiff)]
pub trait RowsMatmulBackend: Backend {
    /// `x W`.
    ///
    /// # Shapes
    /// - x: `[n, d]`, w: `[d, o]`
    /// - output: `[n, o]`
    #[fusion(default)]
    fn rows_matmul(x: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::float_matmul(x, w)
    }
}

impl RowsMatmulBackend for NdArray {}
impl RowsMatmulBackend for CubeBackend {}

impl RowsMatmulBackend for Flex {
    fn rows_matmul(x: FlexTensor, w: FlexTensor) -> FlexTensor {
        let ([n, d], [d2, o]) = (x.shape().dims::<2>(), w.shape().dims::<2>());
        assert_eq!(d, d2, "rows_matmul: x is [{n}, {d}] but w is [{d2}, {o}]");
        if x.dtype() != DType::F32 || w.dtype() != DType::F32 {
            return Flex::float_matmul(x, w);
        }
        let Some(xs) = x.as_slice::<f32>() else {
            // A strided view of many rows: burn's matmul reads it in place.
            return Flex::float_matmul(x, w);
        };
        // The small matrix is copied when it is a view (a transpose, in the backward pass).
        let ws: Cow<[f32]> = match w.as_slice::<f32>() {
            Some(ws) => Cow::Borrowed(ws),
            None => Cow::Owned(read_floats::<Flex>(w.clone())),
        };
        let device = x.device();
        timed(Phase::RowsMatmul, || Flex::float_from_data(TensorData::new(rows_times(xs, &ws, n, d, o), [n, o]), &device))
    }
}

/// `x W` on the host, `x` `[n, d]` and `w` `[d, o]` row-major.
pub(super) fn rows_times(x: &[f32], w: &[f32], n: usize, d: usize, o: usize) -> Vec<f32> {
    if o == 0 || d == 0 {
        return vec![0.0f32; n * o];
    }
    // Each task writes its own block (in cache, on its own core): the AVX2 code stores every
    // value, the plain loop adds into a block it zeroes first.
    let simd = selected_host_kernel() != HostKernel::Scalar && super::host_kernel::avx2_cpu() && matches!(o, 8 | 16 | 24 | 32);
    note_row_products(if simd { HostKernel::Avx2 } else { HostKernel::Scalar });
    let mut out = Vec::with_capacity(n * o);
    out.spare_capacity_mut()[..n * o].par_chunks_mut(ROWS_PER_TASK * o).enumerate().for_each(|(task, block)| {
        let first = task * ROWS_PER_TASK;
        let x_rows = &x[first * d..(first + block.len() / o) * d];
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: AVX2 and FMA are present; `rows_block_avx2` checks the shapes it reads and
            // writes every value of the block when it returns true.
            let done = unsafe {
                match o {
                    8 => rows_block_avx2::<1>(x_rows, w, d, block),
                    16 => rows_block_avx2::<2>(x_rows, w, d, block),
                    24 => rows_block_avx2::<3>(x_rows, w, d, block),
                    32 => rows_block_avx2::<4>(x_rows, w, d, block),
                    _ => false,
                }
            };
            if done {
                return;
            }
        }
        for value in block.iter_mut() {
            value.write(0.0);
        }
        // SAFETY: every element of the block was just written.
        let rows = unsafe { &mut *(block as *mut [std::mem::MaybeUninit<f32>] as *mut [f32]) };
        rows_block(x_rows, w, d, o, rows);
    });
    // SAFETY: the blocks cover all n o elements, and every block was written above.
    unsafe { out.set_len(n * o) };
    out
}

/// One block of rows, `out += x W` (`x` `[r, d]`, `out` `[r, o]`): the definition, left to
/// LLVM's vectoriser.
fn rows_block(x: &[f32], w: &[f32], d: usize, o: usize, out: &mut [f32]) {
    for (x_row, out_row) in x.chunks_exact(d).zip(out.chunks_exact_mut(o)) {
        for (t, &a) in x_row.iter().enumerate() {
            for (acc, &b) in out_row.iter_mut().zip(&w[t * o..(t + 1) * o]) {
                *acc += a * b;
            }
        }
    }
}

/// `x W` into a block of rows for `o = 8 N`, every value written (the block need not be
/// initialised): a row's `o` sums stay in `N` registers over the `d` terms (the plain loop loads
/// and stores them once per term), one fused multiply-add per term and register. Returns
/// `false` (nothing written) when the slices do not have these shapes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rows_block_avx2<const N: usize>(x: &[f32], w: &[f32], d: usize, out: &mut [std::mem::MaybeUninit<f32>]) -> bool {
    use std::arch::x86_64::*;
    let o = 8 * N;
    if !out.len().is_multiple_of(o) || x.len() != out.len() / o * d || w.len() < d * o {
        return false;
    }
    for (x_row, out_row) in x.chunks_exact(d).zip(out.chunks_exact_mut(o)) {
        let mut acc = [_mm256_setzero_ps(); N];
        for (t, &a) in x_row.iter().enumerate() {
            let a = _mm256_set1_ps(a);
            for (l, sum) in acc.iter_mut().enumerate() {
                // SAFETY: t < d and l < N, so 8 floats from (t o + 8 l) lie within w's d o.
                *sum = _mm256_fmadd_ps(a, unsafe { _mm256_loadu_ps(w.as_ptr().add(t * o + 8 * l)) }, *sum);
            }
        }
        for (l, sum) in acc.iter().enumerate() {
            // SAFETY: 8 l + 8 <= o, the row's length (MaybeUninit<f32> has f32's layout).
            unsafe { _mm256_storeu_ps((out_row.as_mut_ptr() as *mut f32).add(8 * l), *sum) };
        }
    }
    true
}

/// `x W` for a tensor of many rows and a small matrix, through [`RowsMatmulBackend`] on the
/// devices whose backends implement it (every backend pccn runs on); the same values as
/// `x.matmul(w)`, differentiable in both.
///
/// # Shapes
/// - x: `[n, d]`, w: `[d, o]`
/// - output: `[n, o]`
pub fn rows_matmul(x: Tensor<2>, w: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as RowsMatmulBackend>::rows_matmul(x.into_dispatch(), w.into_dispatch()))
}

/// Backward of [`RowsMatmulBackend::rows_matmul`]: `dx = g W^T` (through the op again) and
/// `dW = x^T g`.
#[derive(Debug)]
struct RowsMatmulBackward;

impl<B: Backend + RowsMatmulBackend> Backward<B, 2> for RowsMatmulBackward {
    type State = (FloatTensor<B>, FloatTensor<B>);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let grad = grads.consume::<B>(&ops.node);
        let (x, w) = ops.state;
        let [x_node, w_node] = ops.parents;
        if let Some(node) = w_node {
            grads.register::<B>(node.id, B::float_matmul(B::float_transpose(x), grad.clone()));
        }
        if let Some(node) = x_node {
            grads.register::<B>(node.id, B::rows_matmul(grad, B::float_transpose(w)));
        }
    }
}

impl<B: Backend + RowsMatmulBackend, C: CheckpointStrategy> RowsMatmulBackend for Autodiff<B, C> {
    fn rows_matmul(x: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        match RowsMatmulBackward.prepare::<C>([x.node(), w.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let state = (x.primitive().clone(), w.primitive().clone());
                prep.finish(state, B::rows_matmul(x.into_primitive(), w.into_primitive()))
            }
            OpsKind::UnTracked(prep) => prep.finish(B::rows_matmul(x.into_primitive(), w.into_primitive())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::DeviceChoice;
    use burn::tensor::Distribution;

    #[test]
    fn host_product_matches_matmul_in_values_and_gradients() {
        for choice in [DeviceChoice::FLEX, DeviceChoice::NDARRAY] {
            let device = choice.autodiff_device();
            for (n, d, o) in [(1000, 3, 32), (37, 32, 32), (5, 1, 7), (600, 32, 3), (700, 8, 16), (513, 5, 24)] {
                let x = Tensor::<2>::random([n, d], Distribution::Normal(0.0, 1.0), &device).require_grad();
                let w = Tensor::<2>::random([d, o], Distribution::Normal(0.0, 1.0), &device).require_grad();
                let weights = Tensor::<2>::random([n, o], Distribution::Normal(0.0, 1.0), &device);
                let fast = rows_matmul(x.clone(), w.clone());
                let slow = x.clone().matmul(w.clone());
                let close = |a: Tensor<2>, b: Tensor<2>, what: &str| {
                    let (a, b) = (a.into_data().to_vec::<f32>().unwrap(), b.into_data().to_vec::<f32>().unwrap());
                    for (u, v) in a.iter().zip(&b) {
                        assert!((u - v).abs() <= 1e-4 * (1.0 + v.abs()), "{what} ({n}, {d}, {o}, {choice}): {u} vs {v}");
                    }
                };
                close(fast.clone(), slow.clone(), "product");
                let g_fast = (fast * weights.clone()).sum().backward();
                let g_slow = (slow * weights).sum().backward();
                close(x.grad(&g_fast).unwrap(), x.grad(&g_slow).unwrap(), "dx");
                close(w.grad(&g_fast).unwrap(), w.grad(&g_slow).unwrap(), "dw");
            }
        }
    }

    #[test]
    fn host_rows_equal_the_product_at_every_width() {
        let mut rng = crate::rng::SplitMix64::new(17);
        // 1,025 rows: two full blocks of 512 and one row; widths with and without a vector path.
        for (d, o) in [(3, 8), (32, 16), (7, 24), (32, 32), (1, 32), (4, 40), (2, 5)] {
            let n = 1025;
            let (x, w) = (rng.normal_vec(n * d), rng.normal_vec(d * o));
            let out = rows_times(&x, &w, n, d, o);
            for r in 0..n {
                for c in 0..o {
                    let exact: f64 = (0..d).map(|t| x[r * d + t] as f64 * w[t * o + c] as f64).sum();
                    let got = out[r * o + c] as f64;
                    assert!(
                        (got - exact).abs() <= 1e-5 * (1.0 + exact.abs()),
                        "(d, o) = ({d}, {o}), row {r}, column {c}: {got} vs {exact}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_transposed_view_is_multiplied_too() {
        let device = DeviceChoice::FLEX.device();
        let x = Tensor::<2>::random([4, 6], Distribution::Default, &device);
        let w = Tensor::<2>::random([3, 4], Distribution::Default, &device);
        let fast = rows_matmul(x.clone().transpose(), w.clone().transpose()).into_data().to_vec::<f32>().unwrap();
        let slow = x.transpose().matmul(w.transpose()).into_data().to_vec::<f32>().unwrap();
        for (u, v) in fast.iter().zip(&slow) {
            assert!((u - v).abs() <= 1e-5, "{u} vs {v}");
        }
    }
}
