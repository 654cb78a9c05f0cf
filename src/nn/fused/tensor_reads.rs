//! CPU backends' tensors read into host vectors for the host kernels.

use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{Backend, DType, TensorMetadata};
use burn::tensor::try_read_sync;
use rayon::prelude::*;

/// The two dimensions of a matrix (panics naming `what` for another rank).
pub(super) fn dims2<T: TensorMetadata>(t: &T, what: &str) -> [usize; 2] {
    let shape = t.shape();
    assert_eq!(shape.num_dims(), 2, "{what} must be a matrix, got shape {shape:?}");
    shape.dims::<2>()
}

/// A CPU backend's float tensor as f32 values.
pub(super) fn read_floats<B: Backend>(t: FloatTensor<B>) -> Vec<f32> {
    let data = try_read_sync(B::float_into_data(t)).expect("CPU backends read synchronously").expect("reading a CPU tensor cannot fail");
    data.convert::<f32>().try_into_vec::<f32>().expect("converted to f32")
}

/// Support indices as `u32`, each checked to be in `0..n`.
pub(super) fn read_indices<B: Backend>(t: IntTensor<B>, n: usize) -> Vec<u32> {
    let data = try_read_sync(B::int_into_data(t)).expect("CPU backends read synchronously").expect("reading a CPU tensor cannot fail");
    let check = |x: i64| -> u32 {
        assert!(x >= 0 && (x as usize) < n, "neighbour index {x} is outside the {n} support points");
        x as u32
    };
    // In parallel: a lidar frame's table has millions of entries, converted once per layer.
    match data.dtype() {
        DType::I64 => data.as_slice::<i64>().expect("i64").par_iter().map(|&x| check(x)).collect(),
        DType::I32 => data.as_slice::<i32>().expect("i32").par_iter().map(|&x| check(x as i64)).collect(),
        _ => data.convert::<i64>().as_slice::<i64>().expect("i64").par_iter().map(|&x| check(x)).collect(),
    }
}
