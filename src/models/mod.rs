//! The networks, one per file: the experiment file's fields (a spec), a burn config and a
//! module each, no loss, no optimizer.

mod build;
mod driving_pccn;
mod fcn_pccn;
mod flow_net;
mod indoor_pccn;
mod model_spec;
mod modelnet_classifier;
mod pointnet;
mod pointnet_transform;
mod pointwise_layer;
mod segmentation_net;
mod voxel_fcn;

pub use build::{
    build_classifier, build_flow_model, build_flow_model_with, build_segmentation_model, build_segmentation_model_with, model_grid,
    model_size, trained_fcn_features, trained_flow_fcn,
};
pub use driving_pccn::{DrivingPccn, DrivingPccnConfig, DrivingPccnSpec};
pub use fcn_pccn::{FcnPccn, FcnPccnConfig, FcnPccnSpec};
pub use flow_net::{FlowFcnSpec, FlowNet, FlowNetConfig, FlowNetSpec};
pub use indoor_pccn::{IndoorPccn, IndoorPccnConfig, IndoorPccnSpec};
pub use model_spec::ModelSpec;
pub use modelnet_classifier::{ShapeClassifier, ShapeClassifierConfig, ShapeClassifierSpec};
pub use pointnet::{PointNetSegmentation, PointNetSegmentationConfig, PointNetSpec};
pub use pointnet_transform::{FeatureTransform, FeatureTransformConfig, orthogonality_penalty};
pub use pointwise_layer::PointwiseLayer;
pub use segmentation_net::SegmentationNet;
pub use voxel_fcn::{BackboneSpec, VoxelFcn, VoxelFcnConfig, VoxelFcnNetSpec, VoxelFcnSpec, VoxelFeatures};
