//! Every host kernel of the fused convolution, dumped as `pccn-bench layer --dump --kernel NAME`
//! writes it, against the plain-tensor-op reference's dump of the same case: the output and the
//! gradients of every input and parameter, on the cases the fast paths special-case (KNN with k a
//! multiple of 10 and not, padded radius rows, a cloud smaller than k, queries apart from the
//! support points, one weight per row and per slot, `1/|S|` on and off, tanh, 8/16/32/64
//! outputs). The CubeCL kernels on wgpu against flex's reference. And the network dumps.
//!
//! The kernel choice is process-wide: every test of this file forces kernels and
//! `force_host_kernel` serialises them.

mod common;

use std::path::Path;

use common::{assert_close, notice, temp_dir};
use pccn::DeviceChoice;
use pccn::bench::{ConvPath, DumpModel, LayerBench, NetworkDump, run_layer_bench, run_network_dump};
use pccn::io::read_npy;
use pccn::nn::{FORCED_HOST_KERNELS, HostKernel, KernelActivation, KernelForm};

fn load(dir: &Path, name: &str) -> Vec<f32> {
    read_npy(&dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display())).to_f32()
}

fn manifest(dir: &Path, file: &str) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join(file)).unwrap()).unwrap()
}

/// The output and gradient files of a layer dump.
fn compared_files(meta: &serde_json::Value) -> Vec<String> {
    let mut files: Vec<String> =
        ["output.npy", "grad.features.npy", "grad.support.npy", "grad.queries.npy"].iter().map(|s| s.to_string()).collect();
    for p in meta["parameters"].as_array().unwrap() {
        files.push(p["grad"].as_str().unwrap().to_string());
    }
    files
}

/// A small case: 300 points, 20 neighbours, 32 channels and hidden units, per-row weights.
fn base() -> LayerBench {
    LayerBench { points: 300, neighbors: 20, channels: 32, kernel_hidden: 32, reps: 1, seed: 3, ..LayerBench::default() }
}

/// The named cases, each a change to [`base`].
fn cases() -> Vec<(&'static str, LayerBench)> {
    vec![
        ("knn k=20, one weight per row", base()),
        (
            "knn k=21, per-slot weights, 1/|S|, bias",
            LayerBench { neighbors: 21, slot_weights: true, normalize: true, bias: true, ..base() },
        ),
        (
            "radius with padded rows, queries apart",
            LayerBench { radius: Some(1.6), neighbors: 12, queries: Some(150), normalize: true, ..base() },
        ),
        ("a second cloud smaller than k", LayerBench { second_cloud: 7, neighbors: 10, normalize: true, ..base() }),
        ("tanh, 16 outputs and hidden units", LayerBench { activation: KernelActivation::Tanh, channels: 16, kernel_hidden: 16, ..base() }),
        ("8 outputs, 9 hidden units, queries apart", LayerBench { channels: 8, kernel_hidden: 9, queries: Some(80), ..base() }),
        ("64 outputs, 64 hidden units, k=30", LayerBench { channels: 64, kernel_hidden: 64, neighbors: 30, ..base() }),
    ]
}

/// Dumps `opts` along the reference ops and the fused path with `kernel`, and compares.
fn compare_kernel(what: &str, opts: &LayerBench, kernel: HostKernel, root: &Path) {
    let reference_dir = root.join("reference");
    let fused_dir = root.join(kernel.name());
    let line = run_layer_bench(&LayerBench { path: ConvPath::Reference, dump: Some(reference_dir.clone()), ..opts.clone() }).unwrap();
    assert_eq!(line["path_taken"], "reference");
    let line = run_layer_bench(&LayerBench { path: ConvPath::Fused, kernel, dump: Some(fused_dir.clone()), ..opts.clone() })
        .unwrap_or_else(|e| panic!("{what}, {kernel}: {e}"));
    assert_eq!(line["kernel"], kernel.name());
    let meta = manifest(&fused_dir, "layer.json");
    assert_eq!(meta["path"], "fused", "{what}");
    assert_eq!(meta["host_kernel_asked"], kernel.name());
    if kernel != HostKernel::Auto {
        assert_eq!(meta["kernels_ran"]["forward"], serde_json::json!([kernel.name()]), "{what}");
    }
    if kernel == HostKernel::Avx2PairedFlipped {
        assert!(meta["kernels_ran"]["most_flipped_units"].as_u64().unwrap() > 0, "{what}: no unit flipped");
    }
    let padded = meta["padded_slots"].as_u64().unwrap();
    if opts.radius.is_some() || opts.second_cloud > 0 {
        assert!(padded > 0, "{what}: the case should pad some slots");
    }
    let reference_meta = manifest(&reference_dir, "layer.json");
    assert_eq!(compared_files(&meta), compared_files(&reference_meta));
    for input in ["features.npy", "support.npy", "queries.npy", "neighbors.npy", "mask.npy"] {
        assert_eq!(load(&fused_dir, input), load(&reference_dir, input), "{what}: {input} differs between the dumps");
    }
    for p in meta["parameters"].as_array().unwrap() {
        let file = p["value"].as_str().unwrap();
        assert_eq!(load(&fused_dir, file), load(&reference_dir, file), "{what}: {file} differs between the dumps");
    }
    // The fused path computes a slot's pre-activation as (y_i W0 + b0) - x_j W0, the reference
    // as (y_i - x_j) W0 + b0: where one lies within rounding of a ReLU's kink the two may take
    // the unit's derivative on different sides (both are right). The position and first-layer
    // gradients may then differ by that slot's term: compared beyond the band those terms span.
    assert_within_kink_bands(&format!("{what}, {kernel}"), &reference_dir, &fused_dir, &meta);
}

/// Every output and gradient file of `other` against `reference`'s, within
/// `2e-4 x max(1, max|value|)` beyond each element's [`kink_bands`].
fn assert_within_kink_bands(what: &str, reference: &Path, other: &Path, meta: &serde_json::Value) {
    let bands = kink_bands(reference, meta);
    for file in compared_files(meta) {
        let (want, got) = (load(reference, &file), load(other, &file));
        let band = bands.get(file.as_str()).cloned().unwrap_or_else(|| vec![0.0; want.len()]);
        let scale = want.iter().fold(1.0f32, |s, x| s.max(x.abs())) as f64;
        for (e, ((a, b), allowed)) in want.iter().zip(&got).zip(&band).enumerate() {
            let excess = (*a as f64 - *b as f64).abs() - allowed;
            assert!(excess <= 2e-4 * scale, "{what}: {file}[{e}]: {a} vs {b} (kink band {allowed}, scale {scale})");
        }
    }
}

/// Per gradient file, how far each element may move when the ReLU units of real slots whose
/// pre-activation `(y_i - x_j) W0 + b0` (in f64 from the dumped f32 values) lies within 1e-5 of 0
/// take their derivative on the other side: the sum of |the slot's term| over such slots, the
/// term being `c = w_is * sum_c out_ic P_jc W1[t, c]` (`P = features W`; `dL/dout = out`).
fn kink_bands(dir: &Path, meta: &serde_json::Value) -> std::collections::HashMap<&'static str, Vec<f64>> {
    let mut bands = std::collections::HashMap::new();
    let one_hidden_layer = meta["kernel"]["widths"].as_array().is_some_and(|w| w.len() == 3);
    if meta["kernel"]["activation"] != "relu" || meta["kernel"]["form"] != "separable" || !one_hidden_layer {
        return bands;
    }
    let shape = |key: &str| meta["shapes"][key].as_u64().unwrap() as usize;
    let (n, m, k, f, o) = (shape("n"), shape("m"), shape("k"), shape("f"), shape("o"));
    let h = meta["kernel"]["widths"][1].as_u64().unwrap() as usize;
    let get = |name: &str| load(dir, name).into_iter().map(f64::from).collect::<Vec<f64>>();
    let (support, queries, features, output) = (get("support.npy"), get("queries.npy"), get("features.npy"), get("output.npy"));
    let (neighbors, mask) = (get("neighbors.npy"), get("mask.npy"));
    let (w0, b0) = (get("param.kernel.layers.0.weight.npy"), get("param.kernel.layers.0.bias.npy"));
    let (w1, w) = (get("param.kernel.layers.1.weight.npy"), get("param.weight.weight.npy"));
    let normalize = meta["normalize"] == true;
    let (mut d_support, mut d_queries, mut d_w0, mut d_b0) = (vec![0.0; n * 3], vec![0.0; m * 3], vec![0.0; 3 * h], vec![0.0; h]);
    for i in 0..m {
        let real = (0..k).filter(|&s| mask[i * k + s] != 0.0).count().max(1) as f64;
        for s in 0..k {
            if mask[i * k + s] == 0.0 {
                continue;
            }
            let j = neighbors[i * k + s] as usize;
            let rel: Vec<f64> = (0..3).map(|a| queries[i * 3 + a] - support[j * 3 + a]).collect();
            for t in 0..h {
                if (b0[t] + (0..3).map(|a| rel[a] * w0[a * h + t]).sum::<f64>()).abs() >= 1e-5 {
                    continue;
                }
                let weight = if normalize { 1.0 / real } else { 1.0 };
                let projected = |c: usize| (0..f).map(|fi| features[j * f + fi] * w[fi * o + c]).sum::<f64>();
                let term = (weight * (0..o).map(|c| output[i * o + c] * projected(c) * w1[t * o + c]).sum::<f64>()).abs();
                for a in 0..3 {
                    d_support[j * 3 + a] += term * w0[a * h + t].abs();
                    d_queries[i * 3 + a] += term * w0[a * h + t].abs();
                    d_w0[a * h + t] += term * rel[a].abs();
                }
                d_b0[t] += term;
            }
        }
    }
    bands.insert("grad.support.npy", d_support);
    bands.insert("grad.queries.npy", d_queries);
    bands.insert("grad.kernel.layers.0.weight.npy", d_w0);
    bands.insert("grad.kernel.layers.0.bias.npy", d_b0);
    bands
}

fn kernel_runs_here(kernel: HostKernel) -> bool {
    match kernel.missing_cpu_features() {
        None => true,
        Some(missing) => {
            notice(&format!("this CPU lacks {missing}: the {kernel} kernel is not tested here"));
            false
        }
    }
}

#[test]
fn every_host_kernel_dumps_what_the_reference_dumps() {
    let root = temp_dir("kernel-dumps");
    for kernel in FORCED_HOST_KERNELS.into_iter().chain([HostKernel::Auto]) {
        if !kernel_runs_here(kernel) {
            continue;
        }
        let mut ran = 0;
        for (what, opts) in cases() {
            if kernel.check_fits(opts.channels, opts.kernel_hidden, opts.activation == KernelActivation::Tanh).is_err() {
                continue;
            }
            compare_kernel(what, &opts, kernel, &root.join(format!("{}-{ran}", kernel.name())));
            ran += 1;
        }
        assert!(ran >= 3, "{kernel}: only {ran} cases fit");
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_ndarray_backend_runs_the_host_kernels_too() {
    if !kernel_runs_here(HostKernel::Avx2Paired) {
        return;
    }
    let root = temp_dir("kernel-dumps-ndarray");
    let opts = LayerBench { device: DeviceChoice::NDARRAY, neighbors: 21, slot_weights: true, ..base() };
    compare_kernel("ndarray, per-slot weights", &opts, HostKernel::Avx2Paired, &root);
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn a_kernel_that_cannot_run_the_layer_is_refused_by_name() {
    let refused = |opts: LayerBench| run_layer_bench(&LayerBench { dump: None, ..opts }).unwrap_err().to_string();
    let err = refused(LayerBench { kernel: HostKernel::Scalar, form: KernelForm::Full, channels: 4, ..base() });
    assert!(err.contains("separable"), "{err}");
    let err = refused(LayerBench { kernel: HostKernel::Avx2Paired, activation: KernelActivation::Tanh, ..base() });
    assert!(err.contains("avx2-paired") && err.contains("tanh"), "{err}");
    let err = refused(LayerBench { kernel: HostKernel::Avx2, device: DeviceChoice::WGPU, ..base() });
    assert!(err.contains("CubeCL"), "{err}");
    let err = refused(LayerBench { kernel: HostKernel::Avx2, path: ConvPath::Reference, ..base() });
    assert!(err.contains("--path fused"), "{err}");
    for kernel in FORCED_HOST_KERNELS {
        if let Some(missing) = kernel.missing_cpu_features() {
            let err = refused(LayerBench { kernel, ..base() });
            assert!(err.contains(missing) && err.contains("does not have"), "{err}");
        }
    }
}

#[test]
fn layers_that_do_not_fuse_say_so_in_the_record() {
    let root = temp_dir("kernel-dumps-unfused");
    for (what, opts) in [
        ("full form", LayerBench { form: KernelForm::Full, channels: 4, normalize: true, ..base() }),
        ("two hidden kernel layers", LayerBench { kernel_layers: 2, kernel_hidden: 8, ..base() }),
    ] {
        let dir = root.join(what.replace(' ', "-"));
        run_layer_bench(&LayerBench { dump: Some(dir.clone()), ..opts }).unwrap();
        let meta = manifest(&dir, "layer.json");
        assert_eq!(meta["path"], "reference", "{what}");
        assert_eq!(meta["path_asked"], "fused", "{what}");
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_cubecl_kernels_dump_what_flex_reference_dumps() {
    if std::env::var("PCCN_TEST_SKIP_WGPU").as_deref() == Ok("1") {
        notice("PCCN_TEST_SKIP_WGPU=1, not testing the wgpu backend");
        return;
    }
    let root = temp_dir("kernel-dumps-wgpu");
    for (what, opts) in [cases()[1].clone(), cases()[2].clone()] {
        let (flex_dir, wgpu_dir) = (root.join("flex"), root.join("wgpu"));
        run_layer_bench(&LayerBench { path: ConvPath::Reference, dump: Some(flex_dir.clone()), ..opts.clone() }).unwrap();
        run_layer_bench(&LayerBench { device: DeviceChoice::WGPU, dump: Some(wgpu_dir.clone()), ..opts }).unwrap();
        let meta = manifest(&wgpu_dir, "layer.json");
        assert_eq!(meta["path"], "fused");
        assert_eq!(meta["kernels_ran"]["forward"], serde_json::json!(["cubecl"]));
        assert_within_kink_bands(&format!("{what}, wgpu"), &flex_dir, &wgpu_dir, &meta);
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn network_dumps_hold_every_tensor_their_manifest_names() {
    let root = temp_dir("network-dumps");
    for model in [DumpModel::Indoor, DumpModel::Driving, DumpModel::Modelnet, DumpModel::Flow] {
        let dir = root.join(format!("{model:?}"));
        let opts = NetworkDump {
            model,
            dir: dir.clone(),
            clouds: 2,
            points: 120,
            neighbors: 12,
            layers: 3,
            width: 16,
            kernel_hidden: 16,
            seed: 5,
            device: DeviceChoice::FLEX,
            kernel: HostKernel::Auto,
        };
        let line = run_network_dump(&opts).unwrap();
        let meta = manifest(&dir, "network.json");
        // Every named file exists with as many values as its shape says.
        let listed = |key: &str| meta[key].as_array().unwrap().clone();
        for entry in
            listed("parameters").iter().chain(&listed("running_statistics")).chain(meta["folded"]["parameters"].as_array().unwrap())
        {
            let len: u64 = entry["shape"].as_array().unwrap().iter().map(|d| d.as_u64().unwrap()).product();
            for key in ["value", "train_grad", "after_train_forward"] {
                if let Some(file) = entry[key].as_str() {
                    assert_eq!(load(&dir, file).len() as u64, len, "{model:?}: {file}");
                }
            }
        }
        // Every value an op reads is an input, a neighbour table, a parameter, a statistic or an
        // earlier op's output; every parameter is read by some op.
        let mut known: std::collections::BTreeSet<String> = std::collections::BTreeSet::new();
        known.extend(meta["inputs"].as_object().unwrap().keys().cloned());
        for table in meta["neighbors"].as_object().unwrap().keys() {
            assert!(known.insert(table.clone()), "{model:?}: the table {table} has the name of an input");
        }
        let names = |list: &[serde_json::Value]| list.iter().map(|p| p["name"].as_str().unwrap().to_string()).collect::<Vec<_>>();
        known.extend(names(&listed("parameters")));
        known.extend(names(&listed("running_statistics")));
        let mut read = std::collections::BTreeSet::new();
        for op in meta["graph"]["ops"].as_array().unwrap() {
            for (key, value) in op.as_object().unwrap() {
                let mut check = |name: &str| {
                    assert!(known.contains(name), "{model:?}: op {} reads {key} = {name}, which nothing defines", op["op"]);
                    read.insert(name.to_string());
                };
                match (key.as_str(), value) {
                    (
                        "op" | "output" | "structure" | "formula" | "stride" | "padding" | "dilation" | "groups" | "epsilon" | "momentum",
                        _,
                    ) => {}
                    (_, serde_json::Value::String(name)) => check(name),
                    (_, serde_json::Value::Array(list)) => list.iter().filter_map(|v| v.as_str()).for_each(&mut check),
                    (_, serde_json::Value::Object(map)) => map.values().filter_map(|v| v.as_str()).for_each(&mut check),
                    _ => {}
                }
            }
            known.insert(op["output"].as_str().unwrap().to_string());
        }
        for name in names(&listed("parameters")) {
            assert!(read.contains(&name), "{model:?}: no op reads {name}");
        }
        for graph in [&meta["graph"], &meta["folded"]] {
            let written: Vec<&str> = graph["ops"].as_array().unwrap().iter().map(|op| op["output"].as_str().unwrap()).collect();
            for output in graph["outputs"].as_array().unwrap() {
                assert!(written.contains(&output.as_str().unwrap()), "{model:?}: no op writes the output {output}");
            }
        }
        // Folding keeps the evaluation's outputs; training moves every running statistic.
        let outputs = |mode: &str| meta["results"][mode]["outputs"].as_array().unwrap().clone();
        assert_eq!(outputs("eval").len(), if model == DumpModel::Flow { 4 } else { 1 });
        for (eval, folded) in outputs("eval").iter().zip(&outputs("folded")) {
            let (eval, folded) = (load(&dir, eval["file"].as_str().unwrap()), load(&dir, folded["file"].as_str().unwrap()));
            assert_close(&format!("{model:?}: folded against eval"), &eval, &folded, 1e-4);
        }
        for stat in listed("running_statistics") {
            let (before, after) = (load(&dir, stat["value"].as_str().unwrap()), load(&dir, stat["after_train_forward"].as_str().unwrap()));
            assert_ne!(before, after, "{model:?}: {} did not move", stat["name"]);
        }
        let losses = &line["losses"];
        assert!(losses["train"].as_f64().unwrap().is_finite() && losses["eval"].as_f64().unwrap() > 0.0, "{line}");
        let grads = listed("parameters");
        let silent: Vec<String> = grads
            .iter()
            .filter(|p| load(&dir, p["train_grad"].as_str().unwrap()).iter().all(|g| *g == 0.0))
            .map(|p| p["name"].as_str().unwrap().to_string())
            .collect();
        assert!(silent.is_empty(), "{model:?}: parameters with no gradient: {silent:?}");
    }
    std::fs::remove_dir_all(&root).ok();
}
