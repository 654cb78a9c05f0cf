//! The gradients of one training step, on one device or data-parallel over several.
//!
//! Several devices use burn's multi-device machinery (the strategy burn-train calls
//! "optimiser on the main device"): the network is forked onto each device
//! ([`Module::fork`]), each replica computes the gradients of its share of the batch on a
//! thread of its own, and the gradients are moved to the first device
//! ([`GradientsParams::to_device`]) and summed there ([`GradientsAccumulator`]) for one optimiser
//! step. Each share's loss sum is divided by the whole batch's totals ([`LossSum::share_of`]),
//! so the summed gradients are those of the whole batch's loss on one device.
//!
//! What differs from one device: batch norm normalises each share by its own statistics (as
//! PyTorch's DDP does without SyncBatchNorm), and the running statistics become the mean of the
//! replicas' (burn's `RunningState` keeps one value per thread and averages them).

use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::Scope;

use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::tensor::Device;

use super::task::{LossSum, TrainingTask};
use crate::error::{PccnError, Result};

/// One step's gradients, on the first device.
pub struct StepGradients {
    /// The batch's loss (its mean terms plus the regulariser).
    pub loss: f32,
    /// Points the batch covered.
    pub points: usize,
    /// Gradients of `loss` with respect to the network's parameters.
    pub grads: GradientsParams,
}

/// Where a step's gradients are computed.
pub enum StepDevices<'scope, T: TrainingTask> {
    /// One device, on the training thread.
    Single(Device),
    /// A replica per device, each on its own thread (started once, for the whole run: burn's
    /// batch-norm running statistics are kept per thread).
    Replicas(Replicas<'scope, T>),
}

impl<'scope, T: TrainingTask + 'scope> StepDevices<'scope, T> {
    /// One device, or one worker thread per device when there are several (`devices` are
    /// autodiff devices; the first holds the network and the optimiser).
    pub fn start<'env>(scope: &'scope Scope<'scope, 'env>, task: &'scope T, devices: Vec<Device>) -> Self {
        match devices.len() {
            0 => panic!("training needs a device"),
            1 => StepDevices::Single(devices.into_iter().next().expect("one device")),
            _ => StepDevices::Replicas(Replicas::start(scope, task, devices)),
        }
    }

    /// The first device: where the network, the optimiser and validation live.
    pub fn main(&self) -> &Device {
        match self {
            StepDevices::Single(device) => device,
            StepDevices::Replicas(replicas) => &replicas.devices[0],
        }
    }

    /// The gradients of the loss of `batch`, a whole batch of examples.
    pub fn gradients(&self, task: &T, model: &T::Model, batch: Vec<T::Example>) -> Result<StepGradients> {
        match self {
            StepDevices::Single(device) => {
                let sum = task.loss_sum(model, batch, device)?;
                let (weight, examples, points) = (sum.weight, sum.examples, sum.points);
                let loss = sum.share_of(weight, examples);
                let value: f32 = loss.clone().into_scalar();
                Ok(StepGradients { loss: value, points, grads: GradientsParams::from_grads(loss.backward(), model) })
            }
            StepDevices::Replicas(replicas) => replicas.gradients(model, batch),
        }
    }
}

/// What the training thread sends a replica.
enum ToReplica<M, E> {
    /// Fork `model` onto your device and find the loss sum of `share`.
    Share { model: M, share: Vec<E> },
    /// The whole batch's totals: divide, then find the gradients.
    Totals { weight: f64, examples: usize },
    /// Another replica failed: drop this step.
    Drop,
}

/// What a replica answers.
enum FromReplica {
    /// The totals of its share's loss sum.
    Sum { weight: f64, examples: usize, points: usize },
    /// Its part of the loss and its gradients (on its device).
    Gradients { loss: f32, grads: GradientsParams },
    /// It could not: the error, or the panic's message.
    Failed(PccnError),
}

/// Worker threads holding a replica of the network each.
pub struct Replicas<'scope, T: TrainingTask> {
    devices: Vec<Device>,
    to_replicas: Vec<Sender<ToReplica<T::Model, T::Example>>>,
    from_replicas: Receiver<(usize, FromReplica)>,
    _task: std::marker::PhantomData<&'scope T>,
}

impl<'scope, T: TrainingTask + 'scope> Replicas<'scope, T> {
    fn start<'env>(scope: &'scope Scope<'scope, 'env>, task: &'scope T, devices: Vec<Device>) -> Self {
        let (answers, from_replicas) = channel();
        let to_replicas = devices
            .iter()
            .enumerate()
            .map(|(replica, device)| {
                let (to_replica, orders) = channel();
                let (answers, device) = (answers.clone(), device.clone());
                std::thread::Builder::new()
                    .name(format!("pccn-replica-{replica}"))
                    .spawn_scoped(scope, move || serve(task, replica, device, orders, answers))
                    .expect("a replica thread starts");
                to_replica
            })
            .collect();
        Replicas { devices, to_replicas, from_replicas, _task: std::marker::PhantomData }
    }

    fn gradients(&self, model: &T::Model, batch: Vec<T::Example>) -> Result<StepGradients> {
        let shares = split(batch, self.devices.len());
        let active: Vec<usize> = (0..shares.len()).collect();
        for (replica, share) in shares.into_iter().enumerate() {
            self.send(replica, ToReplica::Share { model: model.clone(), share })?;
        }
        // First the totals of every share, then the gradients of each share divided by them.
        let sums = self.collect(&active)?;
        let (mut weight, mut examples, mut points) = (0.0, 0, 0);
        for answer in &sums {
            if let FromReplica::Sum { weight: w, examples: e, points: p } = answer {
                (weight, examples, points) = (weight + w, examples + e, points + p);
            }
        }
        for &replica in &active {
            self.send(replica, ToReplica::Totals { weight, examples })?;
        }
        let mut loss = 0.0f32;
        let mut accumulator = GradientsAccumulator::<T::Model>::new();
        // Summed in replica order, whatever order they finished in: the same run gives the same sums.
        for answer in self.collect(&active)? {
            if let FromReplica::Gradients { loss: part, grads } = answer {
                loss += part;
                accumulator.accumulate(model, grads.to_device(&self.devices[0], model));
            }
        }
        Ok(StepGradients { loss, points, grads: accumulator.grads() })
    }

    fn send(&self, replica: usize, order: ToReplica<T::Model, T::Example>) -> Result<()> {
        self.to_replicas[replica].send(order).map_err(|_| replica_gone(replica))
    }

    /// One answer from each of `active`, in their order; the first failure tells the others to
    /// drop the step (when they were about to divide) and is returned.
    fn collect(&self, active: &[usize]) -> Result<Vec<FromReplica>> {
        let mut answers: Vec<Option<FromReplica>> = (0..self.devices.len()).map(|_| None).collect();
        let mut failure = None;
        for _ in active {
            let (replica, answer) =
                self.from_replicas.recv().map_err(|_| PccnError::Unsupported("every training replica stopped unexpectedly".into()))?;
            match answer {
                FromReplica::Failed(e) => failure = failure.or(Some(e)),
                answer => answers[replica] = Some(answer),
            }
        }
        if let Some(e) = failure {
            for (replica, answer) in answers.iter().enumerate() {
                if matches!(answer, Some(FromReplica::Sum { .. })) {
                    self.send(replica, ToReplica::Drop)?;
                }
            }
            return Err(e);
        }
        Ok(active.iter().map(|&r| answers[r].take().expect("every active replica answered")).collect())
    }
}

fn replica_gone(replica: usize) -> PccnError {
    PccnError::Unsupported(format!("the training replica {replica} stopped unexpectedly"))
}

/// A replica's thread: one step after another until the training thread hangs up.
fn serve<T: TrainingTask>(
    task: &T,
    replica: usize,
    device: Device,
    orders: Receiver<ToReplica<T::Model, T::Example>>,
    answers: Sender<(usize, FromReplica)>,
) {
    let answer = |message| answers.send((replica, message)).is_ok();
    while let Ok(order) = orders.recv() {
        let ToReplica::Share { model, share } = order else { continue };
        // Everything that may panic runs under `caught`: a replica that died without answering
        // would leave the training thread waiting for it.
        let forked_and_summed = caught(&device, || {
            let forked = model.fork(&device);
            let sum = task.loss_sum(&forked, share, &device)?;
            Ok((forked, sum))
        });
        let (forked, sum) = match forked_and_summed {
            Ok(done) => done,
            Err(e) => {
                if !answer(FromReplica::Failed(e)) {
                    return;
                }
                continue;
            }
        };
        if !answer(FromReplica::Sum { weight: sum.weight, examples: sum.examples, points: sum.points }) {
            return;
        }
        let (weight, examples) = match orders.recv() {
            Ok(ToReplica::Totals { weight, examples }) => (weight, examples),
            Ok(_) => continue,
            Err(_) => return,
        };
        let message = match caught(&device, || Ok(share_gradients(sum, weight, examples, &forked))) {
            Ok((loss, grads)) => FromReplica::Gradients { loss, grads },
            Err(e) => FromReplica::Failed(e),
        };
        if !answer(message) {
            return;
        }
    }
}

fn share_gradients<M: Module>(sum: LossSum, weight: f64, examples: usize, model: &M) -> (f32, GradientsParams) {
    let loss = sum.share_of(weight, examples);
    let value: f32 = loss.clone().into_scalar();
    (value, GradientsParams::from_grads(loss.backward(), model))
}

/// `work`, with a panic turned into an error naming the device.
fn caught<R>(device: &Device, work: impl FnOnce() -> Result<R>) -> Result<R> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).unwrap_or_else(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        Err(PccnError::Unsupported(format!("the training replica on {device:?} failed: {message}")))
    })
}

/// `batch` in `parts` contiguous shares whose sizes differ by at most one; a batch smaller than
/// `parts` gives one share per example.
pub fn split<E>(batch: Vec<E>, parts: usize) -> Vec<Vec<E>> {
    let n = batch.len();
    let parts = parts.min(n).max(1);
    let mut rest = batch.into_iter();
    (0..parts).map(|p| rest.by_ref().take((p + 1) * n / parts - p * n / parts).collect()).collect()
}

#[cfg(test)]
mod tests {
    use super::split;

    #[test]
    fn shares_are_contiguous_and_even() {
        assert_eq!(split((0..7).collect(), 3), vec![vec![0, 1], vec![2, 3], vec![4, 5, 6]]);
        assert_eq!(split((0..2).collect(), 4), vec![vec![0], vec![1]]);
        assert_eq!(split((0..4).collect(), 1), vec![vec![0, 1, 2, 3]]);
        assert_eq!(split(Vec::<u8>::new(), 2), vec![Vec::<u8>::new()]);
    }
}
