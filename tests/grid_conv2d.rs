//! The paper's special case: on a regular 2D grid, a continuous convolution whose kernel takes
//! the values of a discrete 3x3 kernel at the 9 offsets is that discrete convolution.
//!
//! The kernel MLP is set by hand so that it is exact on the lattice: the first layer computes
//! `relu(±(u - p))` for each axis and offset `p in {-1, 0, 1}` (their sums are `|u - p|`), the
//! second `relu(1 - |dx - px| - |dy - py|)`, which is 1 at offset `(px, py)` and 0 at every
//! other lattice offset, and the last layer maps these 9 indicators to the 3x3 kernel's values.

mod common;

use burn::module::Param;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use common::{assert_close, host, tensor2};
use pccn::geometry::{CloudBatch, NeighborWindow, search_neighbors};
use pccn::nn::{ContinuousConv, ContinuousConvConfig, KernelForm, NeighborTensors};
use pccn::rng::SplitMix64;

const OFFSETS: [f32; 3] = [-1.0, 0.0, 1.0];

/// A full-form layer whose kernel equals `weight` (`[o, f, 3, 3]`, conv2d layout) on the lattice.
fn layer_from_discrete_kernel(weight: &[f32], f: usize, o: usize, bias: &[f32], device: &Device) -> ContinuousConv {
    let mut layer = ContinuousConvConfig::new(f, o)
        .with_position_dim(2)
        .with_kernel_hidden(vec![12, 9])
        .with_form(KernelForm::Full)
        .with_normalize(false)
        .init(device);

    // Layer 1, [2, 12]: unit (axis a, offset p, sign s) = relu(s * (u_a - p)).
    let mut w1 = vec![0.0; 2 * 12];
    let mut b1 = vec![0.0; 12];
    for a in 0..2 {
        for (pi, p) in OFFSETS.iter().enumerate() {
            for (si, s) in [1.0f32, -1.0].iter().enumerate() {
                let unit = a * 6 + pi * 2 + si;
                w1[a * 12 + unit] = *s;
                b1[unit] = -s * p;
            }
        }
    }
    // Layer 2, [12, 9]: unit (px, py) = relu(1 - |dx - px| - |dy - py|).
    let mut w2 = vec![0.0; 12 * 9];
    let b2 = vec![1.0; 9];
    for py in 0..3 {
        for px in 0..3 {
            let unit = py * 3 + px;
            for si in 0..2 {
                w2[(px * 2 + si) * 9 + unit] = -1.0; // x axis units
                w2[(6 + py * 2 + si) * 9 + unit] = -1.0; // y axis units
            }
        }
    }
    // Layer 3, [9, f * o]: indicator (px, py) -> G[fi, oi] at relative offset (dx, dy) = (px, py).
    // conv2d is a cross-correlation: the neighbour at relative offset (dx, dy) = y_i - x_j sits
    // at kernel tap (ky, kx) = (1 - dy, 1 - dx).
    let mut w3 = vec![0.0; 9 * f * o];
    for py in 0..3 {
        for px in 0..3 {
            let (ky, kx) = (2 - py, 2 - px);
            for fi in 0..f {
                for oi in 0..o {
                    w3[(py * 3 + px) * f * o + fi * o + oi] = weight[((oi * f + fi) * 3 + ky) * 3 + kx];
                }
            }
        }
    }
    let b3 = vec![0.0; f * o];
    for (i, (w, b, rows, cols)) in [(w1, b1, 2, 12), (w2, b2, 12, 9), (w3, b3, 9, f * o)].into_iter().enumerate() {
        layer.kernel.layers[i].weight = Param::from_tensor(tensor2(w, rows, cols, device));
        layer.kernel.layers[i].bias = Some(Param::from_tensor(Tensor::from_data(TensorData::new(b, [cols]), device)));
    }
    layer.bias = Some(Param::from_tensor(Tensor::from_data(TensorData::new(bias.to_vec(), [o]), device)));
    layer
}

#[test]
fn continuous_conv_on_a_grid_equals_conv2d() {
    let device = pccn::DeviceChoice::FLEX.device();
    let (images, f, o, h, w) = (2, 3, 4, 7, 9);
    let mut rng = SplitMix64::new(21);
    let weight = rng.normal_vec(o * f * 9);
    let bias = rng.normal_vec(o);
    let pixels = rng.normal_vec(images * f * h * w); // [images, f, h, w]

    // Two images as two clouds of h * w points at integer (x, y) = (column, row).
    let mut coords = Vec::new();
    let mut features = Vec::new();
    for image in 0..images {
        for row in 0..h {
            for col in 0..w {
                coords.extend([col as f32, row as f32]);
                features.extend((0..f).map(|fi| pixels[((image * f + fi) * h + row) * w + col]));
            }
        }
    }
    let n = images * h * w;
    let cloud = CloudBatch { coords: coords.clone(), dim: 2, offsets: vec![0, h * w, n] };
    // The 3x3 window: every lattice point within sqrt(2), at most 9; the image border leaves
    // fewer (conv2d's zero padding), which the mask accounts for.
    let found = search_neighbors(&cloud, &cloud, NeighborWindow::Radius { radius: 1.5, max_neighbors: 9 }).unwrap();
    assert_eq!(found.valid_count(0), 4, "a corner pixel has 4 neighbours in its 3x3 window");
    assert_eq!(found.valid_count(w + 1), 9);
    let neighbors = NeighborTensors::new(&found, &device);

    let layer = layer_from_discrete_kernel(&weight, f, o, &bias, &device);
    let positions = tensor2(coords, n, 2, &device);
    let continuous = host(layer.forward(tensor2(features, n, f, &device), positions.clone(), positions, &neighbors));

    let input = Tensor::<4>::from_data(TensorData::new(pixels, [images, f, h, w]), &device);
    let kernel = Tensor::<4>::from_data(TensorData::new(weight, [o, f, 3, 3]), &device);
    let bias_t = Tensor::<1>::from_data(TensorData::new(bias, [o]), &device);
    let discrete = conv2d(input, kernel, Some(bias_t), ConvOptions::new([1, 1], [1, 1], [1, 1], 1));
    // [images, o, h, w] -> point order [images * h * w, o]
    let discrete = host(discrete.permute([0, 2, 3, 1]).reshape([n, o]));
    assert_close("continuous conv vs conv2d", &discrete, &continuous, 1e-5);
}
