//! A checkpoint and the experiment it was trained with, and its network rebuilt from them:
//! shared by `pccn-eval` and `pccn-predict`. Nothing here reads the dataset.

use std::path::Path;

use burn::tensor::Device;

use crate::checkpoint::Checkpoint;
use crate::data::{PointRecipe, TaskData};
use crate::error::{PccnError, Result};
use crate::experiment::{Experiment, Overrides};
use crate::models::{SegmentationNet, ShapeClassifier, build_classifier, build_segmentation_model};

/// A checkpoint opened with its experiment.
pub struct TrainedRun {
    /// The checkpoint.
    pub checkpoint: Checkpoint,
    /// The experiment saved with it (or the one given instead), overrides applied.
    pub experiment: Experiment,
}

impl TrainedRun {
    /// Opens `checkpoint` (a run folder, a checkpoint folder or a file in one) with the
    /// experiment saved in it, or with `config` when given.
    pub fn open(checkpoint: &Path, config: Option<&Path>, overrides: &Overrides) -> Result<Self> {
        let checkpoint = Checkpoint::open(checkpoint)?;
        let experiment = match config {
            Some(path) => Experiment::load(path, overrides)?,
            None => Experiment::from_source(&checkpoint.state_path(), &checkpoint.state.experiment, overrides)?,
        };
        Ok(TrainedRun { checkpoint, experiment })
    }

    /// The class names in output order: saved with the checkpoint, else the dataset's fixed
    /// names, else `class 0`, `class 1`, ...
    pub fn class_names(&self) -> Vec<String> {
        if !self.checkpoint.state.class_names.is_empty() {
            return self.checkpoint.state.class_names.clone();
        }
        match self.experiment.spec().dataset.data() {
            TaskData::Segmentation(dataset) => dataset.class_names(),
            // Checkpoints from before class names were saved: the class folders, if still there.
            TaskData::Classification(dataset) => {
                dataset.class_names().unwrap_or_else(|_| (0..self.experiment.classes()).map(|c| format!("class {c}")).collect())
            }
            TaskData::Flow(_) => Vec::new(),
        }
    }

    /// What a segmentation network reads per point.
    ///
    /// # Errors
    /// When the experiment is not a segmentation experiment.
    pub fn point_recipe(&self) -> Result<PointRecipe> {
        self.experiment.spec().dataset.recipe().ok_or_else(|| {
            PccnError::Unsupported(format!(
                "{}: a {} experiment, not a segmentation one",
                self.checkpoint.location().display(),
                self.experiment.spec().model.task()
            ))
        })
    }

    /// The segmentation network with the checkpoint's weights.
    pub fn segmentation_network(&self, device: &Device) -> Result<SegmentationNet> {
        // Every weight (a 3D-FCN + PCCN's FCN part included) comes from the checkpoint.
        let feature_dim = self.point_recipe()?.feature_dim();
        let model = build_segmentation_model(&self.experiment.spec().model, feature_dim, self.experiment.classes(), device)?;
        self.checkpoint.load_model(model).map_err(|e| self.built_from(e))
    }

    /// A weight-loading error that also names the experiment the network was built from (the
    /// weights and the network it describes disagree; either file may be the wrong one).
    fn built_from(&self, error: PccnError) -> PccnError {
        match error {
            PccnError::Format { path, message } => {
                PccnError::format(path, format!("{message} (the network as {} describes it)", self.experiment.path().display()))
            }
            other => other,
        }
    }

    /// The shape classifier with the checkpoint's weights.
    pub fn classifier(&self, classes: usize, device: &Device) -> Result<ShapeClassifier> {
        let model = build_classifier(&self.experiment.spec().model, crate::data::SHAPE_FEATURES, classes, device)?;
        self.checkpoint.load_model(model).map_err(|e| self.built_from(e))
    }
}
