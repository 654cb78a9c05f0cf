//! Exhaustive neighbour search: the reference the k-d tree is tested against, and the search
//! used for spaces of more dimensions than the tree is compiled for.

use rayon::prelude::*;

use super::cloud_batch::CloudBatch;
use super::neighbor_error::NeighborError;
use super::neighborhood::{NeighborWindow, Neighborhood, fill_row, squared_distance};
use super::search_inputs::check_inputs;

/// Neighbours of every query point by comparing it with every support point of its cloud.
/// Same contract as [`search_neighbors`](super::search_neighbors); `O(m * n)`.
pub fn brute_force_neighbors(support: &CloudBatch, queries: &CloudBatch, window: NeighborWindow) -> Result<Neighborhood, NeighborError> {
    check_inputs(support, queries, window)?;
    let mut out = Neighborhood::empty(queries.len(), window.slots());
    for cloud in 0..queries.clouds() {
        let query_range = queries.range(cloud);
        let rows = query_range.start * out.k..query_range.end * out.k;
        brute_force_cloud(support, cloud, queries, window, &mut out.indices[rows.clone()], &mut out.valid[rows]);
    }
    Ok(out)
}

/// Fills the rows of the query points of `cloud`.
pub(crate) fn brute_force_cloud(
    support: &CloudBatch,
    cloud: usize,
    queries: &CloudBatch,
    window: NeighborWindow,
    indices: &mut [u32],
    valid: &mut [bool],
) {
    let k = window.slots();
    let support_range = support.range(cloud);
    let query_start = queries.range(cloud).start;
    let radius2 = window.squared_radius();
    indices.par_chunks_mut(k).zip(valid.par_chunks_mut(k)).enumerate().for_each(|(local, (row_indices, row_valid))| {
        let q = queries.point(query_start + local);
        let mut candidates: Vec<(f32, u32)> = support_range
            .clone()
            .map(|j| (squared_distance(q, support.point(j)), j as u32))
            .filter(|(d, _)| radius2.is_none_or(|r2| *d <= r2))
            .collect();
        fill_row(&mut candidates, support_range.start as u32, row_indices, row_valid);
    });
}
