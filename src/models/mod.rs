//! The networks, one per file: a config and a module each, no loss, no optimizer.

mod build;
mod driving_pccn;
mod fcn_pccn;
mod flow_net;
mod indoor_pccn;
mod modelnet_classifier;
mod pointnet;
mod segmentation_net;
mod voxel_fcn;

pub use build::{build_classifier, build_flow_model, build_segmentation_model, build_segmentation_model_with, model_grid, model_size, trained_fcn_features};
pub use driving_pccn::{DrivingPccn, DrivingPccnConfig};
pub use fcn_pccn::{FcnPccn, FcnPccnConfig};
pub use flow_net::{FlowNet, FlowNetConfig};
pub use indoor_pccn::{IndoorPccn, IndoorPccnConfig};
pub use modelnet_classifier::{ShapeClassifier, ShapeClassifierConfig};
pub use pointnet::{PointNetSegmentation, PointNetSegmentationConfig, PointwiseLayer};
pub use segmentation_net::SegmentationNet;
pub use voxel_fcn::{VoxelFcn, VoxelFcnConfig, VoxelFeatures};
