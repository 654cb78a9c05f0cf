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
/// outputs. A 3D-FCN + PCCN with `init_from` starts from that trained 3D-FCN's weights.
///
/// # Errors
/// A model that is not a segmentation network, or an `init_from` checkpoint that cannot be read
/// or does not fit.
pub fn build_segmentation_model(spec: &ModelSpec, in_features: usize, classes: usize, device: &Device) -> Result<SegmentationNet> {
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
        ModelSpec::FcnPccn { fcn, layers, hidden, kernel_hidden, init_from } => {
            let config = FcnPccnConfig::new(fcn_config(fcn, 1, classes), in_features)
                .with_layers(*layers)
                .with_hidden(*hidden)
                .with_kernel_hidden(kernel_hidden.clone());
            let features = match init_from {
                None => config.fcn.init_features(device),
                Some(path) => {
                    let checkpoint = crate::train::Checkpoint::open(path)?;
                    let trained = checkpoint.load_model(SegmentationNet::Fcn(config.fcn.init(device))).map_err(|e| {
                        PccnError::format(path, format!("init_from must be a 3D-FCN checkpoint with the same fcn settings: {e}"))
                    })?;
                    match trained {
                        SegmentationNet::Fcn(fcn) => fcn.features,
                        _ => unreachable!("loaded into a 3D-FCN"),
                    }
                }
            };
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
