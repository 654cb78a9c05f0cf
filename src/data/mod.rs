//! Point clouds for training and evaluation: labelled clouds, batches of them, the generated
//! indoor rooms of the embedded demo, and readers of the real datasets' files.

mod augmentation;
mod flow_batch;
mod flow_dataset;
mod flow_splits;
mod indoor_classes;
mod kitti_poses;
mod kitti_tracking;
mod modelnet;
mod off_mesh;
mod s3dis;
mod s3dis_cache;
mod scene_flow;
mod segmentation_batch;
mod semantic_kitti;
mod shape_splits;
mod splits;
mod synthetic_rooms;
mod voxel_input;

pub use augmentation::{AugmentationSpec, augment};
pub use flow_batch::FlowBatch;
pub use flow_dataset::load_flow_pairs;
pub use flow_splits::{FlowSample, FlowSplits, flow_sample, load_flow};
pub use indoor_classes::{INDOOR_CLASSES, IndoorClass};
pub use kitti_poses::{RigidTransform, read_poses, read_velodyne_to_camera, static_flow, velodyne_motion};
pub use kitti_tracking::{TrackingCalib, Tracklet, ego_motion, read_oxts_poses, read_tracking_calib, read_tracklets, tracking_flow};
pub use modelnet::{ClassifiedCloud, ModelNetSplit, load_modelnet, load_modelnet_folders};
pub use off_mesh::{TriangleMesh, normalize_to_unit_sphere, read_off};
pub use s3dis_cache::{CacheOutcome, read_s3dis_room_cached};
pub use s3dis::{S3disRoom, read_s3dis_room, s3dis_class};
pub use scene_flow::{FLOW_DEPTH_LIMIT, FlowPair, read_flow_pair};
pub use segmentation_batch::{FullCloud, SegmentationBatch, SegmentationCloud, cloud_neighborhoods, label_histogram};
pub use semantic_kitti::{ClassMap, IGNORE_LABEL, LidarScan, read_scan};
pub use shape_splits::{SHAPE_FEATURES, ShapeSplits, load_shapes, shape_classes};
pub use splits::{SegmentationSplits, Split, describe_dataset, load_segmentation};
pub use synthetic_rooms::{RoomGenerator, generate_rooms};
pub use voxel_input::VoxelInput;
