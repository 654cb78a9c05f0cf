//! Point clouds for training and evaluation: labelled clouds, batches of them, the generated
//! indoor rooms of the embedded demo, and readers of the real datasets' files.

mod augmentation;
mod cloud_index;
mod cloud_source;
mod datasets;
mod example_cache;
mod finite_values;
mod flow_batch;
mod flow_dataset;
mod flow_source;
mod flow_splits;
mod indoor_classes;
mod kitti_poses;
mod kitti_tracking;
mod modelnet;
mod off_mesh;
mod point_recipe;
mod prefetch;
mod s3dis;
mod s3dis_cache;
mod sampling;
mod scene_flow;
mod segmentation_batch;
mod segmentation_dataset;
mod semantic_kitti;
mod shape_splits;
mod splits;
mod synthetic_rooms;
mod voxel_input;

pub use augmentation::{AugmentationSpec, augment};
pub use cloud_index::{CloudIndex, IndexRequest, IndexedCloud, file_fingerprint, histogram_of};
pub use cloud_source::{CloudEntry, CloudSource, S3DIS_FEATURES, SCAN_FEATURES};
pub use datasets::{
    Dataset, DatasetSpec, DrivingClassMap, FlowData, FolderCloud, FolderDataset, HorizontalAxis, LidarFlowDataset, ModelNet40Dataset,
    RoomCut, S3disDataset, ScanRange, SceneFlowDataset, SegmentationData, SemanticKittiDataset, ShapeData, ShapeFolderDataset, SweepRange,
    SweepSource, SyntheticRoomsDataset, TaskData,
};
pub use example_cache::ExampleCache;
pub use flow_batch::FlowBatch;
pub use flow_dataset::load_flow_pairs;
pub use flow_source::{FlowEntry, FlowSource, SensorFrame, TrackingSequence};
pub use flow_splits::{FlowSample, FlowSplits, flow_sample, load_flow};
pub use indoor_classes::{INDOOR_CLASSES, IndoorClass};
pub use kitti_poses::{RigidTransform, read_poses, read_velodyne_to_camera, static_flow, velodyne_motion};
pub use kitti_tracking::{TrackingCalib, Tracklet, ego_motion, read_oxts_poses, read_tracking_calib, read_tracklets, tracking_flow};
pub use modelnet::{ClassifiedCloud, ModelNetSplit, load_modelnet, load_modelnet_folders, modelnet_class_names};
pub use off_mesh::{TriangleMesh, normalize_to_unit_sphere, read_off};
pub use point_recipe::{PointFeature, PointRecipe, RawPoints, XyzOrigin};
pub use prefetch::for_each_prefetched;
pub use s3dis::{S3disRoom, read_s3dis_annotation, read_s3dis_room, s3dis_class};
pub use s3dis_cache::{CacheOutcome, read_s3dis_room_cached};
pub use sampling::{EvalSpec, ExampleSpec, SamplingSpec, cover_with_blocks, draw_example, nearest_points, select_points};
pub use scene_flow::{FLOW_DEPTH_LIMIT, FlowPair, read_flow_pair};
pub use segmentation_batch::{SegmentationBatch, SegmentationCloud, cloud_neighborhoods};
pub use segmentation_dataset::{SegmentationDataset, TestProtocol, list_segmentation};
pub use semantic_kitti::{ClassMap, IGNORE_LABEL, LidarScan, read_scan};
pub use shape_splits::{SHAPE_FEATURES, ShapeSplits, load_shapes, shape_classes};
pub(crate) use splits::sample_indices;
pub use splits::{Split, describe_dataset};
pub use synthetic_rooms::{RoomGenerator, generate_rooms};
pub use voxel_input::VoxelInput;
