//! The TensorBoard event file of a run, read back record by record: every checksum holds, each
//! step's loss is logged once, each epoch's metrics equal `metrics.jsonl`'s, and a run killed
//! past its checkpoint and resumed logs every step once with the values of a run never stopped.

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use common::{temp_dir, tiny_experiment};
use pccn::experiment::{Experiment, Overrides};
use pccn::io::{Event, FILE_VERSION, encode_record, read_records};
use pccn::train::{EVENT_FILE, TrainOptions, train};

fn experiment(config: &Path, output: &Path) -> Experiment {
    Experiment::load(config, &Overrides { output: Some(output.to_path_buf()), ..Overrides::default() }).unwrap()
}

/// Every event of a run's file, all records whole.
fn events(run_dir: &Path) -> Vec<Event> {
    let bytes = std::fs::read(run_dir.join(EVENT_FILE)).unwrap();
    let read = read_records(&bytes);
    assert_eq!(read.stopped, None, "every record whole, every checksum right");
    read.records.iter().map(|(data, _)| Event::decode(data).unwrap()).collect()
}

/// `(step, value)` of every scalar named `tag`.
fn scalar(events: &[Event], tag: &str) -> Vec<(i64, f32)> {
    events.iter().flat_map(|e| e.scalars.iter().filter(|(t, _)| t == tag).map(|(_, v)| (e.step, *v))).collect()
}

#[test]
fn every_step_and_epoch_is_logged_once_and_a_resumed_run_continues_the_file() {
    let _training = common::training_lock();
    let dir = temp_dir("tensorboard");
    let config = tiny_experiment(&dir, 3, 0.01);
    let quiet = TrainOptions { quiet: true, ..TrainOptions::default() };

    let straight = train(&experiment(&config, &dir.join("straight")), &quiet).unwrap();
    let logged = events(&dir.join("straight"));
    assert_eq!(logged[0].file_version.as_deref(), Some(FILE_VERSION));
    // 4 rooms in batches of 2, 3 epochs: steps 1 to 6, each once.
    let losses = scalar(&logged, "train/loss");
    assert_eq!(losses.iter().map(|(s, _)| *s).collect::<Vec<_>>(), (1..=6).collect::<Vec<_>>());
    for record in &straight.history {
        let at = |tag: &str| -> f32 {
            let found = scalar(&logged, tag);
            assert_eq!(found.iter().filter(|(s, _)| *s == record.step as i64).count(), 1, "{tag} at step {}", record.step);
            found.iter().find(|(s, _)| *s == record.step as i64).unwrap().1
        };
        assert_eq!(at("train/epoch_loss"), record.train_loss as f32);
        assert_eq!(at("train/learning_rate"), record.learning_rate as f32);
        assert_eq!(at("train/points_per_second"), record.points_per_second as f32);
        for (name, value) in &record.validation {
            assert_eq!(at(&format!("validation/{name}")), *value as f32, "{name}");
        }
        // Per-class IoU of the classes in the validation rooms; their mean is the mIoU.
        let ious: Vec<f32> = logged
            .iter()
            .filter(|e| e.step == record.step as i64)
            .flat_map(|e| e.scalars.iter().filter(|(t, _)| t.starts_with("validation/iou/")).map(|(_, v)| *v))
            .collect();
        assert!(!ious.is_empty());
        let mean = ious.iter().map(|&v| v as f64).sum::<f64>() / ious.len() as f64;
        assert!((mean - record.validation["val_miou"]).abs() < 1e-5, "{mean} vs {}", record.validation["val_miou"]);
    }

    // Stopped at step 3 (inside epoch 2), then as if the process had gone on logging step 4
    // and been killed while writing: resumed, the file holds every step once.
    let stopped_dir = dir.join("stopped");
    let stop = TrainOptions { quiet: true, max_steps: Some(3), ..TrainOptions::default() };
    train(&experiment(&config, &stopped_dir), &stop).unwrap();
    let mut file = std::fs::OpenOptions::new().append(true).open(stopped_dir.join(EVENT_FILE)).unwrap();
    let past = Event { wall_time: 0.0, step: 4, file_version: None, scalars: vec![("train/loss".into(), 99.0)] };
    file.write_all(&encode_record(&past.encode())).unwrap();
    file.write_all(&encode_record(&past.encode())[..10]).unwrap();
    drop(file);
    let resume = TrainOptions { resume: Some(None), quiet: true, ..TrainOptions::default() };
    train(&experiment(&config, &stopped_dir), &resume).unwrap();

    let resumed = events(&stopped_dir);
    assert_eq!(resumed.iter().filter(|e| e.file_version.is_some()).count(), 1, "one version line");
    let resumed_losses = scalar(&resumed, "train/loss");
    assert_eq!(resumed_losses.iter().map(|(s, _)| *s).collect::<Vec<_>>(), (1..=6).collect::<Vec<_>>());
    for ((step, a), (_, b)) in losses.iter().zip(&resumed_losses) {
        assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "step {step}: {a} vs {b}");
    }
    let epochs = |events: &[Event]| -> BTreeMap<i64, f32> { scalar(events, "validation/val_miou").into_iter().collect() };
    assert_eq!(epochs(&resumed), epochs(&logged), "each epoch's validation once, the same values");
    std::fs::remove_dir_all(&dir).ok();
}
