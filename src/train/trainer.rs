//! Training an experiment: the run folder judged first (a finished run is reported, another
//! refused), the task loaded, then a [`Run`] on the step devices.

use std::time::Instant;

use super::classification_task::ClassificationTask;
use super::data_parallel::StepDevices;
use super::flow_task::FlowTask;
use super::options::TrainOptions;
use super::run::Run;
use super::run_folder::RunFolder;
use super::run_lock::RunLock;
use super::segmentation_task::SegmentationTask;
use super::summary::{TrainOutcome, TrainSummary};
use super::task::TrainingTask;
use super::train_error::TrainError;
use crate::config::Task;
use crate::error::PccnError;
use crate::experiment::Experiment;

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
        Run::start(experiment, options, &task, step_devices, inference_device, listed_in)?.train()
    })
}
