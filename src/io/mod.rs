//! File formats: NumPy `.npy` arrays and raw velodyne scans, with atomic writes.

mod atomic;
mod npy;
mod velodyne;

pub use atomic::write_atomically;
pub use npy::{NpyArray, NpyData, read_npy, write_npy_f32, write_npy_i64};
pub use velodyne::read_velodyne_bin;
