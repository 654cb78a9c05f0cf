//! File formats: NumPy `.npy` arrays, raw velodyne scans, coloured PLY, atomic writes.

mod atomic;
mod listing;
mod npy;
mod ply;
mod velodyne;

pub use atomic::write_atomically;
pub use listing::sorted_entries;
pub use npy::{NpyArray, NpyData, read_npy, write_npy_f32, write_npy_i64};
pub use ply::write_ply;
pub use velodyne::read_velodyne_bin;
