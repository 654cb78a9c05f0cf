//! Gradients of the continuous convolution against central finite differences: with respect to
//! the features, every kernel MLP weight and bias, the separable linear weight and the output
//! bias, for both kernel forms, with a radius window that leaves some slots masked.

mod common;

use burn::module::Param;
use burn::tensor::{Device, Tensor};
use common::{host, tensor2};
use pccn::DeviceChoice;
use pccn::geometry::{CloudBatch, NeighborWindow, search_neighbors};
use pccn::nn::{ContinuousConv, ContinuousConvConfig, KernelActivation, KernelForm, NeighborTensors};
use pccn::rng::SplitMix64;

struct Problem {
    features: Vec<f32>,
    support: Vec<f32>,
    queries: Vec<f32>,
    neighbors: NeighborTensors,
    /// Fixed random weights of the scalar loss `L = sum(output * probe)`.
    probe: Vec<f32>,
    n: usize,
    m: usize,
    f: usize,
    o: usize,
}

const D: usize = 3;

fn problem(device: &Device, f: usize, o: usize) -> Problem {
    let mut rng = SplitMix64::new(11);
    let (n, m) = (40, 25);
    // Two clouds; output points differ from the support points.
    let support = rng.uniform_vec(n * D, 0.0, 2.0);
    let queries = rng.uniform_vec(m * D, 0.0, 2.0);
    let support_batch = CloudBatch { coords: support.clone(), dim: D, offsets: vec![0, 30, 40] };
    let query_batch = CloudBatch { coords: queries.clone(), dim: D, offsets: vec![0, 15, 25] };
    let window = NeighborWindow::Radius { radius: 0.9, max_neighbors: 6 };
    let found = search_neighbors(&support_batch, &query_batch, window).unwrap();
    assert!(found.valid.iter().any(|v| !v), "the test needs masked slots");
    Problem {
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

fn loss(layer: &ContinuousConv, p: &Problem, features: Tensor<2>, device: &Device) -> Tensor<1> {
    let out = layer.forward(features, tensor2(p.support.clone(), p.n, D, device), tensor2(p.queries.clone(), p.m, D, device), &p.neighbors);
    (out * tensor2(p.probe.clone(), p.m, p.o, device)).sum()
}

fn loss_value(layer: &ContinuousConv, p: &Problem, features: &[f32], device: &Device) -> f64 {
    host(loss(layer, p, tensor2(features.to_vec(), p.n, p.f, device), device))[0] as f64
}

/// Checks `analytic` against central differences at a spread of entries of one tensor, where
/// `eval(values)` is the loss with the tensor replaced by `values`.
fn check(what: &str, values: &[f32], analytic: &[f32], mut eval: impl FnMut(&[f32]) -> f64) {
    let eps = 1e-2f32;
    let step = (values.len() / 7).max(1);
    for i in (0..values.len()).step_by(step) {
        let mut plus = values.to_vec();
        plus[i] += eps;
        let mut minus = values.to_vec();
        minus[i] -= eps;
        let numeric = (eval(&plus) - eval(&minus)) / (2.0 * eps as f64);
        let a = analytic[i] as f64;
        let tol = 2e-3 + 1e-2 * a.abs();
        assert!((numeric - a).abs() <= tol, "{what}[{i}]: autodiff {a}, finite differences {numeric}");
    }
}

fn check_layer(form: KernelForm) {
    let device = DeviceChoice::FLEX.autodiff_device();
    device.seed(5);
    let (f, o) = (4, 3);
    let p = problem(&device, f, o);
    let layer = ContinuousConvConfig::new(f, o)
        .with_kernel_hidden(vec![8, 6])
        .with_kernel_activation(KernelActivation::Tanh)
        .with_form(form)
        .init(&device);
    // A non-zero bias so its gradient path carries something.
    let mut layer = layer;
    layer.bias = Some(Param::from_tensor(Tensor::from_floats([0.1, -0.2, 0.3], &device)));

    let features = tensor2(p.features.clone(), p.n, f, &device).require_grad();
    let grads = loss(&layer, &p, features.clone(), &device).backward();

    let analytic = host(features.grad(&grads).unwrap());
    check("features", &p.features, &analytic, |v| loss_value(&layer, &p, v, &device));

    for i in 0..layer.kernel.layers.len() {
        let weight = layer.kernel.layers[i].weight.val();
        let dims = weight.dims();
        let values = host(weight.clone());
        let analytic = host(weight.grad(&grads).unwrap());
        check(&format!("kernel.layers.{i}.weight"), &values, &analytic, |v| {
            let mut l = layer.clone();
            l.kernel.layers[i].weight = Param::from_tensor(tensor2(v.to_vec(), dims[0], dims[1], &device));
            loss_value(&l, &p, &p.features, &device)
        });
        let bias = layer.kernel.layers[i].bias.as_ref().unwrap().val();
        let values = host(bias.clone());
        let analytic = host(bias.grad(&grads).unwrap());
        check(&format!("kernel.layers.{i}.bias"), &values, &analytic, |v| {
            let mut l = layer.clone();
            l.kernel.layers[i].bias = Some(Param::from_tensor(Tensor::from_floats(v, &device)));
            loss_value(&l, &p, &p.features, &device)
        });
    }
    if let Some(linear) = &layer.weight {
        let weight = linear.weight.val();
        let values = host(weight.clone());
        let analytic = host(weight.grad(&grads).unwrap());
        check("weight.weight", &values, &analytic, |v| {
            let mut l = layer.clone();
            l.weight.as_mut().unwrap().weight = Param::from_tensor(tensor2(v.to_vec(), f, o, &device));
            loss_value(&l, &p, &p.features, &device)
        });
    }
    let bias = layer.bias.as_ref().unwrap().val();
    let values = host(bias.clone());
    let analytic = host(bias.grad(&grads).unwrap());
    check("bias", &values, &analytic, |v| {
        let mut l = layer.clone();
        l.bias = Some(Param::from_tensor(Tensor::from_floats(v, &device)));
        loss_value(&l, &p, &p.features, &device)
    });
}

#[test]
fn separable_layer_gradients_match_finite_differences() {
    check_layer(KernelForm::Separable);
}

#[test]
fn full_kernel_layer_gradients_match_finite_differences() {
    check_layer(KernelForm::Full);
}
