//! Reductions over long axes that stay correct on every backend.
//!
//! On wgpu (seen on Mesa's lavapipe, burn 0.22.1), `sum_dim`, `mean_dim` and `max_dim` along an
//! axis of 65,535 or more elements reduce only about the first 65,534 of them; `matmul` with a
//! long inner dimension stays right. The whole-tensor `sum` is right or wrong by the kernel its
//! autotune picks: `sum_one_shot` sums everything, `sum_chained` reduces dimension by dimension
//! with the same faulty reduction (seen: 99.36 for 146.57 over 802,816 elements, in one run of
//! four with a fresh autotune cache). Autodiff reduces the gradient of a broadcast addition with
//! `sum_dim`, so a bias added to `[rows, o]` gets a wrong gradient there too. The helpers below
//! route around all three: bias via a matmul with a column of ones (its gradient is a matmul
//! too), long maxima in chunks, and whole sums in rows of at most [`SAFE_REDUCE_LEN`].

use burn::backend::DispatchDevice;
use burn::tensor::{Device, Tensor};

/// Longest axis any helper here hands to a backend reduction.
pub const SAFE_REDUCE_LEN: usize = 32_768;

/// Whether `device`'s backend reduces long axes correctly: the CPU backends (Flex, NdArray, with
/// or without autodiff) do, and there the workarounds below would only cost time.
pub(crate) fn reduces_long_axes(device: &Device) -> bool {
    #[allow(deprecated)]
    let cpu = matches!(device.clone().inner().as_dispatch(), DispatchDevice::Flex(_) | DispatchDevice::NdArray(_));
    cpu
}

/// `x + bias` on every row, with a gradient for `bias` that does not reduce along `rows` (on
/// backends where that reduction is wrong; a plain broadcast elsewhere).
///
/// # Shapes
/// - x: `[rows, o]`
/// - bias: `[o]`
/// - output: `[rows, o]`
pub fn add_row_bias(x: Tensor<2>, bias: Tensor<1>) -> Tensor<2> {
    let [rows, o] = x.dims();
    if rows < SAFE_REDUCE_LEN || reduces_long_axes(&x.device()) {
        return x + bias.unsqueeze_dim(0);
    }
    let ones = Tensor::<2>::ones([rows, 1], &x.device());
    x + ones.matmul(bias.reshape([1, o]))
}

/// `x @ weight + bias`, safe for any number of rows (see [`add_row_bias`]).
///
/// # Shapes
/// - x: `[rows, in]`, weight: `[in, out]`, bias: `[out]`, output: `[rows, out]`
pub fn linear_rows(x: Tensor<2>, weight: Tensor<2>, bias: Option<Tensor<1>>) -> Tensor<2> {
    let y = x.matmul(weight);
    match bias {
        Some(bias) => add_row_bias(y, bias),
        None => y,
    }
}

/// The sum of every element of `x`, no reduction along more than [`SAFE_REDUCE_LEN`] elements
/// (on backends where a longer one can be wrong; a plain `sum` elsewhere).
///
/// # Shapes
/// - x: any
/// - output: `[1]`
pub fn sum_all<const D: usize>(x: Tensor<D>) -> Tensor<1> {
    let len = x.shape().num_elements();
    if len <= SAFE_REDUCE_LEN || reduces_long_axes(&x.device()) {
        return x.sum();
    }
    sum_in_rows(x.reshape([len]), SAFE_REDUCE_LEN)
}

/// [`sum_all`]'s long path, on any backend: rows of `width` summed along the row, their sums
/// summed the same way, plus the tail; no reduction along more than `width` elements.
///
/// # Shapes
/// - flat: `[len]`
/// - output: `[1]`
fn sum_in_rows(flat: Tensor<1>, width: usize) -> Tensor<1> {
    let [len] = flat.dims();
    if len <= width {
        return flat.sum();
    }
    let rows = len / width;
    let body = rows * width;
    let row_sums = flat.clone().slice(0..body).reshape([rows, width]).sum_dim(1).reshape([rows]);
    let total = sum_in_rows(row_sums, width);
    if body == len { total } else { total + flat.slice(body..len).sum() }
}

/// Column-wise maximum over the rows, reducing at most [`SAFE_REDUCE_LEN`] rows at a time.
///
/// # Shapes
/// - x: `[rows, c]` (rows > 0)
/// - output: `[1, c]`
pub fn max_over_rows(x: Tensor<2>) -> Tensor<2> {
    let [rows, c] = x.dims();
    if rows <= SAFE_REDUCE_LEN {
        return x.max_dim(0);
    }
    let partial: Vec<Tensor<2>> = (0..rows)
        .step_by(SAFE_REDUCE_LEN)
        .map(|start| x.clone().slice([start..(start + SAFE_REDUCE_LEN).min(rows), 0..c]).max_dim(0))
        .collect();
    max_over_rows(Tensor::cat(partial, 0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    /// The sum in rows equals the exact sum (on flex, where a plain sum is right) for lengths
    /// with and without a tail, with rows of 10 so that the row sums need rows of their own.
    #[test]
    fn the_sum_in_rows_equals_the_exact_sum() {
        let device = Device::flex();
        for len in [7, 10, 95, 100, 1_234, 10_000] {
            let values: Vec<f32> = (0..len).map(|i| (i % 7) as f32 - 3.0 + (i % 3) as f32 * 0.5).collect();
            let exact: f64 = values.iter().map(|&v| v as f64).sum();
            let x = Tensor::<1>::from_data(TensorData::new(values, [len]), &device);
            let in_rows = sum_in_rows(x, 10).into_data().try_to_vec::<f32>().unwrap()[0] as f64;
            assert!((in_rows - exact).abs() < 1e-3, "{len} values: {in_rows} vs {exact}");
        }
    }
}
