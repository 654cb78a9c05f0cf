//! From an experiment's `model` section to a network.

use burn::module::Module;
use burn::tensor::Device;

use super::model_spec::ModelSpec;
use super::voxel_fcn::VoxelFcnSpec;
use super::*;
use crate::error::{PccnError, Result};

/// Parameter count and size in MB (f32 parameters, 10^6 bytes) of a module.
pub fn model_size<M: Module>(model: &M) -> (usize, f64) {
    let params = model.num_params();
    (params, params as f64 * 4.0 / 1e6)
}

/// A trained 3D-FCN's backbone and first fully convolutional layer, read from `checkpoint` (a
/// run of a `VoxelFcn` experiment with the same `fcn` settings and classes).
///
/// # Errors
/// A checkpoint that cannot be read or whose weights do not fit a 3D-FCN of `fcn`.
pub fn trained_fcn_features(checkpoint: &std::path::Path, fcn: &VoxelFcnSpec, classes: usize, device: &Device) -> Result<VoxelFeatures> {
    let opened = crate::checkpoint::Checkpoint::open(checkpoint)?;
    // Loaded as the training run saved it: a segmentation network holding a 3D-FCN.
    let trained = opened
        .load_model(SegmentationNet::Fcn(fcn.config(1, classes).init(device)))
        .map_err(|e| PccnError::format(checkpoint, format!("init_from must be a 3D-FCN checkpoint with the same fcn settings: {e}")))?;
    match trained {
        SegmentationNet::Fcn(fcn) => Ok(fcn.features),
        SegmentationNet::Indoor(_) | SegmentationNet::Driving(_) | SegmentationNet::FcnPccn(_) | SegmentationNet::PointNet(_) => {
            Err(PccnError::format(checkpoint, "init_from must be a 3D-FCN checkpoint"))
        }
    }
}

/// A trained lidar flow 3D-FCN, read from `checkpoint` (a run of a `FlowFcn` experiment with the
/// same `fcn` settings).
///
/// # Errors
/// A checkpoint that cannot be read or whose weights do not fit a flow 3D-FCN of `fcn`.
pub fn trained_flow_fcn(checkpoint: &std::path::Path, fcn: &VoxelFcnSpec, device: &Device) -> Result<VoxelFcn> {
    let opened = crate::checkpoint::Checkpoint::open(checkpoint)?;
    let fresh = FlowFcnSpec { fcn: fcn.clone() }.config().init(device);
    let trained = opened
        .load_model(fresh)
        .map_err(|e| PccnError::format(checkpoint, format!("init_from must be a FlowFcn checkpoint with the same fcn settings: {e}")))?;
    Ok(trained.fcn)
}

/// Builds the segmentation network an experiment names, for `in_features` inputs and `classes`
/// outputs, freshly initialised; reads no file (a 3D-FCN + PCCN's `init_from` is resolved where
/// training starts, see [`build_segmentation_model_with`]).
///
/// # Errors
/// A model that is not a segmentation network.
pub fn build_segmentation_model(spec: &ModelSpec, in_features: usize, classes: usize, device: &Device) -> Result<SegmentationNet> {
    build_segmentation_model_with(spec, in_features, classes, None, device)
}

/// [`build_segmentation_model`], a 3D-FCN + PCCN taking `fcn_features` (a trained 3D-FCN's
/// backbone and first layer) instead of fresh ones.
///
/// # Errors
/// A model that is not a segmentation network.
pub fn build_segmentation_model_with(
    spec: &ModelSpec,
    in_features: usize,
    classes: usize,
    fcn_features: Option<VoxelFeatures>,
    device: &Device,
) -> Result<SegmentationNet> {
    Ok(match spec {
        ModelSpec::IndoorPccn(spec) => SegmentationNet::Indoor(spec.config(in_features, classes).init(device)),
        ModelSpec::DrivingPccn(spec) => SegmentationNet::Driving(spec.config(in_features, classes).init(device)),
        ModelSpec::VoxelFcn(spec) => SegmentationNet::Fcn(spec.fcn.config(1, classes).init(device)),
        ModelSpec::FcnPccn(spec) => {
            let config = spec.config(in_features, classes);
            let features = fcn_features.unwrap_or_else(|| config.fcn.init_features(device));
            SegmentationNet::FcnPccn(config.init_with(features, device))
        }
        ModelSpec::PointNet(spec) => SegmentationNet::PointNet(spec.config(in_features, classes).init(device)),
        ModelSpec::FlowFcn(_) | ModelSpec::FlowNet(_) | ModelSpec::ShapeClassifier(_) => {
            return Err(PccnError::Unsupported(format!("{} is not a segmentation network", spec.name())));
        }
    })
}

/// Builds the shape classifier an experiment names.
pub fn build_classifier(spec: &ModelSpec, in_features: usize, classes: usize, device: &Device) -> Result<ShapeClassifier> {
    match spec {
        ModelSpec::ShapeClassifier(spec) => Ok(spec.config(in_features, classes).init(device)),
        other => Err(PccnError::Unsupported(format!("{} is not a shape classifier", other.name()))),
    }
}

/// Builds the flow network an experiment names, freshly initialised (a `FlowNet`'s `init_from`
/// is resolved where training starts, see [`build_flow_model_with`]).
pub fn build_flow_model(spec: &ModelSpec, device: &Device) -> Result<FlowNet> {
    build_flow_model_with(spec, None, device)
}

/// [`build_flow_model`], a `FlowNet` taking `fcn` (a trained flow 3D-FCN) instead of a fresh one.
pub fn build_flow_model_with(spec: &ModelSpec, fcn: Option<VoxelFcn>, device: &Device) -> Result<FlowNet> {
    match spec {
        ModelSpec::FlowFcn(spec) => Ok(spec.config().init(device)),
        ModelSpec::FlowNet(spec) => {
            let config = spec.config();
            Ok(match fcn {
                Some(fcn) => config.init_with(fcn, device),
                None => config.init(device),
            })
        }
        other => Err(PccnError::Unsupported(format!("{} is not a flow network", other.name()))),
    }
}

/// The occupancy grid a model reads, if any.
pub fn model_grid(spec: &ModelSpec) -> Option<crate::geometry::VoxelGrid> {
    spec.grid()
}
