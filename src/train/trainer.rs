//! The training loop: epochs of shuffled batches, Adam steps, validation, checkpoints, and
//! exact resume from any checkpoint.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::Tensor;

use super::classification_task::ClassificationTask;
use super::data_parallel::{StepDevices, StepGradients};
use super::flow_task::FlowTask;
use super::interrupt::{Interrupt, signal_name};
use super::progress::Progress;
use super::run_folder::RunFolder;
use super::run_lock::RunLock;
use super::schedule::learning_rate;
use super::segmentation_task::SegmentationTask;
use super::task::TrainingTask;
use crate::checkpoint::{BestRecord, Checkpoint, CheckpointStore, EpochRecord, TrainingState, data_order_seed};
use crate::config::{Experiment, Task};
use crate::data::for_each_prefetched;
use crate::error::{PccnError, Result};
use crate::io::write_atomically;
use crate::models::model_size;
use crate::rng::SplitMix64;
/// How to start.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// `None`: a fresh run (refused if the run folder holds checkpoints). `Some(None)`: resume
    /// from the latest checkpoint of the run folder. `Some(Some(path))`: resume from `path`.
    pub resume: Option<Option<PathBuf>>,
    /// No progress bars or per-epoch lines.
    pub quiet: bool,
    /// Stop after this many optimiser steps in all (counting a resumed run's earlier ones),
    /// writing a checkpoint there, even inside an epoch.
    pub max_steps: Option<usize>,
    /// Stop after the current step when this is requested (pccn-train: on SIGINT or SIGTERM),
    /// writing a checkpoint there, even inside an epoch.
    pub interrupt: Option<Interrupt>,
}

/// What a call to [`train`] reports.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// The run folder.
    pub run_dir: PathBuf,
    /// Every epoch's record, the resumed ones included.
    pub history: Vec<EpochRecord>,
    /// The best checkpoint.
    pub best: Option<BestRecord>,
    /// Parameters of the model; `None` when nothing was trained (the model was not built).
    pub parameters: Option<usize>,
    /// Whether it trained, or found the run already done.
    pub outcome: TrainOutcome,
}

/// How a call to [`train`] ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TrainOutcome {
    /// It trained: to the experiment's last epoch, or until `max_steps`.
    Trained,
    /// It was interrupted ([`TrainOptions::interrupt`]) and stopped after a step, leaving a
    /// checkpoint there that `--resume` continues from exactly.
    Interrupted {
        /// The signal that asked for the stop.
        signal: i32,
        /// The optimiser steps taken in all.
        step: usize,
        /// The checkpoint written at the stop.
        checkpoint: PathBuf,
    },
    /// Nothing to train: a fresh run found the run folder holding a finished run of this same
    /// experiment, and left it as it was. The summary is that run's, from its newest checkpoint.
    AlreadyFinished {
        /// The newest checkpoint, which trained the last epoch.
        checkpoint: PathBuf,
    },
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
    NonFiniteLoss {
        /// The epoch, from 1.
        epoch: usize,
        /// The optimiser step that found it, from 1.
        step: usize,
        /// The value: NaN or an infinity.
        loss: f32,
        /// The newest checkpoint, left as it was.
        last_checkpoint: Option<PathBuf>,
    },
}

/// The newest checkpoint of the run folder whose files are all whole; each damaged newer one is
/// skipped with a warning.
fn newest_whole_checkpoint(store: &CheckpointStore, run_dir: &Path, quiet: bool) -> Result<Checkpoint, TrainError> {
    let all = store.list()?;
    if all.is_empty() {
        return Err(PccnError::format(run_dir, "--resume: this run folder holds no checkpoint to resume from").into());
    }
    for (_, dir) in all.iter().rev() {
        match Checkpoint::open(dir).and_then(|c| c.verify().map(|()| c)) {
            Ok(checkpoint) => return Ok(checkpoint),
            Err(e) => {
                if !quiet {
                    eprintln!("warning: skipping a damaged checkpoint: {e}");
                }
            }
        }
    }
    Err(PccnError::format(run_dir, format!("--resume: every checkpoint of this run folder is damaged ({} checked)", all.len())).into())
}

/// Trains the experiment's model on its dataset, writing checkpoints into its run folder.
///
/// A fresh run (no `resume`) into a run folder that already holds checkpoints writes nothing:
/// when they are a finished run of this experiment it reports that run
/// ([`TrainOutcome::AlreadyFinished`]), so the same command may be run again; an unfinished
/// run or another experiment's is refused, saying which.
pub fn train(experiment: &Experiment, options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    // A device this build or machine lacks is refused before any data is read.
    let devices = experiment.training_devices().iter().map(|d| d.try_device()).collect::<Result<Vec<_>, _>>()?;
    // Held until training returns: a second pccn-train on this run folder is refused.
    let _lock = RunLock::acquire(&experiment.run_dir())?;
    if options.resume.is_none() {
        let run_dir = experiment.run_dir();
        match RunFolder::inspect(experiment)? {
            RunFolder::Empty => {}
            RunFolder::Finished(checkpoint) => {
                return Ok(TrainSummary {
                    run_dir,
                    history: checkpoint.state.history,
                    best: checkpoint.state.best,
                    parameters: None,
                    outcome: TrainOutcome::AlreadyFinished { checkpoint: checkpoint.dir },
                });
            }
            taken @ (RunFolder::Unfinished(_) | RunFolder::OtherExperiment { .. }) => {
                return Err(taken.refusal(experiment).expect("a taken run folder has a refusal").into());
            }
        }
    }
    let listing = Instant::now();
    match experiment.spec().model.task() {
        Task::Segmentation => run(experiment, options, SegmentationTask::load(experiment)?, &devices, listing),
        Task::Classification => run(experiment, options, ClassificationTask::load(experiment)?, &devices, listing),
        Task::Flow => run(experiment, options, FlowTask::load(experiment)?, &devices, listing),
    }
}

/// Trains `task` on `devices` (inference devices, the experiment's training devices in order).
fn run<T: TrainingTask>(
    experiment: &Experiment,
    options: &TrainOptions,
    task: T,
    devices: &[burn::tensor::Device],
    listing: Instant,
) -> Result<TrainSummary, TrainError> {
    let listed_in = listing.elapsed().as_secs_f64();
    let run_dir = experiment.run_dir();
    // A fresh run's folder holds no checkpoint here: `train` judged it first.
    std::fs::create_dir_all(&run_dir).map_err(|e| PccnError::io(&run_dir, e))?;

    let autodiff_devices = devices.iter().map(|d| d.clone().autodiff()).collect();
    let inference_device = devices[0].clone();
    std::thread::scope(|scope| {
        let step_devices = StepDevices::start(scope, &task, autodiff_devices);
        train_epochs(experiment, options, &task, listed_in, step_devices, inference_device)
    })
}

/// The epochs, from a fresh network or the checkpoint to resume.
fn train_epochs<T: TrainingTask>(
    experiment: &Experiment,
    options: &TrainOptions,
    task: &T,
    listed_in: f64,
    step_devices: StepDevices<'_, T>,
    inference_device: burn::tensor::Device,
) -> Result<TrainSummary, TrainError> {
    let spec = experiment.spec();
    let t = &spec.training;
    let run_dir = experiment.run_dir();
    let store = CheckpointStore::new(&run_dir);
    let device = step_devices.main().clone();
    device.seed(t.seed);
    let mut model = initialized(task.build(&device)?);
    let mut optimizer = adam(experiment);
    let mut state = TrainingState {
        epoch: 0,
        step: 0,
        seed: t.seed,
        experiment: experiment.to_ron(),
        history: vec![],
        best: None,
        batches_done: 0,
        partial_loss_sum: 0.0,
        partial_points: 0,
        class_names: task.class_names(),
        checksums: Default::default(),
    };
    let mut last_checkpoint = None;
    if let Some(from) = &options.resume {
        let checkpoint = match from {
            Some(path) => {
                let checkpoint = Checkpoint::open(path)?;
                checkpoint.verify()?;
                checkpoint
            }
            None => newest_whole_checkpoint(&store, &run_dir, options.quiet)?,
        };
        model = checkpoint.load_model(model)?;
        optimizer = checkpoint.load_optimizer(optimizer)?;
        let experiment_text = state.experiment.clone();
        state = checkpoint.state.clone();
        state.experiment = experiment_text;
        last_checkpoint = Some(checkpoint.dir.clone());
    }
    write_atomically(&run_dir.join("experiment.ron"), experiment.to_ron().as_bytes())?;

    let (parameters, megabytes) = model_size(&model);
    let progress = Progress::new(t.epochs, state.epoch, options.quiet);
    progress.println(&format!(
        "training {} ({}) on {}: {parameters} parameters ({megabytes:.2} MB), {} (data ready in {listed_in:.1} s), run folder {}",
        spec.name,
        spec.model.name(),
        experiment.training_devices().iter().map(ToString::to_string).collect::<Vec<_>>().join(", "),
        task.describe(),
        run_dir.display()
    ));

    let mut model = Some(model);
    let mut curves_failed = false;
    for epoch in state.epoch..t.epochs {
        let started = Instant::now();
        let lr = learning_rate(&t.schedule, t.learning_rate, epoch, t.epochs);
        let order = shuffled(task.train_len(), data_order_seed(t.seed, epoch));
        let batches: Vec<&[usize]> = order.chunks(t.batch_size).collect();
        // A checkpoint written inside this epoch: its first batches are done.
        let skip = std::mem::take(&mut state.batches_done).min(batches.len());
        let (mut loss_sum, mut points) = (std::mem::take(&mut state.partial_loss_sum), std::mem::take(&mut state.partial_points));
        // Points trained before a resume inside this epoch count in the checkpoint, not in the speed.
        let points_before = points;
        progress.start_epoch(batches.len());
        let remaining = &batches[skip..];
        // Time the step spent waiting for its batch: the loader must not be what training waits on.
        let (mut waited, mut step_done) = (std::time::Duration::ZERO, Instant::now());
        // Batches are read, sampled, augmented and searched on prefetch threads while the step
        // before runs; what a batch holds depends only on the seed, the epoch and its position.
        let stopped = for_each_prefetched(
            remaining.len(),
            t.prefetch,
            |i| task.prepare(remaining[i], epoch),
            |i, prepared| {
                let b = skip + i;
                waited += step_done.elapsed();
                let step = |model: &mut Option<T::Model>| -> Result<f32, TrainError> {
                    let current = model.take().expect("the model is in hand between steps");
                    let StepGradients { loss: value, points: batch_points, grads } = step_devices.gradients(task, &current, prepared?)?;
                    if !value.is_finite() {
                        return Err(TrainError::NonFiniteLoss {
                            epoch: epoch + 1,
                            step: state.step + 1,
                            loss: value,
                            last_checkpoint: last_checkpoint.clone(),
                        });
                    }
                    *model = Some(optimizer.step(lr, current, grads));
                    points += batch_points;
                    Ok(value)
                };
                match step(&mut model) {
                    Err(e) => return ControlFlow::Break(Stop::Failed(e)),
                    Ok(value) => {
                        state.step += 1;
                        loss_sum += value as f64;
                    }
                }
                progress.batch(loss_sum / (b + 1) as f64, (points - points_before) as f64 / started.elapsed().as_secs_f64());
                step_done = Instant::now();
                if let Some(signal) = interrupted(options) {
                    // Even after the epoch's last batch: its validation can wait for the resume.
                    return ControlFlow::Break(Stop::Paused { batches_done: b + 1, signal: Some(signal) });
                }
                if options.max_steps.is_some_and(|max| state.step >= max) && b + 1 < batches.len() {
                    return ControlFlow::Break(Stop::Paused { batches_done: b + 1, signal: None });
                }
                ControlFlow::Continue(())
            },
        );
        match stopped {
            Some(Stop::Failed(e)) => {
                progress.finish();
                return Err(e);
            }
            Some(Stop::Paused { batches_done, signal }) => {
                state.batches_done = batches_done;
                state.partial_loss_sum = loss_sum;
                state.partial_points = points;
                let model = model.as_ref().expect("the model is in hand between steps");
                let checkpoint = store.save(model, &optimizer, &state, t.keep_last)?;
                progress.finish();
                let outcome = match signal {
                    Some(signal) => {
                        progress.println(&format!(
                            "{} received: stopped after step {}, inside epoch {}: checkpoint written",
                            signal_name(signal),
                            state.step,
                            epoch + 1
                        ));
                        TrainOutcome::Interrupted { signal, step: state.step, checkpoint }
                    }
                    None => {
                        progress.println(&format!(
                            "stopped after step {} (--steps), inside epoch {}: checkpoint written",
                            state.step,
                            epoch + 1
                        ));
                        TrainOutcome::Trained
                    }
                };
                return Ok(TrainSummary { run_dir, history: state.history, best: state.best, parameters: Some(parameters), outcome });
            }
            None => {}
        }
        let model_ref = model.as_ref().expect("the model is in hand between steps");
        let train_seconds = started.elapsed().as_secs_f64();

        let validation = task.validate(&model_ref.valid(), &inference_device)?;
        let record = EpochRecord {
            epoch: epoch + 1,
            step: state.step,
            learning_rate: lr,
            train_loss: loss_sum / batches.len().max(1) as f64,
            validation: validation.as_ref().map(|v| v.metrics.iter().map(|(k, v)| (k.to_string(), *v)).collect()).unwrap_or_default(),
            seconds: started.elapsed().as_secs_f64(),
            points_per_second: (points - points_before) as f64 / train_seconds,
            data_wait: waited.as_secs_f64() / train_seconds.max(1e-9),
        };
        state.epoch = epoch + 1;
        let score = validation.as_ref().and_then(|v| v.score);
        let is_best = match (&state.best, score) {
            (_, None) => false,
            (None, Some(_)) => true,
            (Some(best), Some((_, v, higher))) => {
                if higher {
                    v > best.value
                } else {
                    v < best.value
                }
            }
        };
        let due = (epoch + 1) % t.checkpoint_every == 0 || epoch + 1 == t.epochs;
        if let (true, true, Some((metric, value, _))) = (is_best, due, score) {
            state.best = Some(BestRecord { checkpoint: format!("epoch-{:04}", epoch + 1), metric: metric.into(), value, epoch: epoch + 1 });
        }
        let summary = validation.map_or_else(|| "no validation split".to_string(), |v| v.summary);
        progress.end_epoch(&epoch_line(&record, t.epochs, &summary));
        state.history.push(record);
        if due {
            last_checkpoint = Some(store.save(model_ref, &optimizer, &state, t.keep_last)?);
        }
        write_history(&run_dir, &state.history)?;
        // The pictures are for people: a failure to draw them is said once, not fatal.
        if let Err(e) = crate::viz::write_training_curves(&run_dir, &state.history)
            && !curves_failed
        {
            curves_failed = true;
            progress.println(&format!("warning: no training curves: {e}"));
        }
        // A signal during validation: stop here, before the next epoch starts.
        if let Some(signal) = interrupted(options).filter(|_| epoch + 1 < t.epochs) {
            let checkpoint = match (due, &last_checkpoint) {
                (true, Some(written)) => written.clone(),
                _ => {
                    state.batches_done = 0;
                    store.save(model_ref, &optimizer, &state, t.keep_last)?
                }
            };
            progress.finish();
            progress.println(&format!(
                "{} received: stopped after step {}, at the end of epoch {}: checkpoint written",
                signal_name(signal),
                state.step,
                epoch + 1
            ));
            let outcome = TrainOutcome::Interrupted { signal, step: state.step, checkpoint };
            return Ok(TrainSummary { run_dir, history: state.history, best: state.best, parameters: Some(parameters), outcome });
        }
        if options.max_steps.is_some_and(|max| state.step >= max) && epoch + 1 < t.epochs {
            if !due {
                state.batches_done = 0;
                store.save(model_ref, &optimizer, &state, t.keep_last)?;
            }
            progress.println(&format!("stopped after step {} (--steps), at the end of epoch {}", state.step, epoch + 1));
            break;
        }
    }
    progress.finish();
    Ok(TrainSummary { run_dir, history: state.history, best: state.best, parameters: Some(parameters), outcome: TrainOutcome::Trained })
}

/// Why an epoch's batches stopped before the end.
enum Stop {
    /// A step failed (unreadable data, a non-finite loss).
    Failed(TrainError),
    /// Stopped on purpose after `batches_done` batches of the epoch: `--steps` was reached
    /// (`signal: None`), or a stop was requested ([`TrainOptions::interrupt`]).
    Paused { batches_done: usize, signal: Option<i32> },
}

/// The signal that asked training to stop, if one has.
fn interrupted(options: &TrainOptions) -> Option<i32> {
    options.interrupt.as_ref().and_then(Interrupt::requested)
}

/// `model` with every parameter given its value now, in the network's order. burn initialises a
/// parameter when it is first used, drawing from the device's random numbers then: without this,
/// a network used first by a forward pass and one forked onto replicas first would start from
/// different values.
fn initialized<M: Module>(model: M) -> M {
    struct Touch;
    impl ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    model.visit(&mut Touch);
    model
}

/// Adam with the experiment's settings.
fn adam(experiment: &Experiment) -> ModuleOptimizer {
    let t = &experiment.spec().training;
    let decay = (t.weight_decay > 0.0).then(|| WeightDecayConfig::new(t.weight_decay as f32));
    AdamConfig::new().with_beta_1(t.adam.beta1).with_beta_2(t.adam.beta2).with_epsilon(t.adam.epsilon).with_weight_decay(decay).init()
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

fn epoch_line(r: &EpochRecord, epochs: usize, validation: &str) -> String {
    format!(
        "epoch {}/{epochs}  step {}  lr {:.2e}  loss {:.4}  {validation}  {:.1}s  {:.0} points/s  data wait {:.0}%",
        r.epoch,
        r.step,
        r.learning_rate,
        r.train_loss,
        r.seconds,
        r.points_per_second,
        100.0 * r.data_wait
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
