//! What a run folder already holds before a fresh run would write into it, judged by its
//! newest checkpoint: nothing, a finished run of the same experiment (nothing to train), an
//! unfinished one (`--resume` continues it), or a run of another experiment.

use crate::checkpoint::{Checkpoint, CheckpointStore};
use crate::error::{PccnError, Result};
use crate::experiment::{Difference, Experiment, Overrides, first_difference};

/// What [`RunFolder::inspect`] found.
#[derive(Clone, Debug)]
pub enum RunFolder {
    /// No finished checkpoint: a fresh run may start.
    Empty,
    /// A run of this experiment that trained its last epoch; the checkpoint is the newest.
    Finished(Checkpoint),
    /// A run of this experiment that stopped before its last epoch (`--steps`, a killed
    /// process, a non-finite loss); the checkpoint is the newest.
    Unfinished(Checkpoint),
    /// A run of another experiment.
    OtherExperiment {
        /// The newest checkpoint.
        checkpoint: Checkpoint,
        /// The first field in which the run's experiment (first) and this one (second) differ,
        /// or why the run's experiment could not be read back.
        difference: Result<Difference, String>,
    },
}

impl RunFolder {
    /// Looks at the newest checkpoint of `experiment`'s run folder. The experiment saved with
    /// it is compared field by field, the run folder itself (`output`) left out.
    pub fn inspect(experiment: &Experiment) -> Result<Self> {
        let Some(newest) = CheckpointStore::new(&experiment.run_dir()).latest()? else {
            return Ok(RunFolder::Empty);
        };
        let checkpoint = Checkpoint::open(&newest)?;
        let saved = Experiment::from_source(&checkpoint.dir.join("state.json"), &checkpoint.state.experiment, &Overrides::default());
        let difference = match saved {
            Ok(saved) => first_difference(&saved, experiment).map(Ok),
            Err(e) => Some(Err(format!("its experiment no longer loads: {e}"))),
        };
        if let Some(difference) = difference {
            return Ok(RunFolder::OtherExperiment { checkpoint, difference });
        }
        let state = &checkpoint.state;
        Ok(if state.epoch >= experiment.spec().training.epochs && state.batches_done == 0 {
            RunFolder::Finished(checkpoint)
        } else {
            RunFolder::Unfinished(checkpoint)
        })
    }

    /// Why a fresh run may not start here, naming the folder and what to pass instead; `None`
    /// for an empty folder or a finished run of `experiment`.
    pub fn refusal(&self, experiment: &Experiment) -> Option<PccnError> {
        let epochs = experiment.spec().training.epochs;
        let message = match self {
            RunFolder::Empty | RunFolder::Finished(_) => return None,
            RunFolder::Unfinished(checkpoint) => {
                let s = &checkpoint.state;
                let at = match s.batches_done {
                    0 => format!("after epoch {} of {epochs}", s.epoch),
                    b => format!("inside epoch {} of {epochs}, after its batch {b}", s.epoch + 1),
                };
                format!(
                    "this run folder already holds an unfinished run of this experiment (stopped at step {} {at}; newest checkpoint {}): pass --resume to continue it, or --output DIR for a new run",
                    s.step,
                    checkpoint.dir.display()
                )
            }
            RunFolder::OtherExperiment { checkpoint, difference } => {
                let why = difference.as_ref().map_or_else(String::clone, Difference::to_string);
                format!(
                    "this run folder already holds checkpoints of a different experiment ({why}; newest checkpoint {}): pass --output DIR to train this one in a new folder, or --resume to continue that run with these settings",
                    checkpoint.dir.display()
                )
            }
        };
        Some(PccnError::format(experiment.run_dir(), message))
    }
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use super::*;
    use crate::checkpoint::TrainingState;

    fn experiment(dir: &Path, epochs: usize) -> Experiment {
        let text = format!(
            r#"Experiment(
    name: "t",
    dataset: SyntheticRooms(train_rooms: 4, val_rooms: 2, test_rooms: 2, points_per_room: 384, seed: 3),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: {epochs}, batch_size: 2, learning_rate: 0.01),
    neighbors: Knn(k: 8),
    output: "{}",
)"#,
            dir.display()
        );
        Experiment::from_source(Path::new("t.ron"), &text, &Overrides::default()).unwrap()
    }

    /// A checkpoint folder with only its `state.json`: all that listing and judging read.
    fn checkpoint(run: &Path, name: &str, experiment_text: &str, epoch: usize, batches_done: usize) {
        let dir = run.join("checkpoints").join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let state = TrainingState {
            epoch,
            step: epoch * 2 + batches_done,
            seed: 0,
            experiment: experiment_text.to_string(),
            history: vec![],
            best: None,
            batches_done,
            partial_loss_sum: 0.0,
            partial_points: 0,
            class_names: vec![],
            checksums: Default::default(),
        };
        std::fs::write(dir.join("state.json"), serde_json::to_string(&state).unwrap()).unwrap();
    }

    fn run_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pccn-run-folder-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn judges_the_newest_checkpoint() {
        let run = run_dir("judge");
        let three = experiment(&run, 3);
        assert!(matches!(RunFolder::inspect(&three).unwrap(), RunFolder::Empty));
        checkpoint(&run, "epoch-0002", &three.to_ron(), 2, 0);
        assert!(matches!(RunFolder::inspect(&three).unwrap(), RunFolder::Unfinished(_)));
        checkpoint(&run, "epoch-0003", &three.to_ron(), 3, 0);
        match RunFolder::inspect(&three).unwrap() {
            RunFolder::Finished(c) => assert!(c.dir.ends_with("epoch-0003")),
            other => panic!("expected a finished run, got {other:?}"),
        }
        // The same run seen from an experiment that trains longer is another experiment.
        match RunFolder::inspect(&experiment(&run, 5)).unwrap() {
            RunFolder::OtherExperiment { difference: Ok(d), .. } => {
                assert_eq!((d.field.as_str(), d.first.as_str(), d.second.as_str()), ("training.epochs", "3", "5"))
            }
            other => panic!("expected another experiment, got {other:?}"),
        }
        std::fs::remove_dir_all(&run).ok();
    }

    #[test]
    fn a_checkpoint_inside_the_last_epoch_is_unfinished() {
        let run = run_dir("inside");
        let one = experiment(&run, 1);
        checkpoint(&run, "epoch-0000-batch-000001", &one.to_ron(), 0, 1);
        assert!(matches!(RunFolder::inspect(&one).unwrap(), RunFolder::Unfinished(_)));
        std::fs::remove_dir_all(&run).ok();
    }

    #[test]
    fn an_experiment_that_no_longer_loads_is_another_experiment() {
        let run = run_dir("unreadable");
        let one = experiment(&run, 1);
        checkpoint(&run, "epoch-0001", "Experiment(name: \"t\", colour: red)", 1, 0);
        match RunFolder::inspect(&one).unwrap() {
            RunFolder::OtherExperiment { difference: Err(why), .. } => assert!(why.contains("no longer loads"), "{why}"),
            other => panic!("expected another experiment, got {other:?}"),
        }
        std::fs::remove_dir_all(&run).ok();
    }
}
