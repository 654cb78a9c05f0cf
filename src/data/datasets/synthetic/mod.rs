//! Generated data: the indoor rooms of the embedded demo (a dataset of their own,
//! `SyntheticRooms(...)`), and the street scenes, lidar sweeps and meshes that `pccn-bench
//! synth` writes in the real datasets' on-disk layouts, so that every reader can be tested and
//! timed at full size without a download.

mod aerial_las;
mod disk_layouts;
mod layout_output;
mod meshes;
mod modelnet_layout;
mod rooms;
mod rooms_dataset;
mod street_scan;
mod tracking_layout;

pub use aerial_las::{AerialSynth, write_synthetic_aerial_las};
pub use disk_layouts::{
    DEFAULT_ROOM_POINTS, DEFAULT_SCAN_POINTS, KITTI_SEQUENCES, KittiSynth, RoomPlan, S3DIS_RELEASE, S3disSynth, plan_rooms,
    write_synthetic_kitti, write_synthetic_s3dis,
};
pub use layout_output::SynthSummary;
pub use meshes::{DEFAULT_MESH_VERTICES, MODELNET40_CLASSES, MeshGenerator, PolygonMesh};
pub use modelnet_layout::{MODELNET40_RELEASE, ModelNetSynth, write_synthetic_modelnet};
pub use rooms::{RoomGenerator, generate_rooms};
pub use rooms_dataset::{GeneratedRoom, SyntheticRoomsDataset};
pub use street_scan::{
    FRAME_SECONDS, MAX_RANGE, SCAN_SEMANTIC_IDS, SCAN_THING_IDS, SENSOR_HEIGHT, ScanGenerator, ScanPattern, SceneThing, SyntheticScan,
    ThingKind,
};
pub use tracking_layout::{TRACKING_LABEL_RANGE, TRACKING_SEQUENCES, TrackingSynth, write_synthetic_tracking};
