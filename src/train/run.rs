//! One training run: the network, the optimiser and the training state carried from epoch to
//! epoch, with one method per concern: starting (fresh or resumed), an epoch's end (validation,
//! the best checkpoint, saving, the history and curves), and stopping (`--steps`, a signal).
//! The batches of an epoch are [`super::epoch`]'s.

use std::path::PathBuf;
use std::time::Instant;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::{Device, Tensor};

use super::best::is_better;
use super::data_parallel::StepDevices;
use super::epoch::{Epoch, EpochEnd, FinishedEpoch};
use super::event_log::EventLog;
use super::interrupt::signal_name;
use super::options::TrainOptions;
use super::progress::Progress;
use super::summary::{TrainOutcome, TrainSummary};
use super::task::TrainingTask;
use super::train_error::TrainError;
use crate::checkpoint::{BestRecord, Checkpoint, CheckpointStore, EpochRecord, TrainingState};
use crate::error::{PccnError, Result};
use crate::experiment::Experiment;
use crate::io::write_atomically;
use crate::models::model_size;

/// A run in progress.
pub(super) struct Run<'a, 'scope, T: TrainingTask> {
    experiment: &'a Experiment,
    options: &'a TrainOptions,
    task: &'a T,
    step_devices: StepDevices<'scope, T>,
    inference_device: Device,
    run_dir: PathBuf,
    store: CheckpointStore,
    progress: Progress,
    /// In hand between steps; `None` only while a step holds it.
    model: Option<T::Model>,
    optimizer: ModuleOptimizer,
    state: TrainingState,
    /// The newest checkpoint written or resumed from (named when the loss turns non-finite).
    last_checkpoint: Option<PathBuf>,
    parameters: usize,
    curves_failed: bool,
    /// The TensorBoard log; `None` once it failed (said once: it is for people, like the curves).
    events: Option<EventLog>,
}

impl<'a, 'scope, T: TrainingTask> Run<'a, 'scope, T> {
    /// A fresh network, or the checkpoint `options.resume` names; writes the run folder's
    /// `experiment.ron` and prints what is trained on what.
    pub(super) fn start(
        experiment: &'a Experiment,
        options: &'a TrainOptions,
        task: &'a T,
        step_devices: StepDevices<'scope, T>,
        inference_device: Device,
        listed_in: f64,
    ) -> Result<Self, TrainError> {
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
            let checkpoint = checkpoint_to_resume(from.as_deref(), &store, &run_dir, options.quiet)?;
            model = checkpoint.load_model(model)?;
            optimizer = checkpoint.load_optimizer(optimizer)?;
            // The experiment is the one given now.
            let experiment_text = std::mem::take(&mut state.experiment);
            state = checkpoint.state.clone();
            state.experiment = experiment_text;
            last_checkpoint = Some(checkpoint.dir.clone());
        }
        write_atomically(&run_dir.join("experiment.ron"), experiment.to_ron().as_bytes())?;
        let (parameters, megabytes) = model_size(&model);
        let progress = Progress::new(t.epochs, state.epoch, options.quiet);
        let events = EventLog::open(&run_dir, state.step).map_err(|e| progress.println(&format!("warning: no TensorBoard log: {e}"))).ok();
        progress.println(&format!(
            "training {} ({}) on {}: {parameters} parameters ({megabytes:.2} MB), {} (data ready in {listed_in:.1} s), run folder {}",
            spec.name,
            spec.model.name(),
            experiment.training_devices().iter().map(ToString::to_string).collect::<Vec<_>>().join(", "),
            task.describe(),
            run_dir.display()
        ));
        Ok(Run {
            experiment,
            options,
            task,
            step_devices,
            inference_device,
            run_dir,
            store,
            progress,
            model: Some(model),
            optimizer,
            state,
            last_checkpoint,
            parameters,
            curves_failed: false,
            events,
        })
    }

    /// Every epoch left, to the experiment's last or until a stop.
    pub(super) fn train(mut self) -> Result<TrainSummary, TrainError> {
        let epochs = self.experiment.spec().training.epochs;
        for epoch in self.state.epoch..epochs {
            let started = Instant::now();
            let batches = Epoch {
                task: self.task,
                step_devices: &self.step_devices,
                training: &self.experiment.spec().training,
                options: self.options,
                progress: &self.progress,
                epoch,
                started,
            };
            let (events, progress) = (&mut self.events, &self.progress);
            let mut log_step = |step: usize, loss: f32| log_scalars(events, progress, step, &[("train/loss".to_string(), loss as f64)]);
            let end = batches.train(&mut self.model, &mut self.optimizer, &mut self.state, &self.last_checkpoint, &mut log_step);
            let finished = match end {
                EpochEnd::Failed(e) => {
                    self.progress.finish();
                    return Err(e);
                }
                EpochEnd::Paused { batches_done, signal, loss_sum, points } => {
                    return self.pause_inside_epoch(epoch, batches_done, signal, loss_sum, points);
                }
                EpochEnd::Finished(finished) => finished,
            };
            let due = self.end_epoch(epoch, started, finished)?;
            if let Some(stop) = self.stop_at_epoch_end(epoch, due)? {
                return Ok(stop);
            }
        }
        self.progress.finish();
        Ok(self.summary(TrainOutcome::Trained))
    }

    /// Validates, keeps the best, saves when due, and writes the history and the curves; returns
    /// whether a checkpoint was due.
    fn end_epoch(&mut self, epoch: usize, started: Instant, finished: FinishedEpoch) -> Result<bool, TrainError> {
        let t = &self.experiment.spec().training;
        let model = self.model.as_ref().expect("the model is in hand between steps");
        let train_seconds = started.elapsed().as_secs_f64();
        let validation = self.task.validate(&model.valid(), &self.inference_device)?;
        let record = EpochRecord {
            epoch: epoch + 1,
            step: self.state.step,
            learning_rate: finished.learning_rate,
            train_loss: finished.loss_sum / finished.batches.max(1) as f64,
            validation: validation.as_ref().map(|v| v.metrics.iter().map(|(k, v)| (k.to_string(), *v)).collect()).unwrap_or_default(),
            seconds: started.elapsed().as_secs_f64(),
            points_per_second: finished.new_points as f64 / train_seconds,
            data_wait: finished.waited.as_secs_f64() / train_seconds.max(1e-9),
        };
        self.state.epoch = epoch + 1;
        let score = validation.as_ref().and_then(|v| v.score);
        let due = (epoch + 1).is_multiple_of(t.checkpoint_every) || epoch + 1 == t.epochs;
        if let (true, Some((metric, value, higher))) = (due, score)
            && is_better(self.state.best.as_ref(), value, higher)
        {
            let checkpoint = format!("epoch-{:04}", epoch + 1);
            self.state.best = Some(BestRecord { checkpoint, metric: metric.into(), value, epoch: epoch + 1 });
        }
        log_scalars(&mut self.events, &self.progress, self.state.step, &epoch_scalars(&record, validation.as_ref()));
        let summary = validation.map_or_else(|| "no validation split".to_string(), |v| v.summary);
        self.progress.end_epoch(&epoch_line(&record, t.epochs, &summary));
        self.state.history.push(record);
        if due {
            self.last_checkpoint = Some(self.save()?);
        }
        write_history(&self.run_dir, &self.state.history)?;
        self.draw_curves();
        Ok(due)
    }

    /// The training curves; a failure to draw them is said once, not fatal (they are for
    /// people).
    fn draw_curves(&mut self) {
        if let Err(e) = crate::viz::write_training_curves(&self.run_dir, &self.state.history)
            && !self.curves_failed
        {
            self.curves_failed = true;
            self.progress.println(&format!("warning: no training curves: {e}"));
        }
    }

    /// A checkpoint of the network, the optimiser and the state now.
    fn save(&self) -> Result<PathBuf> {
        let model = self.model.as_ref().expect("the model is in hand between steps");
        self.store.save(model, &self.optimizer, &self.state, self.experiment.spec().training.keep_last)
    }

    /// Stopped inside epoch `epoch` after `batches_done` of its batches (`--steps`, or a
    /// signal): a checkpoint there, from which `--resume` continues exactly.
    fn pause_inside_epoch(
        mut self,
        epoch: usize,
        batches_done: usize,
        signal: Option<i32>,
        loss_sum: f64,
        points: usize,
    ) -> Result<TrainSummary, TrainError> {
        self.state.batches_done = batches_done;
        self.state.partial_loss_sum = loss_sum;
        self.state.partial_points = points;
        let checkpoint = self.save()?;
        self.progress.finish();
        let (step, epoch) = (self.state.step, epoch + 1);
        let outcome = match signal {
            Some(signal) => {
                let name = signal_name(signal);
                self.progress.println(&format!("{name} received: stopped after step {step}, inside epoch {epoch}: checkpoint written"));
                TrainOutcome::Interrupted { signal, step, checkpoint }
            }
            None => {
                self.progress.println(&format!("stopped after step {step} (--steps), inside epoch {epoch}: checkpoint written"));
                TrainOutcome::Trained
            }
        };
        Ok(self.summary(outcome))
    }

    /// After epoch `epoch` (not the last): a signal or `--steps` stops the run here, with a
    /// checkpoint (the epoch's own when one was `due`).
    fn stop_at_epoch_end(&mut self, epoch: usize, due: bool) -> Result<Option<TrainSummary>, TrainError> {
        let epochs = self.experiment.spec().training.epochs;
        if epoch + 1 >= epochs {
            return Ok(None);
        }
        let step = self.state.step;
        if let Some(signal) = self.options.interrupted() {
            let checkpoint = match (due, &self.last_checkpoint) {
                (true, Some(written)) => written.clone(),
                _ => {
                    self.state.batches_done = 0;
                    self.save()?
                }
            };
            self.progress.finish();
            let name = signal_name(signal);
            self.progress
                .println(&format!("{name} received: stopped after step {step}, at the end of epoch {}: checkpoint written", epoch + 1));
            return Ok(Some(self.summary(TrainOutcome::Interrupted { signal, step, checkpoint })));
        }
        if self.options.max_steps.is_some_and(|max| step >= max) {
            if !due {
                self.state.batches_done = 0;
                self.save()?;
            }
            self.progress.println(&format!("stopped after step {step} (--steps), at the end of epoch {}", epoch + 1));
            self.progress.finish();
            return Ok(Some(self.summary(TrainOutcome::Trained)));
        }
        Ok(None)
    }

    /// What the run reports.
    fn summary(&self, outcome: TrainOutcome) -> TrainSummary {
        TrainSummary {
            run_dir: self.run_dir.clone(),
            history: self.state.history.clone(),
            best: self.state.best.clone(),
            parameters: Some(self.parameters),
            outcome,
        }
    }
}

/// The checkpoint at `from`, verified, or (`None`) the newest whole one of the run folder.
fn checkpoint_to_resume(
    from: Option<&std::path::Path>,
    store: &CheckpointStore,
    run_dir: &std::path::Path,
    quiet: bool,
) -> Result<Checkpoint, TrainError> {
    match from {
        Some(path) => {
            let checkpoint = Checkpoint::open(path)?;
            checkpoint.verify()?;
            Ok(checkpoint)
        }
        None => newest_whole_checkpoint(store, run_dir, quiet),
    }
}

/// The newest checkpoint of the run folder whose files are all whole; each damaged newer one is
/// skipped with a warning.
fn newest_whole_checkpoint(store: &CheckpointStore, run_dir: &std::path::Path, quiet: bool) -> Result<Checkpoint, TrainError> {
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

/// Logs `scalars` at `step` to TensorBoard; the first failure is said and ends the log.
fn log_scalars(events: &mut Option<EventLog>, progress: &Progress, step: usize, scalars: &[(String, f64)]) {
    if let Some(log) = events
        && let Err(e) = log.scalars(step, scalars)
    {
        progress.println(&format!("warning: the TensorBoard log stops here: {e}"));
        *events = None;
    }
}

/// What TensorBoard shows of an epoch: `train/...` from its record, `validation/<metric>` and
/// `validation/iou/<class>`.
fn epoch_scalars(record: &EpochRecord, validation: Option<&super::task::Validation>) -> Vec<(String, f64)> {
    let mut scalars = vec![
        ("train/epoch_loss".to_string(), record.train_loss),
        ("train/learning_rate".to_string(), record.learning_rate),
        ("train/points_per_second".to_string(), record.points_per_second),
        ("train/data_wait".to_string(), record.data_wait),
        ("train/epoch_seconds".to_string(), record.seconds),
    ];
    if let Some(v) = validation {
        scalars.extend(v.metrics.iter().map(|(name, value)| (format!("validation/{name}"), *value)));
        scalars.extend(v.per_class_iou.iter().map(|(class, iou)| (format!("validation/iou/{class}"), *iou)));
    }
    scalars
}

/// The line printed at the end of an epoch.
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
