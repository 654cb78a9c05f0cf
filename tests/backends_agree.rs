//! Forward values and gradients agree across flex, ndarray and wgpu, including a case with more
//! than 2^16 neighbour entries (where a wgpu scatter path is known to have summed wrongly).
//!
//! Tolerance: `max |a - b| <= 2e-4 * max(1, max |a|)` against flex; f32 sums in different
//! orders differ at about 1e-6 relative per term, far below this.

mod common;

use burn::module::Module;
use burn::tensor::Tensor;
use common::{assert_close, host, tensor2, test_devices};
use pccn::DeviceChoice;
use pccn::geometry::{CloudBatch, NeighborWindow, search_neighbors};
use pccn::nn::{ContinuousConv, ContinuousConvConfig, KernelForm, NeighborTensors};
use pccn::rng::SplitMix64;

/// Output, feature gradient and every parameter gradient, flattened, in a fixed order.
fn evaluate(
    layer: &ContinuousConv,
    device: DeviceChoice,
    features: &[f32],
    coords: &[f32],
    found: &pccn::geometry::Neighborhood,
    f: usize,
) -> Vec<(String, Vec<f32>)> {
    let dev = device.autodiff_device();
    let layer = layer.clone().fork(&dev);
    let n = coords.len() / 3;
    let positions = tensor2(coords.to_vec(), n, 3, &dev);
    let neighbors = NeighborTensors::new(found, &dev);
    let input = tensor2(features.to_vec(), n, f, &dev).require_grad();
    let out = layer.forward(input.clone(), positions.clone(), positions, &neighbors);
    let grads = (out.clone() * out.clone()).sum().div_scalar(2.0).backward();

    let mut results = vec![("output".to_string(), host(out)), ("grad features".into(), host(input.grad(&grads).unwrap()))];
    for (i, linear) in layer.kernel.layers.iter().enumerate() {
        results.push((format!("grad kernel.{i}.weight"), host(linear.weight.val().grad(&grads).unwrap())));
        let bias: Tensor<1> = linear.bias.as_ref().unwrap().val();
        results.push((format!("grad kernel.{i}.bias"), host(bias.grad(&grads).unwrap())));
    }
    if let Some(linear) = &layer.weight {
        results.push(("grad weight".into(), host(linear.weight.val().grad(&grads).unwrap())));
    }
    if let Some(bias) = &layer.bias {
        results.push(("grad bias".into(), host(bias.val().grad(&grads).unwrap())));
    }
    results
}

fn check_agreement(points: usize, window: NeighborWindow, form: KernelForm, f: usize, o: usize) {
    let mut rng = SplitMix64::new(31);
    let coords = rng.uniform_vec(points * 3, 0.0, 4.0);
    let features = rng.normal_vec(points * f);
    let half = points / 2;
    let cloud = CloudBatch { coords: coords.clone(), dim: 3, offsets: vec![0, half, points] };
    let found = search_neighbors(&cloud, &cloud, window).unwrap();

    let reference_device = DeviceChoice::FLEX.autodiff_device();
    reference_device.seed(3);
    let layer = ContinuousConvConfig::new(f, o).with_kernel_hidden(vec![16]).with_form(form).init(&reference_device);

    let reference = evaluate(&layer, DeviceChoice::FLEX, &features, &coords, &found, f);
    for device in test_devices().into_iter().filter(|d| *d != DeviceChoice::FLEX) {
        let other = evaluate(&layer, device, &features, &coords, &found, f);
        for ((name, a), (_, b)) in reference.iter().zip(&other) {
            assert_close(&format!("{name}: flex vs {device} ({points} points, {window:?}, {form:?})"), a, b, 2e-4);
        }
    }
}

#[test]
fn backends_agree_on_a_masked_radius_window() {
    check_agreement(600, NeighborWindow::Radius { radius: 0.6, max_neighbors: 12 }, KernelForm::Separable, 8, 8);
}

#[test]
fn backends_agree_on_the_full_kernel() {
    check_agreement(300, NeighborWindow::Knn { k: 6 }, KernelForm::Full, 3, 4);
}

#[test]
fn backends_agree_beyond_65536_neighbour_entries() {
    // 4,500 points x 16 neighbours = 72,000 entries > 2^16.
    let (points, k) = (4_500, 16);
    assert!(points * k > 1 << 16);
    check_agreement(points, NeighborWindow::Knn { k }, KernelForm::Separable, 16, 16);
}

/// The long-axis helpers behind the layer, the pooling and the losses: values and gradients over
/// 100,000 rows (where wgpu's own `sum_dim` / `max_dim` along the rows reduce only part of them,
/// and its whole-tensor `sum` too when autotune picks the chained kernel).
#[test]
fn long_axis_bias_max_pool_and_sum_agree_beyond_65536_rows() {
    use pccn::nn::{add_row_bias, global_max_pool, sum_all};
    let (rows, c) = (100_000, 8);
    let mut rng = SplitMix64::new(41);
    let x = rng.normal_vec(rows * c);
    let upstream = rng.normal_vec(rows * c);
    let offsets = [0, 70_000, rows];
    let run = |device: DeviceChoice| {
        let dev = device.autodiff_device();
        let xt = tensor2(x.clone(), rows, c, &dev).require_grad();
        let bias = Tensor::<1>::zeros([c], &dev).require_grad();
        let shifted = add_row_bias(xt.clone(), bias.clone());
        let pooled = global_max_pool(shifted.clone(), &offsets);
        let loss = sum_all(shifted * tensor2(upstream.clone(), rows, c, &dev)) + pooled.clone().sum();
        let grads = loss.clone().backward();
        vec![host(pooled), host(loss), host(bias.grad(&grads).unwrap()), host(xt.grad(&grads).unwrap())]
    };
    let reference = run(DeviceChoice::FLEX);
    for device in test_devices().into_iter().filter(|d| *d != DeviceChoice::FLEX) {
        let other = run(device);
        for (name, (a, b)) in ["max pool", "sum", "bias gradient", "input gradient"].iter().zip(reference.iter().zip(&other)) {
            assert_close(&format!("{name}: flex vs {device} over {rows} rows"), a, b, 2e-4);
        }
    }
}

/// A training step of a residual block (fused continuous convolution, batch norm, projected
/// skip) over 100,352 points: the loss, the gradients of the input and of every parameter, and
/// the batch norm's updated running statistics agree with flex's on every backend (burn's own
/// batch norm reduces only about 65,534 of the rows on wgpu). Without ReLU (none after the norm,
/// tanh in the kernel MLP): values within float error of zero would flip a ReLU's mask on one
/// backend and not the other, and each flip moves a gradient by a whole upstream value (seen: 0.5
/// in beta's gradient of about 500).
#[test]
fn a_training_step_with_batch_norm_agrees_beyond_100000_points() {
    use pccn::nn::{ResidualBlock, ResidualBlockConfig};
    let (points, f, o, k) = (100_352, 4, 8, 4);
    let mut rng = SplitMix64::new(43);
    let coords = rng.uniform_vec(points * 3, 0.0, 4.0);
    let features = rng.normal_vec(points * f);
    let upstream = rng.normal_vec(points * o);
    let found = search_neighbors(&CloudBatch::single(coords.clone(), 3), &CloudBatch::single(coords.clone(), 3), NeighborWindow::Knn { k })
        .unwrap();
    let config = ResidualBlockConfig::new(
        ContinuousConvConfig::new(f, o).with_kernel_hidden(vec![8]).with_kernel_activation(pccn::nn::KernelActivation::Tanh),
    )
    .with_relu(false);
    let reference_device = DeviceChoice::FLEX.autodiff_device();
    reference_device.seed(5);
    let pristine = config.init(&reference_device);

    let run = |device: DeviceChoice| -> Vec<(String, Vec<f32>)> {
        // The same weights each time in a block of its own: a clone would share its running
        // statistics (burn's RunningState is shared between clones), so one run's update would
        // reach the next.
        let block = config.init(&reference_device).load_record(pristine.clone().into_record());
        let dev = device.autodiff_device();
        let block: ResidualBlock = block.fork(&dev);
        let positions = tensor2(coords.clone(), points, 3, &dev);
        let neighbors = NeighborTensors::new(&found, &dev);
        let input = tensor2(features.clone(), points, f, &dev).require_grad();
        let out = block.forward(input.clone(), positions, &neighbors);
        // `sum_all`, not `sum`: wgpu's own sum over these 802,816 values can be wrong (long_axis).
        let loss = pccn::nn::sum_all(out * tensor2(upstream.clone(), points, o, &dev));
        let grads = loss.clone().backward();
        let mut results = vec![
            ("loss".to_string(), host(loss.reshape([1]))),
            ("grad input".into(), host(input.grad(&grads).unwrap())),
            ("grad conv weight".into(), host(block.conv.weight.as_ref().unwrap().weight.val().grad(&grads).unwrap())),
            ("grad skip projection".into(), host(block.projection.as_ref().unwrap().weight.val().grad(&grads).unwrap())),
        ];
        for (i, linear) in block.conv.kernel.layers.iter().enumerate() {
            results.push((format!("grad kernel.{i}.weight"), host(linear.weight.val().grad(&grads).unwrap())));
        }
        let norm = block.norm.as_ref().unwrap();
        results.push(("grad norm gamma".into(), host(norm.gamma.val().grad(&grads).unwrap())));
        results.push(("grad norm beta".into(), host(norm.beta.val().grad(&grads).unwrap())));
        results.push(("running mean".into(), host(norm.running_mean.value_sync())));
        results.push(("running variance".into(), host(norm.running_var.value_sync())));
        results
    };
    let reference = run(DeviceChoice::FLEX);
    for device in test_devices().into_iter().filter(|d| *d != DeviceChoice::FLEX) {
        let other = run(device);
        for ((name, a), (_, b)) in reference.iter().zip(&other) {
            // The kernel's first layer sums its weight gradient over all 401,408 neighbour
            // entries, and the CubeCL kernel sums in another order than flex: 3.5e-4 relative
            // here, with or without the batch norm (1.6e-3 in a 40 m cube). Everything the
            // batch norm touches is held to 2e-4.
            let tolerance = if name == "grad kernel.0.weight" { 1e-3 } else { 2e-4 };
            assert_close(&format!("{name}: flex vs {device} over {points} points"), a, b, tolerance);
        }
    }
}
