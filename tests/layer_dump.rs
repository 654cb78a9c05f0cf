//! `pccn-bench layer --dump` writes a record that another implementation can check: this test
//! is that other implementation, in plain loops over the dumped arrays, guided only by the JSON.

mod common;

use std::path::Path;

use common::assert_close;
use pccn::DeviceChoice;
use pccn::bench::{ConvPath, LayerBench, run_layer_bench};
use pccn::io::read_npy;

fn load(dir: &Path, name: &str) -> (Vec<usize>, Vec<f32>) {
    let a = read_npy(&dir.join(name)).unwrap();
    (a.shape.clone(), a.to_f32())
}

#[test]
fn dumped_record_reproduces_output_and_feature_gradient() {
    let dir = std::env::temp_dir().join(format!("pccn-dump-{}", std::process::id()));
    let opts = LayerBench {
        points: 300,
        neighbors: 7,
        channels: 5,
        kernel_hidden: 6,
        reps: 1,
        seed: 9,
        device: DeviceChoice::FLEX,
        path: ConvPath::Reference,
        dump: Some(dir.clone()),
        ..LayerBench::default()
    };
    let line = run_layer_bench(&opts).unwrap();
    assert_eq!(line["bench"], "layer");
    assert!(line["forward_ms"].as_f64().unwrap() > 0.0);

    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("layer.json")).unwrap()).unwrap();
    assert_eq!(meta["kernel"]["activation"], "relu");
    assert_eq!(meta["kernel"]["form"], "separable");
    let widths: Vec<usize> = serde_json::from_value(meta["kernel"]["widths"].clone()).unwrap();
    assert_eq!(widths, vec![3, 6, 5]);
    let shape = |key: &str| meta["shapes"][key].as_u64().unwrap() as usize;
    let (n, m, k, d, f, o) = (shape("n"), shape("m"), shape("k"), shape("d"), shape("f"), shape("o"));

    let (_, features) = load(&dir, "features.npy");
    let (_, support) = load(&dir, "support.npy");
    let (_, queries) = load(&dir, "queries.npy");
    let (nshape, neighbors) = load(&dir, "neighbors.npy");
    assert_eq!(nshape, vec![m, k]);
    let (_, mask) = load(&dir, "mask.npy");
    let (_, output) = load(&dir, "output.npy");
    let (_, grad_features) = load(&dir, "grad.features.npy");
    let param = |name: &str| load(&dir, &format!("param.{name}.npy")).1;
    let kernel: Vec<(Vec<f32>, Vec<f32>)> =
        (0..widths.len() - 1).map(|i| (param(&format!("kernel.layers.{i}.weight")), param(&format!("kernel.layers.{i}.bias")))).collect();
    let w = param("weight.weight"); // [f, o]
    assert_eq!(meta["normalize"], false);

    // g(rel): Linear -> relu -> ... -> Linear, weights [in, out].
    let eval_kernel = |rel: &[f32]| -> Vec<f32> {
        let mut x = rel.to_vec();
        for (layer, (weight, bias)) in kernel.iter().enumerate() {
            let (inp, out) = (widths[layer], widths[layer + 1]);
            let mut y: Vec<f32> = bias.clone();
            for (j, yj) in y.iter_mut().enumerate() {
                *yj += (0..inp).map(|i| x[i] * weight[i * out + j]).sum::<f32>();
            }
            if layer + 1 < kernel.len() {
                y.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            x = y;
        }
        x
    };
    let project = |j: usize| -> Vec<f32> { (0..o).map(|oi| (0..f).map(|fi| features[j * f + fi] * w[fi * o + oi]).sum()).collect() };

    let mut mine = vec![0.0f32; m * o];
    let mut kernels = vec![vec![]; m * k];
    for i in 0..m {
        for s in 0..k {
            let j = neighbors[i * k + s] as usize;
            let rel: Vec<f32> = (0..d).map(|a| queries[i * d + a] - support[j * d + a]).collect();
            let g = eval_kernel(&rel);
            let p = project(j);
            for oi in 0..o {
                mine[i * o + oi] += mask[i * k + s] * g[oi] * p[oi];
            }
            kernels[i * k + s] = g;
        }
    }
    assert_close("output from the dump", &output, &mine, 1e-4);

    // dL/df_j = sum over slots (i, s) with neighbour j of mask * (out_i ⊙ g_is) W^T.
    let mut mine_grad = vec![0.0f32; n * f];
    for i in 0..m {
        for s in 0..k {
            let j = neighbors[i * k + s] as usize;
            for fi in 0..f {
                mine_grad[j * f + fi] +=
                    mask[i * k + s] * (0..o).map(|oi| output[i * o + oi] * kernels[i * k + s][oi] * w[fi * o + oi]).sum::<f32>();
            }
        }
    }
    assert_close("feature gradient from the dump", &grad_features, &mine_grad, 1e-4);
    std::fs::remove_dir_all(&dir).ok();
}
