//! Point clouds for training and evaluation. The datasets, one folder each under `datasets/`
//! (their payloads, listings, readers and caches, and the generated data), implement the
//! traits of [`task_data`](DatasetConfig): the rest of this module is what every dataset shares:
//! clouds and pairs and how they are read ([`CloudSource`], [`PairSource`]), the point recipe,
//! the dataset index, sampling, augmentation and batching.

mod augmentation;
mod cloud_index;
mod cloud_source;
mod datasets;
mod example_cache;
mod finite_values;
mod flow_batch;
mod flow_pair;
mod flow_source;
mod flow_splits;
mod point_recipe;
mod prefetch;
mod sampling;
mod segmentation_batch;
mod segmentation_splits;
mod shape_splits;
mod splits;
mod task_data;
mod voxel_input;

pub use augmentation::{AugmentationSpec, augment};
pub use cloud_index::{CloudIndex, IndexRequest, IndexedCloud, file_fingerprint, histogram_of};
pub use cloud_source::{CloudEntry, CloudSource};
pub use datasets::DatasetSpec;
pub use datasets::folder::{FolderCloud, FolderDataset};
pub use datasets::lidar_flow::{
    LidarFlowDataset, PosedSweeps, RigidTransform, SweepRange, SweepSource, TrackingCalib, TrackingSequence, TrackingSweeps, Tracklet,
    ego_motion, read_oxts_poses, read_poses, read_tracking_calib, read_tracklets, read_velodyne_to_camera, static_flow, tracking_flow,
    velodyne_motion,
};
pub use datasets::modelnet40::{ModelNet40Dataset, load_modelnet, load_modelnet_folders, modelnet_class_names};
pub use datasets::s3dis::{
    CacheOutcome, HorizontalAxis, INDOOR_CLASSES, IndoorClass, RoomCut, S3DIS_FEATURES, S3disDataset, S3disRoom, S3disRoomSource,
    read_s3dis_annotation, read_s3dis_room, read_s3dis_room_cached, s3dis_class,
};
pub use datasets::scene_flow::{FLOW_DEPTH_LIMIT, HplPair, SceneFlowDataset, load_flow_pairs, read_flow_pair};
pub use datasets::semantic_kitti::{
    ClassMap, DrivingClassMap, LidarScan, LidarScanSource, SCAN_FEATURES, ScanRange, SemanticKittiDataset, read_scan,
};
pub use datasets::shape_folder::ShapeFolderDataset;
pub use datasets::synthetic::{
    AerialSynth, DEFAULT_MESH_VERTICES, DEFAULT_ROOM_POINTS, DEFAULT_SCAN_POINTS, FRAME_SECONDS, GeneratedRoom, KITTI_SEQUENCES,
    KittiSynth, MAX_RANGE, MODELNET40_CLASSES, MODELNET40_RELEASE, MeshGenerator, ModelNetSynth, PolygonMesh, RoomGenerator, RoomPlan,
    S3DIS_RELEASE, S3disSynth, SCAN_SEMANTIC_IDS, SCAN_THING_IDS, SENSOR_HEIGHT, ScanGenerator, ScanPattern, SceneThing, SynthSummary,
    SyntheticRoomsDataset, SyntheticScan, TRACKING_LABEL_RANGE, TRACKING_SEQUENCES, ThingKind, TrackingSynth, generate_rooms, plan_rooms,
    write_synthetic_aerial_las, write_synthetic_kitti, write_synthetic_modelnet, write_synthetic_s3dis, write_synthetic_tracking,
};
pub use example_cache::ExampleCache;
pub use flow_batch::FlowBatch;
pub use flow_pair::FlowPair;
pub use flow_source::{FlowEntry, PairSource, SensorFrame};
pub use flow_splits::{FlowSample, FlowSplits, flow_sample};
pub use point_recipe::{PointFeature, PointRecipe, RawPoints, XyzOrigin};
pub use prefetch::for_each_prefetched;
pub use sampling::{EvalSpec, ExampleSpec, SamplingSpec, cover_with_blocks, draw_example, nearest_points, select_points};
pub use segmentation_batch::{IGNORE_LABEL, SegmentationBatch, SegmentationCloud, cloud_neighborhoods};
pub use segmentation_splits::{SegmentationSplits, TestProtocol};
pub(crate) use shape_splits::as_cloud;
pub use shape_splits::{ClassifiedShape, SHAPE_FEATURES, ShapeSet, ShapeSplits, shape_classes};
pub use splits::Split;
pub(crate) use splits::sample_indices;
pub use task_data::{DatasetConfig, FlowData, SegmentationData, ShapeData, TaskData};
pub use voxel_input::VoxelInput;
