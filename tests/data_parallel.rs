//! Data-parallel training (`devices: [...]`, `pccn-train --devices`) on CPU replicas, through
//! the code path GPUs take: a step on several replicas equals a step on one device with the
//! whole batch, checkpoints are written once, a resume continues exactly, a non-finite loss
//! stops every replica.

mod common;

use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};
use common::{assert_close, host, temp_dir};
use pccn::checkpoint::CheckpointStore;
use pccn::eval::TrainedRun;
use pccn::experiment::{Experiment, Overrides};
use pccn::train::{TrainError, TrainOptions, TrainSummary, train};

/// Five rooms in one batch of five (shares of 2 + 3 on two replicas, 1 + 2 + 2 on three) with
/// class weights, so each share's weight differs; `adam.epsilon` 1 keeps Adam's first steps
/// proportional to the gradient (at the default 1e-8 the first step is the gradient's sign,
/// which rounding can flip where a gradient is near zero).
fn experiment(dir: &Path, devices: &str, batch_norm: bool, epochs: usize, learning_rate: &str) -> Experiment {
    let text = format!(
        r#"Experiment(
    name: "replicas",
    dataset: SyntheticRooms(train_rooms: 5, val_rooms: 1, test_rooms: 1, points_per_room: 500, seed: 4),
    sampling: (train: Nearest(points: 240)),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8], batch_norm: {batch_norm}),
    training: (
        epochs: {epochs},
        batch_size: 5,
        learning_rate: {learning_rate},
        seed: 7,
        keep_last: 10,
        class_weights: InverseLogFrequency,
        adam: (epsilon: 1.0),
    ),
    neighbors: Knn(k: 8),
    devices: {devices},
)"#
    );
    let path = dir.join("replicas.ron");
    std::fs::write(&path, text).unwrap();
    let overrides = Overrides { output: Some(dir.join("run")), ..Overrides::default() };
    Experiment::load(&path, &overrides).unwrap()
}

fn quiet() -> TrainOptions {
    TrainOptions { quiet: true, ..TrainOptions::default() }
}

/// Every parameter and buffer of the network in `run`'s newest checkpoint, in visiting order.
fn weights(run: &Path) -> Vec<f32> {
    struct Collect(Vec<f32>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.extend(host(param.val()));
        }
    }
    let device = Device::flex();
    let network = TrainedRun::open(run, None, &Overrides::default()).unwrap().segmentation_network(&device).unwrap();
    let mut collect = Collect(Vec::new());
    network.visit(&mut collect);
    collect.0
}

fn trained(name: &str, devices: &str, batch_norm: bool) -> (TrainSummary, Vec<f32>, PathBuf) {
    let dir = temp_dir(name);
    let summary = train(&experiment(&dir, devices, batch_norm, 2, "0.01"), &quiet()).unwrap();
    let run = dir.join("run");
    let w = weights(&run);
    (summary, w, dir)
}

#[test]
fn steps_on_two_or_three_replicas_equal_steps_on_one_device_with_the_whole_batch() {
    let _training = common::training_lock();
    let (one, one_weights, dir) = trained("dp-one", "[]", false);
    for (name, devices) in [("dp-two", "[flex, flex]"), ("dp-three", "[flex, flex, flex]"), ("dp-mixed", "[flex, ndarray]")] {
        let (many, many_weights, many_dir) = trained(name, devices, false);
        assert_eq!(many.history.len(), 2);
        for (a, b) in one.history.iter().zip(&many.history) {
            assert_eq!(a.step, b.step);
            let tolerance = 1e-5 * a.train_loss.abs().max(1.0);
            assert!((a.train_loss - b.train_loss).abs() <= tolerance, "{devices}, epoch {}: {} vs {}", a.epoch, a.train_loss, b.train_loss);
        }
        assert_close(&format!("the weights after two steps on {devices}"), &one_weights, &many_weights, 1e-5);
        std::fs::remove_dir_all(&many_dir).ok();
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn with_batch_norm_each_replica_normalises_its_own_share() {
    let _training = common::training_lock();
    let (one, one_weights, dir) = trained("dp-bn-one", "[]", true);
    let (two, two_weights, two_dir) = trained("dp-bn-two", "[flex, flex]", true);
    // The first step starts from the same network and sees the same points, but each replica's
    // batch norm uses its own share's statistics: the losses differ.
    let (a, b) = (one.history[0].train_loss, two.history[0].train_loss);
    assert!((a - b).abs() > 1e-4 && (a - b).abs() < 0.5 * a, "one device {a}, two replicas {b}");
    assert_eq!(one_weights.len(), two_weights.len());
    assert!(two_weights.iter().all(|w| w.is_finite()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&two_dir).ok();
}

#[test]
fn a_replicated_run_writes_each_checkpoint_once_and_resumes_exactly() {
    let _training = common::training_lock();
    let dir = temp_dir("dp-resume");
    std::fs::create_dir_all(dir.join("a")).unwrap();
    let straight = train(&experiment(&dir.join("a"), "[flex, flex]", true, 3, "0.01"), &quiet()).unwrap();
    let store = CheckpointStore::new(&dir.join("a/run"));
    assert_eq!(store.list().unwrap().len(), 3, "one checkpoint per epoch, not one per replica");

    let b = dir.join("b");
    let stopped = TrainOptions { max_steps: Some(2), quiet: true, ..TrainOptions::default() };
    std::fs::create_dir_all(&b).unwrap();
    train(&experiment(&b, "[flex, flex]", true, 3, "0.01"), &stopped).unwrap();
    let resumed = train(&experiment(&b, "[flex, flex]", true, 3, "0.01"), &TrainOptions { resume: Some(None), ..quiet() }).unwrap();
    assert_eq!(straight.history.len(), resumed.history.len());
    for (x, y) in straight.history.iter().zip(&resumed.history) {
        assert_eq!((x.step, x.train_loss.to_bits()), (y.step, y.train_loss.to_bits()), "epoch {}", x.epoch);
        assert_eq!(x.validation, y.validation, "epoch {}", x.epoch);
    }
    assert_eq!(weights(&dir.join("a/run")), weights(&b.join("run")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_non_finite_loss_on_the_replicas_stops_training_cleanly() {
    let _training = common::training_lock();
    let dir = temp_dir("dp-nan");
    let err = train(&experiment(&dir, "[flex, flex]", false, 6, "1e30"), &quiet()).unwrap_err();
    assert!(matches!(err, TrainError::NonFiniteLoss { .. }), "expected a non-finite loss, got {err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_device_the_build_or_machine_lacks_is_refused_before_anything_is_written() {
    let dir = temp_dir("dp-missing");
    for (devices, expected) in [(r#"[flex, "wgpu:99"]"#, "device wgpu:99 is not available"), ("[cuda]", "device cuda is not available")] {
        if cfg!(feature = "cuda") && devices == "[cuda]" {
            continue; // a CUDA build may well have the device
        }
        let err = train(&experiment(&dir, devices, false, 1, "0.01"), &quiet()).unwrap_err().to_string();
        assert!(err.contains(expected), "{devices}: {err}");
        assert!(!dir.join("run").exists(), "{devices}: nothing written");
    }
    std::fs::remove_dir_all(&dir).ok();
}
