//! Training runs end to end on a tiny generated experiment: checkpoints round-trip, a resumed
//! run continues exactly, a process killed mid-run resumes from its last checkpoint, a
//! non-finite loss stops cleanly, and a CPU-trained checkpoint evaluates the same on wgpu.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{temp_dir, test_devices, tiny_experiment};
use pccn::DeviceChoice;
use pccn::checkpoint::{Checkpoint, CheckpointStore};
use pccn::data::Split;
use pccn::eval::{CheckpointEvaluation, EvalOptions, evaluate_checkpoint};
use pccn::experiment::{Experiment, Overrides};
use pccn::train::{Interrupt, SIGTERM, TrainError, TrainOptions, TrainOutcome, train};

fn experiment(path: &Path, epochs: Option<usize>, output: Option<&Path>) -> Experiment {
    let overrides = Overrides { epochs, output: output.map(Path::to_path_buf), ..Overrides::default() };
    Experiment::load(path, &overrides).unwrap()
}

fn quiet() -> TrainOptions {
    TrainOptions { quiet: true, ..TrainOptions::default() }
}

/// The test split of `checkpoint` evaluated, every cloud's predictions kept.
fn evaluated(checkpoint: &Path, overrides: Overrides) -> CheckpointEvaluation {
    let options = EvalOptions { overrides, split: Split::Test, keep_predictions: true, ..EvalOptions::default() };
    evaluate_checkpoint(checkpoint, &options).unwrap()
}

/// The two runs took the same steps with the same losses and validation metrics.
fn assert_same_history(a: &pccn::train::TrainSummary, b: &pccn::train::TrainSummary) {
    for (a, b) in a.history.iter().zip(&b.history) {
        assert_eq!(a.step, b.step);
        assert!(
            (a.train_loss - b.train_loss).abs() <= 1e-6 * a.train_loss.abs().max(1.0),
            "epoch {}: {} vs {}",
            a.epoch,
            a.train_loss,
            b.train_loss
        );
        assert_eq!(a.validation, b.validation, "epoch {}", a.epoch);
    }
}

/// Every test point's predicted class, cloud after cloud.
fn predictions(evaluation: &CheckpointEvaluation) -> Vec<Vec<u32>> {
    evaluation.segmentation_predictions().unwrap().iter().map(|(_, p)| p.clone()).collect()
}

/// Waits until the run of `child` (a training process) has written `count` checkpoints; it must
/// still be running then.
fn wait_for_checkpoints(store: &CheckpointStore, child: &mut std::process::Child, count: usize) {
    let started = Instant::now();
    while store.list().unwrap().len() < count {
        assert!(started.elapsed() < Duration::from_secs(300), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "training ended before it could be stopped");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_resumed_run_matches_an_uninterrupted_one() {
    let _training = common::training_lock();
    let dir = temp_dir("resume");
    let config = tiny_experiment(&dir, 3, 0.01);

    let straight = train(&experiment(&config, None, Some(&dir.join("straight"))), &quiet()).unwrap();
    train(&experiment(&config, Some(1), Some(&dir.join("resumed"))), &quiet()).unwrap();
    let resumed = train(
        &experiment(&config, None, Some(&dir.join("resumed"))),
        &TrainOptions { resume: Some(None), quiet: true, ..TrainOptions::default() },
    )
    .unwrap();

    assert_eq!(straight.history.len(), 3);
    assert_eq!(resumed.history.len(), 3);
    assert_same_history(&straight, &resumed);
    // Same weights: the final checkpoints predict the same on every test point.
    let p1 = predictions(&evaluated(&dir.join("straight/checkpoints/epoch-0003"), Overrides::default()));
    let p2 = predictions(&evaluated(&dir.join("resumed/checkpoints/epoch-0003"), Overrides::default()));
    assert_eq!(p1, p2);
    // The metrics history holds every epoch once.
    let lines = std::fs::read_to_string(dir.join("resumed/metrics.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 3);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_stopped_inside_an_epoch_by_steps_resumes_exactly() {
    let _training = common::training_lock();
    let dir = temp_dir("steps");
    let config = tiny_experiment(&dir, 3, 0.01);
    // Fresh samples every epoch and augmentation: what each batch holds must follow from the
    // seed, the epoch and the batch's position alone.
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "    neighbors:",
        "    sampling: (train: Random(points: 200)),\n    augmentation: (rotate_up: true, jitter: 0.01),\n    neighbors:",
    );
    std::fs::write(&config, text).unwrap();

    let straight = train(&experiment(&config, None, Some(&dir.join("straight"))), &quiet()).unwrap();
    // 4 rooms in batches of 2: 2 steps per epoch, so step 3 is the middle of epoch 2.
    let stopped = train(
        &experiment(&config, None, Some(&dir.join("stopped"))),
        &TrainOptions { quiet: true, max_steps: Some(3), ..TrainOptions::default() },
    )
    .unwrap();
    assert_eq!(stopped.history.len(), 1, "one whole epoch before the stop");
    let store = CheckpointStore::new(&dir.join("stopped"));
    let latest = store.latest().unwrap().unwrap();
    assert!(latest.ends_with("epoch-0001-batch-000001"), "{}", latest.display());
    assert_eq!(Checkpoint::open(&latest).unwrap().state.step, 3);
    let resumed = train(
        &experiment(&config, None, Some(&dir.join("stopped"))),
        &TrainOptions { resume: Some(None), quiet: true, ..TrainOptions::default() },
    )
    .unwrap();
    assert_eq!(resumed.history.len(), 3);
    assert_same_history(&straight, &resumed);
    let p1 = predictions(&evaluated(&dir.join("straight/checkpoints/epoch-0003"), Overrides::default()));
    let p2 = predictions(&evaluated(&dir.join("stopped/checkpoints/epoch-0003"), Overrides::default()));
    assert_eq!(p1, p2);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_fresh_run_reports_a_finished_run_and_refuses_any_other() {
    let _training = common::training_lock();
    let dir = temp_dir("refuse");
    let config = tiny_experiment(&dir, 1, 0.01);
    let first = train(&experiment(&config, None, None), &quiet()).unwrap();
    assert_eq!(first.outcome, TrainOutcome::Trained);
    let model = std::fs::read(dir.join("run/checkpoints/epoch-0001/model.bpk")).unwrap();
    // The same experiment again: nothing trained, nothing written, the run reported.
    let again = train(&experiment(&config, None, None), &quiet()).unwrap();
    assert_eq!(again.outcome, TrainOutcome::AlreadyFinished { checkpoint: dir.join("run/checkpoints/epoch-0001") });
    let epochs = |history: &[pccn::checkpoint::EpochRecord]| history.iter().map(|r| (r.epoch, r.step)).collect::<Vec<_>>();
    assert_eq!(epochs(&again.history), epochs(&first.history));
    assert_eq!(again.best.map(|b| b.checkpoint), first.best.map(|b| b.checkpoint));
    assert_eq!(again.parameters, None);
    assert_eq!(std::fs::read(dir.join("run/checkpoints/epoch-0001/model.bpk")).unwrap(), model);
    // Another experiment (here: longer) is refused, naming the difference.
    let err = train(&experiment(&config, Some(2), None), &quiet()).unwrap_err().to_string();
    assert!(
        err.contains("different experiment") && err.contains("training.epochs is 1 there and 2 here") && err.contains("--output"),
        "{err}"
    );
    // --resume continues it with the new settings.
    let resumed =
        train(&experiment(&config, Some(2), None), &TrainOptions { resume: Some(None), quiet: true, ..TrainOptions::default() }).unwrap();
    assert_eq!((resumed.outcome, resumed.history.len()), (TrainOutcome::Trained, 2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_non_finite_loss_stops_and_keeps_the_last_good_checkpoint() {
    let _training = common::training_lock();
    let dir = temp_dir("nan");
    let good = tiny_experiment(&dir, 1, 0.01);
    train(&experiment(&good, None, None), &quiet()).unwrap();
    let before = std::fs::read(dir.join("run/checkpoints/epoch-0001/model.bpk")).unwrap();

    // Continue with an absurd learning rate: the weights blow up and the loss with them.
    let text = std::fs::read_to_string(&good).unwrap().replace("learning_rate: 1e-2", "learning_rate: 1e30");
    let bad = dir.join("bad.ron");
    std::fs::write(&bad, text).unwrap();
    let err =
        train(&experiment(&bad, Some(6), None), &TrainOptions { resume: Some(None), quiet: true, ..TrainOptions::default() }).unwrap_err();
    match &err {
        TrainError::NonFiniteLoss { last_checkpoint: Some(path), .. } => {
            assert!(path.ends_with("epoch-0001"), "{err}")
        }
        other => panic!("expected a non-finite loss, got {other}"),
    }
    assert!(err.to_string().contains("epoch-0001"), "{err}");
    assert_eq!(std::fs::read(dir.join("run/checkpoints/epoch-0001/model.bpk")).unwrap(), before);
    Checkpoint::open(&dir.join("run")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_training_process_resumes_from_its_last_checkpoint() {
    let dir = temp_dir("kill");
    let config = tiny_experiment(&dir, 8, 0.01);
    // More, smaller steps per epoch, so that the kill lands inside an epoch.
    let text =
        std::fs::read_to_string(&config).unwrap().replace("train_rooms: 4", "train_rooms: 24").replace("batch_size: 2", "batch_size: 1");
    std::fs::write(&config, text).unwrap();
    let binary = env!("CARGO_BIN_EXE_pccn-train");
    let mut child = Command::new(binary).args(["--config", config.to_str().unwrap(), "--quiet"]).spawn().unwrap();
    let store = CheckpointStore::new(&dir.join("run"));
    wait_for_checkpoints(&store, &mut child, 2);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    // Every finished checkpoint loads; nothing half-written is listed.
    let finished = store.list().unwrap();
    assert!(!finished.is_empty());
    for (_, path) in &finished {
        let checkpoint = Checkpoint::open(path).unwrap();
        assert!(checkpoint.state.epoch >= 1);
    }
    let status = Command::new(binary).args(["--config", config.to_str().unwrap(), "--quiet", "--resume"]).status().unwrap();
    assert!(status.success());
    let last = Checkpoint::open(&store.latest().unwrap().unwrap()).unwrap();
    assert_eq!(last.state.epoch, 8);
    let epochs: Vec<usize> = last.state.history.iter().map(|r| r.epoch).collect();
    assert_eq!(epochs, (1..=8).collect::<Vec<_>>());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_interrupt_stops_after_the_step_in_hand_with_a_checkpoint() {
    let _training = common::training_lock();
    let dir = temp_dir("interrupt");
    let config = tiny_experiment(&dir, 2, 0.01);
    // Asked before the first step: that step is still taken, then the loop stops.
    let interrupt = Interrupt::new();
    interrupt.request(SIGTERM);
    let options = TrainOptions { quiet: true, interrupt: Some(interrupt), ..TrainOptions::default() };
    let stopped = train(&experiment(&config, None, None), &options).unwrap();
    let checkpoint = dir.join("run/checkpoints/epoch-0000-batch-000001");
    assert_eq!(stopped.outcome, TrainOutcome::Interrupted { signal: SIGTERM, step: 1, checkpoint: checkpoint.clone() });
    assert!(stopped.history.is_empty());
    assert_eq!(Checkpoint::open(&checkpoint).unwrap().state.step, 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sigint_and_sigterm_stop_with_a_checkpoint_exit_130_and_143_and_resume_exactly() {
    let dir = temp_dir("signal");
    let config = tiny_experiment(&dir, 3, 0.01);
    // Many small steps per epoch, so that the signal lands inside an epoch.
    let text =
        std::fs::read_to_string(&config).unwrap().replace("train_rooms: 4", "train_rooms: 24").replace("batch_size: 2", "batch_size: 1");
    std::fs::write(&config, text).unwrap();
    let binary = env!("CARGO_BIN_EXE_pccn-train");
    let pccn_train = |output: &Path| {
        let mut command = Command::new(binary);
        command.args(["--config", config.to_str().unwrap(), "--quiet", "--output", output.to_str().unwrap()]);
        command
    };
    assert!(pccn_train(&dir.join("straight")).status().unwrap().success());
    let straight = predictions(&evaluated(&dir.join("straight/checkpoints/epoch-0003"), Overrides::default()));
    let straight_history = Checkpoint::open(&dir.join("straight/checkpoints/epoch-0003")).unwrap().state.history;

    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let run = dir.join(signal);
        let mut child = pccn_train(&run).stderr(Stdio::piped()).spawn().unwrap();
        let store = CheckpointStore::new(&run);
        // The first epoch's checkpoint: the handlers are in place and two epochs are left.
        wait_for_checkpoints(&store, &mut child, 1);
        assert!(Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap().success());
        let out = child.wait_with_output().unwrap();
        let said = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(code), "SIG{signal}: {said}");
        assert!(said.contains(&format!("SIG{signal} received")) && said.contains("--resume"), "{said}");
        // The newest checkpoint is the one written at the stop.
        let step: usize = said.split("after step ").nth(1).and_then(|rest| rest.split(' ').next()).unwrap().parse().unwrap();
        let newest = Checkpoint::open(&store.latest().unwrap().unwrap()).unwrap();
        assert_eq!(newest.state.step, step, "{said}");
        assert!(step < 72, "the run was still training: {said}");

        let resumed = pccn_train(&run).arg("--resume").output().unwrap();
        assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
        let last = run.join("checkpoints/epoch-0003");
        let history = Checkpoint::open(&last).unwrap().state.history;
        assert_eq!(history.len(), 3);
        for (a, b) in straight_history.iter().zip(&history) {
            assert_eq!((a.step, a.validation.clone()), (b.step, b.validation.clone()), "SIG{signal}, epoch {}", a.epoch);
            assert!((a.train_loss - b.train_loss).abs() <= 1e-6 * a.train_loss.abs().max(1.0), "SIG{signal}, epoch {}", a.epoch);
        }
        assert_eq!(predictions(&evaluated(&last, Overrides::default())), straight, "SIG{signal}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_failing_checkpoint_write_leaves_the_earlier_ones_whole_and_names_the_path() {
    let dir = temp_dir("write-failure");
    let config = tiny_experiment(&dir, 2, 0.01);
    // Weights of some size, so that a file-size limit can sit between them and the small files.
    let text = std::fs::read_to_string(&config).unwrap().replace("hidden: 8, last: 8", "hidden: 64, last: 64");
    std::fs::write(&config, text).unwrap();
    let binary = env!("CARGO_BIN_EXE_pccn-train");
    let args = ["--config", config.to_str().unwrap(), "--quiet"];
    assert!(Command::new(binary).args(args).args(["--epochs", "1"]).status().unwrap().success());
    let first = dir.join("run/checkpoints/epoch-0001");
    let files = ["model.bpk", "optimizer.bpk", "state.json", "SHA256SUMS"];
    let before: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(first.join(f)).unwrap()).collect();
    let model_bytes = before[0].len() as u64;
    assert!(model_bytes > 16 * 1024, "model.bpk is {model_bytes} bytes");

    // The next checkpoint is written under a file-size limit below the model's size, with
    // SIGXFSZ ignored: the kernel refuses the write (EFBIG), as it refuses one on a full disk.
    let limit_kib = model_bytes / 2 / 1024;
    let script = format!("ulimit -f {limit_kib}; trap '' XFSZ; exec \"$0\" \"$@\"");
    let out = Command::new("bash").args(["-c", &script, binary]).args(args).arg("--resume").output().unwrap();
    let said = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{said}");
    assert!(said.contains("could not write this checkpoint") && said.contains("epoch-0002") && said.contains("model.bpk"), "{said}");
    // The earlier checkpoint is byte for byte as it was and verifies; nothing partial is left.
    let after: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(first.join(f)).unwrap()).collect();
    assert!(before == after);
    Checkpoint::open(&first).unwrap().verify().unwrap();
    let left: Vec<String> =
        std::fs::read_dir(dir.join("run/checkpoints")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(left, ["epoch-0001"], "{left:?}");
    // Without the limit, the same resume finishes the run.
    assert!(Command::new(binary).args(args).arg("--resume").status().unwrap().success());
    assert_eq!(Checkpoint::open(&dir.join("run/checkpoints/epoch-0002")).unwrap().state.epoch, 2);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_cpu_trained_checkpoint_evaluates_the_same_on_every_device() {
    let _training = common::training_lock();
    let dir = temp_dir("devices");
    let config = tiny_experiment(&dir, 2, 0.01);
    train(&experiment(&config, None, None), &quiet()).unwrap();
    let run = dir.join("run");
    let reference = evaluated(&run, Overrides::default());
    let flex = predictions(&reference);
    for device in test_devices().into_iter().filter(|d| *d != DeviceChoice::FLEX) {
        let overrides = Overrides { device: Some(device), ..Overrides::default() };
        let evaluation = evaluated(&run, overrides);
        let other = predictions(&evaluation);
        let total: usize = flex.iter().map(Vec::len).sum();
        let agree: usize = flex.iter().zip(&other).map(|(a, b)| a.iter().zip(b).filter(|(x, y)| x == y).count()).sum();
        assert!(agree as f64 >= 0.999 * total as f64, "{device}: {agree} of {total} predictions agree with flex");
        let (a, b) = (reference.segmentation().unwrap().miou.unwrap(), evaluation.segmentation().unwrap().miou.unwrap());
        assert!((a - b).abs() < 0.01, "{device}: mIoU {b} vs flex {a}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_command_line_tools_write_what_they_promise() {
    let dir = temp_dir("cli");
    let config = tiny_experiment(&dir, 1, 0.01);
    let train_bin = env!("CARGO_BIN_EXE_pccn-train");
    let eval_bin = env!("CARGO_BIN_EXE_pccn-eval");

    let dry = Command::new(train_bin).args(["--config", config.to_str().unwrap(), "--dry-run"]).output().unwrap();
    assert!(dry.status.success());
    let text = String::from_utf8_lossy(&dry.stdout);
    assert!(text.contains("Train: 4 clouds, 1536 points") && text.contains("ceiling"), "{text}");
    assert!(!dir.join("run").exists(), "a dry run writes nothing");

    let bad = dir.join("bad.ron");
    std::fs::write(&bad, std::fs::read_to_string(&config).unwrap().replace("Knn(k: 8)", "Knn(k: 0)")).unwrap();
    let failed = Command::new(train_bin).args(["--config", bad.to_str().unwrap()]).output().unwrap();
    assert!(!failed.status.success());
    let message = String::from_utf8_lossy(&failed.stderr);
    assert!(message.contains("bad.ron:") && message.contains("neighbors.k"), "{message}");

    assert!(Command::new(train_bin).args(["--config", config.to_str().unwrap(), "--quiet"]).status().unwrap().success());
    let json = dir.join("eval.json");
    let predictions = dir.join("predictions");
    let out = Command::new(eval_bin)
        .args(["--checkpoint", dir.join("run").to_str().unwrap(), "--json", json.to_str().unwrap()])
        .args(["--save-predictions", predictions.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("mIoU") && table.contains("absent"), "{table}");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert!(report["report"]["segmentation"]["miou"].as_f64().is_some());
    assert_eq!(
        report["parameters"].as_u64().unwrap() as usize,
        report["megabytes"].as_f64().map(|mb| (mb * 1e6 / 4.0).round() as usize).unwrap()
    );
    assert_eq!(report["report"]["segmentation"]["classes"].as_array().unwrap().len(), 13);

    // The pictures people look at: the run's curves after every epoch, the confusion matrix.
    let font = pccn::viz::chart_font();
    if let Err(why) = &font {
        common::notice(&format!("not checking the curves and confusion pictures: {why}"));
    }
    let pictures = ["curves.svg", "curves.png"].map(|f| dir.join("run").join(f));
    let confusion = ["confusion.svg", "confusion.png"].map(|f| predictions.join(f));
    for picture in pictures.iter().chain(&confusion) {
        assert_eq!(picture.exists(), font.is_ok(), "{}", picture.display());
    }
    if font.is_ok() {
        let svg = std::fs::read_to_string(&confusion[0]).unwrap();
        assert!(svg.contains("ceiling") && svg.contains("predicted class"), "class names on the axes");
    }
    let mut files: Vec<String> = std::fs::read_dir(&predictions)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| !f.starts_with("confusion."))
        .collect();
    files.sort();
    assert_eq!(files.len(), 2 * 5, "two test clouds, five files each: {files:?}");
    let ply = files.iter().find(|f| f.ends_with(".pred.ply")).unwrap();
    let bytes = std::fs::read(predictions.join(ply)).unwrap();
    let header_end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = String::from_utf8_lossy(&bytes[..header_end]);
    assert!(header.contains("element vertex 384") && header.contains("format binary_little_endian"), "{header}");
    assert_eq!(bytes.len() - header_end, 384 * 15);
    let labels = pccn::io::read_npy(&predictions.join(ply.replace(".pred.ply", ".labels.npy"))).unwrap();
    assert_eq!(labels.shape, vec![384]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_augmented_run_resumes_exactly_too() {
    let _training = common::training_lock();
    let dir = temp_dir("augment");
    let config = tiny_experiment(&dir, 2, 0.01);
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "neighbors: Knn(k: 8),",
        "neighbors: Knn(k: 8),\n    augmentation: (rotate_up: true, scale: (0.9, 1.1), jitter: 0.005, dropout: 0.1),",
    );
    std::fs::write(&config, text).unwrap();
    let straight = train(&experiment(&config, None, Some(&dir.join("a"))), &quiet()).unwrap();
    train(&experiment(&config, Some(1), Some(&dir.join("b"))), &quiet()).unwrap();
    let resumed = train(
        &experiment(&config, None, Some(&dir.join("b"))),
        &TrainOptions { resume: Some(None), quiet: true, ..TrainOptions::default() },
    )
    .unwrap();
    for (a, b) in straight.history.iter().zip(&resumed.history) {
        assert!((a.train_loss - b.train_loss).abs() <= 1e-6 * a.train_loss.abs().max(1.0), "epoch {}", a.epoch);
    }
    // Augmentation changes training, not evaluation: the unaugmented run differs in its losses.
    let plain_dir = dir.join("plain");
    std::fs::create_dir_all(&plain_dir).unwrap();
    let plain = train(&experiment(&tiny_experiment(&plain_dir, 2, 0.01), None, Some(&dir.join("c"))), &quiet()).unwrap();
    assert_ne!(plain.history[1].train_loss, straight.history[1].train_loss);
    let text = std::fs::read_to_string(&config).unwrap().replace("dropout: 0.1", "dropout: 1.5");
    std::fs::write(&config, text).unwrap();
    let err = Experiment::load(&config, &Overrides::default()).unwrap_err();
    assert_eq!(err.field(), Some("augmentation.dropout"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_damaged_checkpoint_file_is_named_and_resume_falls_back_to_the_newest_whole_one() {
    let _training = common::training_lock();
    let dir = temp_dir("damaged-checkpoint");
    let config = tiny_experiment(&dir, 2, 0.01);
    let run = dir.join("run");
    train(&experiment(&config, None, Some(&run)), &quiet()).unwrap();
    let newest = run.join("checkpoints/epoch-0002");
    let sums = std::fs::read_to_string(newest.join("SHA256SUMS")).unwrap();
    assert_eq!(sums.lines().count(), 3, "{sums}");

    // One flipped bit in the weights: evaluation refuses the file by name.
    let model = newest.join("model.bpk");
    let whole = std::fs::read(&model).unwrap();
    let mut flipped = whole.clone();
    let at = flipped.len() - 7;
    flipped[at] ^= 0x10;
    std::fs::write(&model, &flipped).unwrap();
    let options = EvalOptions { split: Split::Test, ..EvalOptions::default() };
    let error = evaluate_checkpoint(&newest, &options).unwrap_err().to_string();
    assert!(error.contains("model.bpk") && error.contains("damaged"), "{error}");
    // --resume PATH refuses it too.
    let resume_from = |from: Option<std::path::PathBuf>| TrainOptions { resume: Some(from), quiet: true, ..TrainOptions::default() };
    let error = train(&experiment(&config, Some(3), Some(&run)), &resume_from(Some(newest.clone()))).unwrap_err().to_string();
    assert!(error.contains("model.bpk"), "{error}");
    // --resume without a path continues from epoch 1, the newest whole checkpoint.
    let resumed = train(&experiment(&config, Some(3), Some(&run)), &resume_from(None)).unwrap();
    assert_eq!(resumed.history.iter().map(|e| e.epoch).collect::<Vec<_>>(), [1, 2, 3]);

    // A damaged state.json (a digit changed, still valid JSON) is caught by SHA256SUMS.
    let state = run.join("checkpoints/epoch-0003/state.json");
    let text = std::fs::read_to_string(&state).unwrap().replacen("\"epoch\": 3", "\"epoch\": 4", 1);
    std::fs::write(&state, text).unwrap();
    let error = evaluate_checkpoint(&run.join("checkpoints/epoch-0003"), &options).unwrap_err().to_string();
    assert!(error.contains("state.json") && error.contains("damaged"), "{error}");
    std::fs::remove_dir_all(&dir).ok();
}
