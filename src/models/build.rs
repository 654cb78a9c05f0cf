//! From an experiment's `model` section to a network.

use burn::module::Module;
use burn::tensor::Device;

use super::*;
use crate::config::{ModelSpec, VoxelFcnSpec};
use crate::error::{PccnError, Result};
use crate::nn::ResNet3dConfig;

/// Parameter count and size in MB (f32 parameters, 10^6 bytes) of a module.
pub fn model_size<M: Module>(model: &M) -> (usize, f64) {
    let params = model.num_params();
    (params, params as f64 * 4.0 / 1e6)
}

/// The 3D-FCN of a spec, reading `channels` occupancy channels and predicting `outputs`.
/// A trained 3D-FCN's backbone and first fully convolutional layer, read from `checkpoint` (a
/// run of a `VoxelFcn` experiment with the same `fcn` settings and classes).
///
/// # Errors
/// A checkpoint that cannot be read or whose weights do not fit a 3D-FCN of `fcn`.
pub fn trained_fcn_features(checkpoint: &std::path::Path, fcn: &VoxelFcnSpec, classes: usize, device: &Device) -> Result<VoxelFeatures> {
    let opened = crate::checkpoint::Checkpoint::open(checkpoint)?;
    // Loaded as the training run saved it: a segmentation network holding a 3D-FCN.
    let trained = opened
        .load_model(SegmentationNet::Fcn(fcn_config(fcn, 1, classes).init(device)))
        .map_err(|e| PccnError::format(checkpoint, format!("init_from must be a 3D-FCN checkpoint with the same fcn settings: {e}")))?;
    match trained {
        SegmentationNet::Fcn(fcn) => Ok(fcn.features),
        SegmentationNet::Indoor(_) | SegmentationNet::Driving(_) | SegmentationNet::FcnPccn(_) | SegmentationNet::PointNet(_) => {
            Err(PccnError::format(checkpoint, "init_from must be a 3D-FCN checkpoint"))
        }
    }
}

fn fcn_config(spec: &VoxelFcnSpec, channels: usize, outputs: usize) -> VoxelFcnConfig {
    let b = &spec.backbone;
    let backbone = ResNet3dConfig::new(channels)
        .with_stem_channels(b.stem_channels)
        .with_stem_stride(b.stem_stride)
        .with_blocks(b.blocks.clone())
        .with_widths(b.widths.clone())
        .with_strides(b.strides.clone())
        .with_bottleneck(b.bottleneck);
    VoxelFcnConfig::new(backbone, outputs).with_hidden(spec.hidden)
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
pub fn build_segmentation_model_with(spec: &ModelSpec, in_features: usize, classes: usize, fcn_features: Option<VoxelFeatures>, device: &Device) -> Result<SegmentationNet> {
    Ok(match spec {
        ModelSpec::IndoorPccn { layers, hidden, last, kernel_hidden, residual } => SegmentationNet::Indoor(
            IndoorPccnConfig::new(in_features, classes)
                .with_layers(*layers)
                .with_hidden(*hidden)
                .with_last(*last)
                .with_kernel_hidden(kernel_hidden.clone())
                .with_residual(*residual)
                .init(device),
        ),
        ModelSpec::DrivingPccn { layers, hidden, kernel_hidden } => SegmentationNet::Driving(
            DrivingPccnConfig::new(in_features, classes)
                .with_layers(*layers)
                .with_hidden(*hidden)
                .with_kernel_hidden(kernel_hidden.clone())
                .init(device),
        ),
        ModelSpec::VoxelFcn { fcn } => SegmentationNet::Fcn(fcn_config(fcn, 1, classes).init(device)),
        ModelSpec::FcnPccn { fcn, layers, hidden, kernel_hidden, .. } => {
            let config = FcnPccnConfig::new(fcn_config(fcn, 1, classes), in_features)
                .with_layers(*layers)
                .with_hidden(*hidden)
                .with_kernel_hidden(kernel_hidden.clone());
            let features = fcn_features.unwrap_or_else(|| config.fcn.init_features(device));
            SegmentationNet::FcnPccn(config.init_with(features, device))
        }
        ModelSpec::PointNet { local, global, head, head_batch_norm } => SegmentationNet::PointNet(
            PointNetSegmentationConfig::new(in_features, classes)
                .with_local(local.clone())
                .with_global(global.clone())
                .with_head(head.clone())
                .with_head_batch_norm(*head_batch_norm)
                .init(device),
        ),
        other => return Err(PccnError::Unsupported(format!("{} is not a segmentation network", other.name()))),
    })
}

/// Builds the shape classifier an experiment names.
pub fn build_classifier(spec: &ModelSpec, in_features: usize, classes: usize, device: &Device) -> Result<ShapeClassifier> {
    match spec {
        ModelSpec::ShapeClassifier { widths, fc_hidden, kernel_hidden } => Ok(ShapeClassifierConfig::new(in_features, classes)
            .with_widths(widths.clone())
            .with_fc_hidden(*fc_hidden)
            .with_kernel_hidden(kernel_hidden.clone())
            .init(device)),
        other => Err(PccnError::Unsupported(format!("{} is not a shape classifier", other.name()))),
    }
}

/// Builds the flow network an experiment names.
pub fn build_flow_model(spec: &ModelSpec, device: &Device) -> Result<FlowNet> {
    match spec {
        ModelSpec::FlowNet { fcn, layers, hidden, kernel_hidden, batch_norm } => Ok(FlowNetConfig::new(fcn_config(fcn, 2, 3))
            .with_layers(*layers)
            .with_hidden(*hidden)
            .with_kernel_hidden(kernel_hidden.clone())
            .with_batch_norm(*batch_norm)
            .init(device)),
        other => Err(PccnError::Unsupported(format!("{} is not a flow network", other.name()))),
    }
}

/// The occupancy grid a model reads, if any.
pub fn model_grid(spec: &ModelSpec) -> Option<crate::geometry::VoxelGrid> {
    match spec {
        ModelSpec::VoxelFcn { fcn } | ModelSpec::FcnPccn { fcn, .. } | ModelSpec::FlowNet { fcn, .. } => Some(fcn.grid),
        _ => None,
    }
}
