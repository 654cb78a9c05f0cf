//! The fused continuous convolution against the plain-tensor-op reference: forward and every
//! gradient (features, support and query positions, the separable weight, every kernel MLP
//! weight and bias, the output bias) on every backend, at more than 2^16 neighbour entries:
//! flex and ndarray against their own reference, wgpu (the CubeCL kernels) against flex's.

mod common;

use burn::module::Param;
use burn::tensor::{Device, Tensor, TensorData};
use common::{assert_close, host, tensor2};
use pccn::DeviceChoice;
use pccn::geometry::{CloudBatch, NeighborWindow, search_neighbors};
use pccn::nn::{ContinuousConv, ContinuousConvConfig, KernelActivation, NeighborTensors};
use pccn::rng::SplitMix64;

const D: usize = 3;

struct Case {
    features: Vec<f32>,
    support: Vec<f32>,
    queries: Vec<f32>,
    neighbors: NeighborTensors,
    probe: Vec<f32>,
    n: usize,
    m: usize,
    f: usize,
    o: usize,
}

/// Two clouds, output points distinct from the support points; `window` decides whether slots
/// are masked.
fn case(device: &Device, n: usize, m: usize, f: usize, o: usize, window: NeighborWindow) -> Case {
    let mut rng = SplitMix64::new(5);
    let support = rng.uniform_vec(n * D, 0.0, 4.0);
    let queries = rng.uniform_vec(m * D, 0.0, 4.0);
    let support_batch = CloudBatch { coords: support.clone(), dim: D, offsets: vec![0, n / 3, n] };
    let query_batch = CloudBatch { coords: queries.clone(), dim: D, offsets: vec![0, m / 2, m] };
    let found = search_neighbors(&support_batch, &query_batch, window).unwrap();
    Case {
        features: rng.normal_vec(n * f),
        support,
        queries,
        neighbors: NeighborTensors::new(&found, device),
        probe: rng.normal_vec(m * o),
        n,
        m,
        f,
        o,
    }
}

/// The layer of `config` with every parameter drawn from a fixed seed (not from the device's
/// generator, which tests running at the same time share).
fn seeded_layer(config: ContinuousConvConfig, device: &Device, seed: u64) -> ContinuousConv {
    let mut rng = SplitMix64::new(seed);
    let mut layer = config.init(device);
    let fill2 = |p: &mut Param<Tensor<2>>, rng: &mut SplitMix64| {
        let [a, b] = p.dims();
        let scale = 1.0 / (a as f32).sqrt();
        *p = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(a * b, -scale, scale), [a, b]), device));
    };
    if let Some(w) = layer.weight.as_mut() {
        fill2(&mut w.weight, &mut rng);
    }
    for l in layer.kernel.layers.iter_mut() {
        fill2(&mut l.weight, &mut rng);
        if let Some(b) = l.bias.as_mut() {
            let [o] = b.dims();
            *b = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(o, -0.5, 0.5), [o]), device));
        }
    }
    if let Some(b) = layer.bias.as_mut() {
        let [o] = b.dims();
        *b = Param::from_tensor(Tensor::from_data(TensorData::new(rng.uniform_vec(o, -0.5, 0.5), [o]), device));
    }
    layer
}

/// Output and gradients of `L = sum(output * probe)`, in a fixed order with names.
fn evaluate(layer: &ContinuousConv, c: &Case, device: &Device, fused: bool) -> Vec<(String, Vec<f32>)> {
    let features = tensor2(c.features.clone(), c.n, c.f, device).require_grad();
    let support = tensor2(c.support.clone(), c.n, D, device).require_grad();
    let queries = tensor2(c.queries.clone(), c.m, D, device).require_grad();
    let out = if fused {
        layer.forward_fused(features.clone(), support.clone(), queries.clone(), &c.neighbors)
    } else {
        layer.forward(features.clone(), support.clone(), queries.clone(), &c.neighbors)
    };
    let loss = (out.clone() * tensor2(c.probe.clone(), c.m, c.o, device)).sum();
    let grads = loss.backward();
    let g2 = |name: &str, t: &Tensor<2>| (name.to_string(), host(t.grad(&grads).expect(name)));
    let g1 = |name: &str, t: &Tensor<1>| (name.to_string(), host(t.grad(&grads).expect(name)));
    let mut results = vec![("output".to_string(), host(out))];
    results.push(g2("d features", &features));
    results.push(g2("d support", &support));
    results.push(g2("d queries", &queries));
    results.push(g2("d weight", &layer.weight.as_ref().unwrap().weight.val()));
    for (i, l) in layer.kernel.layers.iter().enumerate() {
        results.push(g2(&format!("d kernel weight {i}"), &l.weight.val()));
        results.push(g1(&format!("d kernel bias {i}"), &l.bias.as_ref().unwrap().val()));
    }
    if let Some(bias) = &layer.bias {
        results.push(g1("d bias", &bias.val()));
    }
    results
}

/// Sets the first kernel layer's bias to +20 on even hidden units and -20 on odd ones: every
/// pre-activation is then far from ReLU's kink, so two backends whose `A_i - B_j` round
/// differently cannot disagree on a unit's derivative. (Among the million pre-activations of
/// a case some land within one rounding error of 0; there the derivative legitimately depends
/// on the rounding.)
fn pin_hidden_units(layer: &mut ContinuousConv, device: &Device) {
    let bias = layer.kernel.layers[0].bias.as_mut().expect("kernel layers have biases");
    let [h] = bias.dims();
    let values: Vec<f32> = (0..h).map(|t| if t % 2 == 0 { 20.0 } else { -20.0 }).collect();
    *bias = Param::from_tensor(Tensor::from_data(TensorData::new(values, [h]), device));
}

/// The fused layer on `fused_on` against the reference layer on `reference_on`, same data and
/// parameters (with [`pin_hidden_units`] when `pinned`).
fn compare_on(
    reference_on: DeviceChoice,
    fused_on: DeviceChoice,
    activation: KernelActivation,
    window: NeighborWindow,
    normalize: bool,
    pinned: bool,
) {
    let (n, m, f, o) = (3000, 2800, 6, 32);
    let config = ContinuousConvConfig::new(f, o).with_kernel_hidden(vec![16]).with_kernel_activation(activation).with_normalize(normalize);
    let run = |choice: DeviceChoice, fused: bool| {
        let device = choice.autodiff_device();
        device.seed(3);
        let c = case(&device, n, m, f, o, window);
        assert!(c.neighbors.dims()[0] * c.neighbors.dims()[1] > 1 << 16, "the test needs more than 2^16 entries");
        let mut layer = seeded_layer(config.clone(), &device, 17);
        if pinned {
            pin_hidden_units(&mut layer, &device);
        }
        assert!(!fused || layer.fuses_on(&device), "{choice} has no fused kernel");
        evaluate(&layer, &c, &device, fused)
    };
    let reference = run(reference_on, false);
    let fused = run(fused_on, true);
    for ((name, want), (_, got)) in reference.iter().zip(&fused) {
        assert_close(&format!("{fused_on} fused vs {reference_on} reference, {activation:?} {name}"), want, got, 2e-4);
    }
}

/// The fused layer against the reference on one backend. ReLU cases are pinned
/// ([`pin_hidden_units`]): the fused path computes `A_i - B_j` where the reference computes
/// `(y_i - x_j) W0 + b0`, so a pre-activation within a rounding error of 0 may take either side
/// of the kink (it did once flex's products changed summation order); which units die per slot
/// is checked against a direct evaluation by the kernel's own unit tests.
fn compare(device_choice: DeviceChoice, activation: KernelActivation, window: NeighborWindow, normalize: bool) {
    compare_on(device_choice, device_choice, activation, window, normalize, activation == KernelActivation::Relu);
}

fn wgpu_tested() -> bool {
    common::test_devices().contains(&DeviceChoice::WGPU)
}

#[test]
fn fused_matches_the_reference_on_cpu_backends_knn() {
    for device in [DeviceChoice::FLEX, DeviceChoice::NDARRAY] {
        compare(device, KernelActivation::Relu, NeighborWindow::Knn { k: 24 }, true);
        compare(device, KernelActivation::Tanh, NeighborWindow::Knn { k: 24 }, false);
    }
}

#[test]
fn fused_matches_the_reference_with_masked_slots() {
    // A radius window leaves some slots empty; the mask and the 1/|S| normalisation apply.
    let window = NeighborWindow::Radius { radius: 0.55, max_neighbors: 24 };
    for device in [DeviceChoice::FLEX, DeviceChoice::NDARRAY] {
        compare(device, KernelActivation::Tanh, window, true);
        compare(device, KernelActivation::Relu, window, false);
    }
}

#[test]
fn fused_forward_without_autodiff_matches() {
    for choice in common::test_devices() {
        let device = choice.device();
        device.seed(1);
        let c = case(&device, 500, 400, 4, 8, NeighborWindow::Knn { k: 10 });
        let layer = ContinuousConvConfig::new(4, 8).init(&device);
        let support = tensor2(c.support.clone(), c.n, D, &device);
        let queries = tensor2(c.queries.clone(), c.m, D, &device);
        let features = tensor2(c.features.clone(), c.n, c.f, &device);
        let want = host(layer.forward(features.clone(), support.clone(), queries.clone(), &c.neighbors));
        let got = host(layer.forward_fused(features, support, queries, &c.neighbors));
        assert_close(&format!("{choice} inference"), &want, &got, 1e-5);
    }
}

#[test]
fn unsupported_layers_fall_back_to_the_reference() {
    let device = DeviceChoice::FLEX.device();
    let c = case(&device, 100, 80, 3, 4, NeighborWindow::Knn { k: 5 });
    // Two hidden kernel layers: not fused, same answer.
    let layer = ContinuousConvConfig::new(3, 4).with_kernel_hidden(vec![8, 8]).init(&device);
    assert!(!layer.fuses_on(&device));
    let support = tensor2(c.support.clone(), c.n, D, &device);
    let queries = tensor2(c.queries.clone(), c.m, D, &device);
    let features = tensor2(c.features.clone(), c.n, c.f, &device);
    let want = host(layer.forward(features.clone(), support.clone(), queries.clone(), &c.neighbors));
    let got = host(layer.forward_fused(features, support, queries, &c.neighbors));
    assert_eq!(want, got);
}

#[test]
fn fused_gradients_are_deterministic() {
    let window = NeighborWindow::Radius { radius: 0.55, max_neighbors: 24 };
    for choice in [DeviceChoice::FLEX, DeviceChoice::NDARRAY] {
        let device = choice.autodiff_device();
        device.seed(3);
        let c = case(&device, 3000, 2800, 6, 32, window);
        let layer =
            ContinuousConvConfig::new(6, 32).with_kernel_hidden(vec![16]).with_kernel_activation(KernelActivation::Tanh).init(&device);
        let first = evaluate(&layer, &c, &device, true);
        for _ in 0..4 {
            let again = evaluate(&layer, &c, &device, true);
            for ((name, a), (_, b)) in first.iter().zip(&again) {
                assert_eq!(a, b, "{choice} fused {name} changed between runs");
            }
        }
    }
}

#[test]
fn fused_on_wgpu_matches_the_reference() {
    if !wgpu_tested() {
        return;
    }
    let radius = NeighborWindow::Radius { radius: 0.55, max_neighbors: 24 };
    compare_on(DeviceChoice::FLEX, DeviceChoice::WGPU, KernelActivation::Tanh, radius, false, false);
    // ReLU with half the hidden units always on and half always off: both branches, no kink.
    compare_on(DeviceChoice::FLEX, DeviceChoice::WGPU, KernelActivation::Relu, NeighborWindow::Knn { k: 24 }, true, true);
}
