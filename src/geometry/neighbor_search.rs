//! Neighbour search: K nearest neighbours of clouds of up to 3 axes by the chunked search over
//! a block tree, everything else (radius windows, more axes, clouds of at most k points) one
//! query at a time with kiddo's immutable k-d tree; one structure per support cloud, queries in
//! parallel, results written straight into the neighbour table.

use std::num::NonZeroUsize;
use std::sync::OnceLock;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::block_tree::BlockTree;
use super::brute_force::brute_force_cloud;
use super::chunked_knn::chunked_knn;
use super::cloud_batch::CloudBatch;
use super::neighbor_error::{NeighborError, PointRole};
use super::neighborhood::{NeighborWindow, Neighborhood, fill_row, squared_distance};
use super::search_inputs::check_inputs;

/// Queries per rayon task: small enough to balance two cores, large enough to amortise.
const QUERIES_PER_TASK: usize = 256;

/// Finds the neighbours of every query point among the support points of the same cloud.
///
/// Deterministic: neighbours are ordered by distance, ties broken by the lower support index,
/// whatever the thread count. Returns global support indices (into the concatenated batch).
/// Spaces of 1 to 8 dimensions use the k-d tree; more dimensions fall back to brute force.
///
/// # Errors
/// An empty cloud, a NaN or infinite coordinate (naming the point), mismatched batches, or an
/// invalid window (k = 0, non-positive radius).
pub fn search_neighbors(support: &CloudBatch, queries: &CloudBatch, window: NeighborWindow) -> Result<Neighborhood, NeighborError> {
    SupportIndex::build(support)?.query(queries, window)
}

/// Search structures over the clouds of one support batch, built once and queried as often as
/// needed (every layer that shares a point set, several windows, several query sets).
pub struct SupportIndex {
    clouds: Vec<Box<dyn CloudIndex>>,
    support: CloudBatch,
}

impl SupportIndex {
    /// Validates the batch and builds each cloud's block tree (in parallel over clouds; a large
    /// cloud's Morton sort is itself parallel); a k-d tree is built on a cloud's first query that
    /// needs one (radius windows, more than 3 axes, at most k points).
    pub fn build(support: &CloudBatch) -> Result<Self, NeighborError> {
        support.validate(PointRole::Support)?;
        let clouds = (0..support.clouds())
            .into_par_iter()
            .map(|cloud| -> Box<dyn CloudIndex> {
                match support.dim {
                    1 => Box::new(CloudTree::<1>::build(support, cloud)),
                    2 => Box::new(CloudTree::<2>::build(support, cloud)),
                    3 => Box::new(CloudTree::<3>::build(support, cloud)),
                    4 => Box::new(CloudTree::<4>::build(support, cloud)),
                    5 => Box::new(CloudTree::<5>::build(support, cloud)),
                    6 => Box::new(CloudTree::<6>::build(support, cloud)),
                    7 => Box::new(CloudTree::<7>::build(support, cloud)),
                    8 => Box::new(CloudTree::<8>::build(support, cloud)),
                    _ => Box::new(BruteForce { cloud }),
                }
            })
            .collect();
        Ok(SupportIndex { clouds, support: support.clone() })
    }

    /// The neighbours of every point of `queries` (one query cloud per support cloud).
    pub fn query(&self, queries: &CloudBatch, window: NeighborWindow) -> Result<Neighborhood, NeighborError> {
        check_inputs(&self.support, queries, window)?;
        let mut out = Neighborhood::empty(queries.len(), window.slots());
        for (cloud, index) in self.clouds.iter().enumerate() {
            let query_range = queries.range(cloud);
            let rows = query_range.start * out.k..query_range.end * out.k;
            let (indices, valid) = (&mut out.indices[rows.clone()], &mut out.valid[rows]);
            index.fill(&self.support, queries, cloud, window, indices, valid);
        }
        Ok(out)
    }
}

/// The search structure of one support cloud.
trait CloudIndex: Send + Sync {
    /// Fills the neighbour rows of the query points of `cloud`.
    fn fill(
        &self,
        support: &CloudBatch,
        queries: &CloudBatch,
        cloud: usize,
        window: NeighborWindow,
        indices: &mut [u32],
        valid: &mut [bool],
    );
}

/// Spaces of more dimensions than the trees are compiled for.
struct BruteForce {
    cloud: usize,
}

impl CloudIndex for BruteForce {
    fn fill(
        &self,
        support: &CloudBatch,
        queries: &CloudBatch,
        cloud: usize,
        window: NeighborWindow,
        indices: &mut [u32],
        valid: &mut [bool],
    ) {
        debug_assert_eq!(cloud, self.cloud);
        brute_force_cloud(support, cloud, queries, window, indices, valid);
    }
}

/// Search structures over one cloud's points, with the points themselves for exact distances.
struct CloudTree<const D: usize> {
    /// The k-d tree of the per-query search (radius windows, more than 3 axes, clouds of at most
    /// k points), built on first use, on one thread: a parallel build inside the lock could pick
    /// up another query of this cloud on the same thread and wait on itself.
    tree: OnceLock<ImmutableKdTree<f32, D>>,
    /// The block tree of the chunked k-NN search (clouds of up to 3 axes).
    blocks: Option<BlockTree>,
    points: Vec<[f32; D]>,
    /// Global index of the cloud's first point.
    base: u32,
}

impl<const D: usize> CloudTree<D> {
    fn build(support: &CloudBatch, cloud: usize) -> Self {
        let range = support.range(cloud);
        let points: Vec<[f32; D]> = support.coords[range.start * D..range.end * D]
            .chunks_exact(D)
            .map(|c| c.try_into().expect("chunks of D coordinates"))
            .collect();
        let blocks = (D <= 3).then(|| BlockTree::build(&points));
        CloudTree { tree: OnceLock::new(), blocks, points, base: range.start as u32 }
    }

    fn tree(&self) -> &ImmutableKdTree<f32, D> {
        self.tree.get_or_init(|| ImmutableKdTree::new_from_slice(&self.points).expect("a validated, non-empty cloud builds a tree"))
    }
}

impl<const D: usize> CloudIndex for CloudTree<D> {
    fn fill(
        &self,
        _support: &CloudBatch,
        queries: &CloudBatch,
        cloud: usize,
        window: NeighborWindow,
        indices: &mut [u32],
        valid: &mut [bool],
    ) {
        let query_range = queries.range(cloud);
        let k = window.slots();
        let radius2 = window.squared_radius();
        if let (None, Some(blocks), true) = (radius2, &self.blocks, self.points.len() > k) {
            let local: Vec<[f32; D]> = queries.coords[query_range.start * D..query_range.end * D]
                .chunks_exact(D)
                .map(|c| c.try_into().expect("chunks of D coordinates"))
                .collect();
            chunked_knn(blocks, &self.points, self.base, &local, k, indices, valid);
            return;
        }
        let query_start = query_range.start;
        let tree = self.tree();
        indices.par_chunks_mut(k).zip(valid.par_chunks_mut(k)).enumerate().with_min_len(QUERIES_PER_TASK).for_each_init(
            Vec::new,
            |candidates, (local, (row_indices, row_valid))| {
                let q: [f32; D] = queries.point(query_start + local).try_into().expect("D coordinates");
                nearest_candidates(tree, &self.points, &q, k, radius2, candidates);
                for c in candidates.iter_mut() {
                    c.1 += self.base;
                }
                fill_row(candidates, self.base, row_indices, row_valid);
            },
        );
    }
}

/// The candidates for one query: at least the `k` nearest (within the radius, if any), and
/// every point tied with the k-th, as `(squared distance, local index)`.
///
/// Asks the tree for `k + 1` points; only when the extra one ties with the k-th (lidar rings,
/// grids, duplicates) does it fetch the whole tied shell, so that the final `(distance, index)`
/// order does not depend on the tree's traversal order.
fn nearest_candidates<const D: usize>(
    tree: &ImmutableKdTree<f32, D>,
    points: &[[f32; D]],
    q: &[f32; D],
    k: usize,
    radius2: Option<f32>,
    out: &mut Vec<(f32, u32)>,
) {
    out.clear();
    let want = NonZeroUsize::new((k + 1).min(points.len())).expect("non-empty cloud");
    let distance = |item: u32| squared_distance(q, &points[item as usize]);
    let in_radius = |d: f32| radius2.is_none_or(|r2| d <= r2);
    let found = match radius2 {
        None => tree.query(q).nearest_n::<SquaredEuclidean<f32>>(want).execute(),
        Some(r2) => tree.query(q).nearest_n::<SquaredEuclidean<f32>>(want).within(r2).execute(),
    };
    out.extend(found.iter().map(|r| (distance(r.item), r.item)).filter(|(d, _)| in_radius(*d)));
    if out.len() <= k {
        return;
    }
    out.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let kth = out[k - 1].0;
    if out[k].0 != kth {
        out.truncate(k);
        return;
    }
    // A tie crosses the k-th slot: take every point at distance <= kth (with a hair of slack
    // for the tree's own rounding, then filtered by the exact distance used everywhere).
    let shell = kth + kth.abs() * 1e-5 + f32::MIN_POSITIVE;
    let tied = tree.query(q).within::<SquaredEuclidean<f32>>(shell).execute();
    out.clear();
    out.extend(tied.iter().map(|r| (distance(r.item), r.item)).filter(|(d, _)| *d <= kth));
}
