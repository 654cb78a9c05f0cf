//! The size of the network an experiment trains, before any data is read.

use burn::tensor::Device;

use super::checked::Experiment;
use crate::config::Task;
use crate::data::SHAPE_FEATURES;
use crate::error::{PccnError, Result};
use crate::models::{build_classifier, build_flow_model, build_segmentation_model, model_size};

/// The parameter count and size in MB of the network `experiment` trains, built freshly (no
/// data read; a 3D-FCN + PCCN's `init_from` is not read either: the same shapes).
///
/// # Errors
/// A classifier whose classes are only known from its data folders.
pub fn experiment_model_size(experiment: &Experiment, device: &Device) -> Result<(usize, f64)> {
    let spec = &experiment.spec().model;
    let classes = experiment.classes();
    Ok(match spec.task() {
        Task::Segmentation => {
            let recipe = experiment
                .spec()
                .dataset
                .recipe()
                .ok_or_else(|| PccnError::Unsupported(format!("{} needs a segmentation dataset", spec.name())))?;
            model_size(&build_segmentation_model(spec, recipe.feature_dim(), classes, device)?)
        }
        Task::Classification => {
            if classes == 0 {
                return Err(PccnError::Unsupported(
                    "the classes of a folder dataset are counted from its folders: train it to see its size".into(),
                ));
            }
            model_size(&build_classifier(spec, SHAPE_FEATURES, classes, device)?)
        }
        Task::Flow => model_size(&build_flow_model(spec, device)?),
    })
}
