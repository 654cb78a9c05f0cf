//! The training loop: epochs of shuffled batches, Adam steps, validation, checkpoints, and
//! exact resume from any checkpoint.

use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Tensor, TensorData};

use super::checkpoint::{BestRecord, Checkpoint, CheckpointStore, EpochRecord, TrainingState, data_order_seed};
use super::loss::{class_weights, cross_entropy};
use super::progress::Progress;
use super::schedule::learning_rate;
use crate::config::Experiment;
use crate::data::{SegmentationBatch, SegmentationCloud, augment, cloud_neighborhoods, label_histogram, load_segmentation};
use crate::error::{PccnError, Result};
use crate::eval::{confusion, predict_segmentation};
use crate::geometry::Neighborhood;
use crate::io::write_atomically;
use crate::models::{IndoorPccn, build_segmentation_model, model_size};
use crate::rng::SplitMix64;

/// How to start.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// `None`: a fresh run (refused if the run folder holds checkpoints). `Some(None)`: resume
    /// from the latest checkpoint of the run folder. `Some(Some(path))`: resume from `path`.
    pub resume: Option<Option<PathBuf>>,
    /// No progress bars or per-epoch lines.
    pub quiet: bool,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// The run folder.
    pub run_dir: PathBuf,
    /// Every epoch's record, the resumed ones included.
    pub history: Vec<EpochRecord>,
    /// The best checkpoint.
    pub best: Option<BestRecord>,
    /// Parameters of the model.
    pub parameters: usize,
}

/// Training stopped on purpose.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Anything that is not about the numbers.
    #[error(transparent)]
    Pccn(#[from] PccnError),
    /// The loss became NaN or infinite; the last good checkpoint is left as it was.
    #[error(
        "the training loss became {loss} at epoch {epoch}, step {step}; stopped. The last good checkpoint is {}",
        last_checkpoint.as_ref().map_or("none (no checkpoint was written yet)".to_string(), |p| p.display().to_string())
    )]
    NonFiniteLoss { epoch: usize, step: usize, loss: f32, last_checkpoint: Option<PathBuf> },
}

/// Trains the experiment's model on its dataset, writing checkpoints into its run folder.
pub fn train(experiment: &Experiment, options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    let spec = experiment.spec();
    let t = &spec.training;
    let run_dir = experiment.run_dir();
    let store = CheckpointStore::new(&run_dir);
    if options.resume.is_none() && !store.list()?.is_empty() {
        return Err(PccnError::format(
            &run_dir,
            "this run folder already holds checkpoints: pass --resume to continue it, or --output for a new run",
        )
        .into());
    }
    std::fs::create_dir_all(&run_dir).map_err(|e| PccnError::io(&run_dir, e))?;

    let splits = load_segmentation(experiment)?;
    let train_neighbors = cloud_neighborhoods(&splits.train, spec.neighbors)?;
    let val_neighbors = cloud_neighborhoods(&splits.val, spec.neighbors)?;
    let classes = experiment.classes();

    let device = spec.device.autodiff_device();
    let inference_device = spec.device.device();
    device.seed(t.seed);
    let mut model = build_segmentation_model(&spec.model, splits.feature_dim(), classes, &device);
    let mut optimizer = adam(experiment);
    let mut state = TrainingState {
        epoch: 0,
        step: 0,
        seed: t.seed,
        experiment: experiment.to_ron(),
        history: vec![],
        best: None,
    };
    let mut last_checkpoint = None;
    if let Some(from) = &options.resume {
        let checkpoint = match from {
            Some(path) => Checkpoint::open(path)?,
            None => Checkpoint::open(&store.latest()?.ok_or_else(|| {
                PccnError::format(&run_dir, "--resume: this run folder holds no checkpoint to resume from")
            })?)?,
        };
        model = checkpoint.load_model(model)?;
        optimizer = checkpoint.load_optimizer(optimizer)?;
        let experiment_text = state.experiment.clone();
        state = checkpoint.state.clone();
        state.experiment = experiment_text;
        last_checkpoint = Some(checkpoint.dir.clone());
    }
    write_atomically(&run_dir.join("experiment.ron"), experiment.to_ron().as_bytes())?;

    let histogram = label_histogram(&splits.train, classes);
    let weights = class_weights(&t.class_weights, &histogram)
        .map(|w| Tensor::<1>::from_data(TensorData::new(w, [classes]), &device));
    let (parameters, megabytes) = model_size(&model);
    let progress = Progress::new(t.epochs, state.epoch, options.quiet);
    progress.println(&format!(
        "training {} on {}: {parameters} parameters ({megabytes:.2} MB), {} training clouds, run folder {}",
        spec.name,
        spec.device,
        splits.train.len(),
        run_dir.display()
    ));

    for epoch in state.epoch..t.epochs {
        let started = Instant::now();
        let lr = learning_rate(&t.schedule, t.learning_rate, epoch, t.epochs);
        let order = shuffled(splits.train.len(), data_order_seed(t.seed, epoch));
        let batches: Vec<&[usize]> = order.chunks(t.batch_size).collect();
        progress.start_epoch(batches.len());
        let (mut loss_sum, mut points) = (0.0f64, 0usize);
        for (b, batch_indices) in batches.iter().enumerate() {
            let batch = if spec.augmentation.is_identity() {
                let pairs: Vec<(&SegmentationCloud, &Neighborhood)> =
                    batch_indices.iter().map(|&i| (&splits.train[i], &train_neighbors[i])).collect();
                SegmentationBatch::new(&pairs, classes, &device)
            } else {
                // A fresh augmentation of every cloud, drawn from (seed, epoch, cloud), and its
                // neighbourhood: the positions moved.
                let clouds: Vec<SegmentationCloud> = batch_indices
                    .iter()
                    .map(|&i| augment(&splits.train[i], &spec.augmentation, augmentation_seed(t.seed, epoch, i)))
                    .collect();
                let neighbors = cloud_neighborhoods(&clouds, spec.neighbors)?;
                let pairs: Vec<(&SegmentationCloud, &Neighborhood)> = clouds.iter().zip(&neighbors).collect();
                SegmentationBatch::new(&pairs, classes, &device)
            };
            let logits = model.forward(batch.features, batch.positions, &batch.neighbors, &batch.offsets);
            let loss = cross_entropy(logits, batch.labels, weights.clone(), batch.labelled);
            let value: f32 = loss.clone().into_scalar();
            if !value.is_finite() {
                progress.finish();
                return Err(TrainError::NonFiniteLoss { epoch: epoch + 1, step: state.step + 1, loss: value, last_checkpoint });
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optimizer.step(lr, model, grads);
            state.step += 1;
            loss_sum += value as f64;
            points += batch.offsets.last().copied().unwrap_or(0);
            progress.batch(loss_sum / (b + 1) as f64, points as f64 / started.elapsed().as_secs_f64());
        }
        let train_seconds = started.elapsed().as_secs_f64();

        let valid_model: IndoorPccn = model.valid();
        let predictions = predict_segmentation(&valid_model, &splits.val, &val_neighbors, t.batch_size, &inference_device);
        let matrix = confusion(&splits.val, &predictions, classes);
        let record = EpochRecord {
            epoch: epoch + 1,
            step: state.step,
            learning_rate: lr,
            train_loss: loss_sum / batches.len() as f64,
            val_miou: matrix.mean_iou(),
            val_macc: matrix.mean_accuracy(),
            val_point_acc: matrix.point_accuracy(),
            seconds: started.elapsed().as_secs_f64(),
            points_per_second: points as f64 / train_seconds,
        };
        state.epoch = epoch + 1;
        let is_best = match (&state.best, record.val_miou) {
            (_, None) => false,
            (None, Some(_)) => true,
            (Some(best), Some(v)) => v > best.value,
        };
        let due = (epoch + 1) % t.checkpoint_every == 0 || epoch + 1 == t.epochs;
        if is_best && due {
            state.best = Some(BestRecord {
                checkpoint: format!("epoch-{:04}", epoch + 1),
                metric: "val_miou".into(),
                value: record.val_miou.unwrap_or_default(),
                epoch: epoch + 1,
            });
        }
        progress.end_epoch(&epoch_line(&record, t.epochs));
        state.history.push(record);
        if due {
            last_checkpoint = Some(store.save(&model, &optimizer, &state, t.keep_last)?);
        }
        write_history(&run_dir, &state.history)?;
    }
    progress.finish();
    Ok(TrainSummary { run_dir, history: state.history, best: state.best, parameters })
}

/// Adam with the experiment's settings.
fn adam(experiment: &Experiment) -> ModuleOptimizer {
    let t = &experiment.spec().training;
    let decay = (t.weight_decay > 0.0).then(|| WeightDecayConfig::new(t.weight_decay as f32));
    AdamConfig::new()
        .with_beta_1(t.adam.beta1)
        .with_beta_2(t.adam.beta2)
        .with_epsilon(t.adam.epsilon)
        .with_weight_decay(decay)
        .init()
}

/// The seed of cloud `cloud`'s augmentation in epoch `epoch`.
fn augmentation_seed(seed: u64, epoch: usize, cloud: usize) -> u64 {
    data_order_seed(seed, epoch) ^ (cloud as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// `0..n` in a random order drawn from `seed` (Fisher-Yates).
fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = SplitMix64::new(seed);
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.below(i + 1));
    }
    order
}

fn epoch_line(r: &EpochRecord, epochs: usize) -> String {
    let pct = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:.2}", 100.0 * v));
    format!(
        "epoch {}/{epochs}  step {}  lr {:.2e}  loss {:.4}  val mIoU {}  mAcc {}  pointAcc {}  {:.1}s  {:.0} points/s",
        r.epoch,
        r.step,
        r.learning_rate,
        r.train_loss,
        pct(r.val_miou),
        pct(r.val_macc),
        pct(r.val_point_acc),
        r.seconds,
        r.points_per_second
    )
}

/// `metrics.jsonl`: one JSON object per finished epoch, rewritten whole (atomically).
fn write_history(run_dir: &std::path::Path, history: &[EpochRecord]) -> Result<()> {
    let mut text = String::new();
    for record in history {
        text += &serde_json::to_string(record).expect("record serialises");
        text.push('\n');
    }
    write_atomically(&run_dir.join("metrics.jsonl"), text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::shuffled;

    #[test]
    fn shuffles_are_permutations_fixed_by_the_seed() {
        let a = shuffled(50, 3);
        assert_eq!(a, shuffled(50, 3));
        assert_ne!(a, shuffled(50, 4));
        let mut sorted = a.clone();
        sorted.sort();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
    }
}
