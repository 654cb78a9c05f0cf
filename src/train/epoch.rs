//! One epoch's batches: shuffled by the seed and the epoch, prepared on prefetch threads while
//! the step before runs, one optimiser step each, stopping early for `--steps` or a signal.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use burn::optim::ModuleOptimizer;

use super::data_parallel::{StepDevices, StepGradients};
use super::options::TrainOptions;
use super::progress::Progress;
use super::schedule::learning_rate;
use super::task::TrainingTask;
use super::train_error::TrainError;
use crate::checkpoint::{TrainingState, data_order_seed};
use crate::config::TrainingSpec;
use crate::data::for_each_prefetched;
use crate::rng::SplitMix64;

/// What an epoch's batches need besides the network, the optimiser and the state.
pub(super) struct Epoch<'r, 'scope, T: TrainingTask> {
    /// The task, its data and its network.
    pub task: &'r T,
    /// Where the steps run.
    pub step_devices: &'r StepDevices<'scope, T>,
    /// The experiment's `training` section.
    pub training: &'r TrainingSpec,
    /// When to stop early.
    pub options: &'r TrainOptions,
    /// The bars and lines.
    pub progress: &'r Progress,
    /// The epoch, from 0.
    pub epoch: usize,
    /// When it started (its speed counts from here).
    pub started: Instant,
}

/// How an epoch's batches ended.
pub(super) enum EpochEnd {
    /// Every batch was trained.
    Finished(FinishedEpoch),
    /// A step failed (unreadable data, a non-finite loss).
    Failed(TrainError),
    /// Stopped on purpose after `batches_done` batches of the epoch: `--steps` was reached
    /// (`signal: None`), or a stop was requested ([`TrainOptions::interrupt`]).
    Paused {
        /// Batches of the epoch trained, those before a resume included.
        batches_done: usize,
        /// The signal that asked for the stop.
        signal: Option<i32>,
        /// The sum of their losses.
        loss_sum: f64,
        /// The points they covered.
        points: usize,
    },
}

/// An epoch whose batches all trained.
pub(super) struct FinishedEpoch {
    /// Its learning rate.
    pub learning_rate: f64,
    /// The sum of its batches' losses.
    pub loss_sum: f64,
    /// Its batches.
    pub batches: usize,
    /// Points trained in this process (not those before a resume inside the epoch).
    pub new_points: usize,
    /// Time the steps waited for their batches.
    pub waited: Duration,
}

impl<T: TrainingTask> Epoch<'_, '_, T> {
    /// Trains the epoch's batches from where `state` says it stands (a checkpoint written
    /// inside the epoch skips the batches already done), updating `model`, `optimizer` and
    /// `state.step`; `on_step` hears each step's number and loss.
    pub(super) fn train(
        &self,
        model: &mut Option<T::Model>,
        optimizer: &mut ModuleOptimizer,
        state: &mut TrainingState,
        last_checkpoint: &Option<PathBuf>,
        on_step: &mut dyn FnMut(usize, f32),
    ) -> EpochEnd {
        let (t, epoch, task) = (self.training, self.epoch, self.task);
        let lr = learning_rate(&t.schedule, t.learning_rate, epoch, t.epochs);
        let order = shuffled(task.train_len(), data_order_seed(t.seed, epoch));
        let batches: Vec<&[usize]> = order.chunks(t.batch_size).collect();
        // A checkpoint written inside this epoch: its first batches are done.
        let skip = std::mem::take(&mut state.batches_done).min(batches.len());
        let (mut loss_sum, mut points) = (std::mem::take(&mut state.partial_loss_sum), std::mem::take(&mut state.partial_points));
        // Points trained before a resume inside this epoch count in the checkpoint, not in the speed.
        let points_before = points;
        self.progress.start_epoch(batches.len());
        let remaining = &batches[skip..];
        // Time the step spent waiting for its batch: the loader must not be what training waits on.
        let (mut waited, mut step_done) = (Duration::ZERO, Instant::now());
        // Batches are read, sampled, augmented and searched on prefetch threads while the step
        // before runs; what a batch holds depends only on the seed, the epoch and its position.
        let stopped = for_each_prefetched(
            remaining.len(),
            t.prefetch,
            |i| task.prepare(remaining[i], epoch),
            |i, prepared| {
                let b = skip + i;
                waited += step_done.elapsed();
                let step = |model: &mut Option<T::Model>| -> Result<(f32, usize), TrainError> {
                    let current = model.take().expect("the model is in hand between steps");
                    let StepGradients { loss, points, grads } = self.step_devices.gradients(task, &current, prepared?)?;
                    if !loss.is_finite() {
                        let last_checkpoint = last_checkpoint.clone();
                        return Err(TrainError::NonFiniteLoss { epoch: epoch + 1, step: state.step + 1, loss, last_checkpoint });
                    }
                    *model = Some(optimizer.step(lr, current, grads));
                    Ok((loss, points))
                };
                match step(model) {
                    Err(e) => return ControlFlow::Break(EpochEnd::Failed(e)),
                    Ok((loss, batch_points)) => {
                        state.step += 1;
                        on_step(state.step, loss);
                        loss_sum += loss as f64;
                        points += batch_points;
                    }
                }
                self.progress.batch(loss_sum / (b + 1) as f64, (points - points_before) as f64 / self.started.elapsed().as_secs_f64());
                step_done = Instant::now();
                if let Some(signal) = self.options.interrupted() {
                    // Even after the epoch's last batch: its validation can wait for the resume.
                    return ControlFlow::Break(EpochEnd::Paused { batches_done: b + 1, signal: Some(signal), loss_sum, points });
                }
                if self.options.max_steps.is_some_and(|max| state.step >= max) && b + 1 < batches.len() {
                    return ControlFlow::Break(EpochEnd::Paused { batches_done: b + 1, signal: None, loss_sum, points });
                }
                ControlFlow::Continue(())
            },
        );
        stopped.unwrap_or(EpochEnd::Finished(FinishedEpoch {
            learning_rate: lr,
            loss_sum,
            batches: batches.len(),
            new_points: points - points_before,
            waited,
        }))
    }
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
