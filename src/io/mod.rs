//! File formats: NumPy `.npy` arrays, OFF meshes, TensorBoard event records, raw velodyne scans, coloured PLY, user point files
//! (PLY, LAS/LAZ, text, `.npy`, `.bin`) read into named columns, atomic writes, UTF-8 text.

mod atomic;
mod listing;
mod npy;
mod off_mesh;
mod ply;
mod point_file;
mod text;
mod tf_event;
mod tf_record;
mod velodyne;

pub use atomic::write_atomically;
pub use listing::sorted_entries;
pub use npy::{NpyArray, NpyData, NpyDtype, NpyLayout, read_npy, read_npy_layout, write_npy_f32, write_npy_i64};
pub use off_mesh::{TriangleMesh, normalize_to_unit_sphere, read_off};
pub use ply::write_ply;
pub use point_file::{
    ClassPlyWriter, PointChunks, PointFormat, PointTable, ReadOptions, read_point_file, write_class_ply, write_las_classes,
};
pub(crate) use text::line_column;
pub use text::read_text;
pub use tf_event::{Event, FILE_VERSION};
pub use tf_record::{RecordPrefix, encode_record, masked_crc32c, read_records};
pub use velodyne::read_velodyne_bin;
