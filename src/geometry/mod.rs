//! Point sets and neighbour search.

mod block_tree;
mod brute_force;
mod candidate_keys;
mod chunked_knn;
mod cloud_batch;
mod key_sort;
mod neighbor_error;
mod neighbor_search;
mod neighborhood;
mod search_inputs;
mod spatial_order;
mod voxel_grid;

pub use brute_force::brute_force_neighbors;
pub use cloud_batch::CloudBatch;
pub use neighbor_error::{NeighborError, PointRole};
pub use neighbor_search::{SupportIndex, search_neighbors};
pub use neighborhood::{NeighborWindow, Neighborhood};
pub use spatial_order::{permute_rows, spatial_order};
pub use voxel_grid::VoxelGrid;
