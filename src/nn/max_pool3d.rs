//! 3D max pooling (ResNet's stem pool in 3D), which burn 0.22's tensor API has only in 1D and
//! 2D: a box's maximum is the maximum along z of the maxima over its xy squares, so a 2D pool
//! over x and y followed by a 1D pool along z is the 3D pool exactly, gradients included.

use burn::tensor::Tensor;
use burn::tensor::module::{max_pool1d, max_pool2d};
use burn::tensor::ops::MaxPoolOptions;

/// Cubic max pooling with padding that never wins (PyTorch's `max_pool3d(x, size, stride,
/// padding)`).
///
/// # Shapes
/// - volume: `[b, c, x, y, z]`
/// - output: `[b, c, x', y', z']`, `n' = (n + 2 padding - size) / stride + 1`
pub fn max_pool3d(volume: Tensor<5>, size: usize, stride: usize, padding: usize) -> Tensor<5> {
    let [b, c, x, y, z] = volume.dims();
    let planes = volume.permute([0, 4, 1, 2, 3]).reshape([b * z, c, x, y]);
    let options = MaxPoolOptions::new([size; 2]).with_stride([stride; 2]).with_padding([padding; 2]);
    let planes = max_pool2d(planes, options);
    let [_, _, xo, yo] = planes.dims();
    let columns = planes.reshape([b, z, c, xo, yo]).permute([0, 2, 3, 4, 1]).reshape([b, c * xo * yo, z]);
    let options = MaxPoolOptions::new([size]).with_stride([stride]).with_padding([padding]);
    let columns = max_pool1d(columns, options);
    let [_, _, zo] = columns.dims();
    columns.reshape([b, c, xo, yo, zo])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    /// The 3D pool computed box by box on the host.
    fn pool_by_hand(values: &[f32], dims: [usize; 5], size: usize, stride: usize, padding: usize) -> (Vec<f32>, [usize; 5]) {
        let [b, c, x, y, z] = dims;
        let out = |n: usize| (n + 2 * padding - size) / stride + 1;
        let (xo, yo, zo) = (out(x), out(y), out(z));
        let mut result = Vec::new();
        for bc in 0..b * c {
            for i in 0..xo {
                for j in 0..yo {
                    for k in 0..zo {
                        let mut best = f32::NEG_INFINITY;
                        for (di, dj, dk) in (0..size).flat_map(|a| (0..size).flat_map(move |b| (0..size).map(move |c| (a, b, c)))) {
                            let (p, q, r) = (i * stride + di, j * stride + dj, k * stride + dk);
                            if p < padding || q < padding || r < padding || p - padding >= x || q - padding >= y || r - padding >= z {
                                continue;
                            }
                            best = best.max(values[(((bc * x) + p - padding) * y + q - padding) * z + r - padding]);
                        }
                        result.push(best);
                    }
                }
            }
        }
        (result, [b, c, xo, yo, zo])
    }

    #[test]
    fn matches_the_box_maximum_with_resnets_stem_pool() {
        let device = Device::flex();
        let dims = [2, 3, 7, 6, 5];
        let count = dims.iter().product::<usize>();
        // Distinct values, negative ones included, so padding must not win and ties cannot hide a
        // wrong box.
        let values: Vec<f32> = (0..count).map(|i| ((i * 37) % count) as f32 - 100.0).collect();
        let volume = Tensor::<1>::from_floats(values.as_slice(), &device).reshape(dims);
        let got = max_pool3d(volume, 3, 2, 1);
        let (want, want_dims) = pool_by_hand(&values, dims, 3, 2, 1);
        assert_eq!(got.dims(), want_dims);
        assert_eq!(got.into_data().convert::<f32>().try_to_vec::<f32>().unwrap(), want);
    }
}
