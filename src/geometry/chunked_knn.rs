//! K nearest neighbours for many queries at once: queries in Morton order are taken in small,
//! compact chunks; within a chunk, groups of nearby queries share one k-NN query (kiddo's tree)
//! that bounds every member's k-th distance and one ball query (`BlockTree`) that fetches every
//! support point that could be among their neighbours, with its coordinates; each member then
//! picks its `k` from that short candidate list with a vectorised distance loop
//! (`candidate_keys`). Exact: it returns what the per-query search returns (the `k` smallest by
//! `(squared distance, index)`). Clouds of one or two axes are searched as points with z = 0.

use kiddo::SquaredEuclidean;
use rayon::prelude::*;

use super::block_tree::{BallPoints, BlockTree};
use super::candidate_keys::keep_within;
use super::neighborhood::squared_distance;
use super::spatial_order::spatial_order;

/// Queries per chunk. Within a chunk a group reuses the previous group's candidates, so longer
/// chunks save tree queries: on the 124,668-point lidar frame with k = 50, 256 took 187 ms
/// against 202 ms for 64 and 221 ms for 32 (512 and 1024: no better).
const CHUNK: usize = 256;

/// Members farther than this fraction of the centre's k-th distance from the centre go to a
/// later group: one outlier would otherwise inflate the whole group's ball.
const NEAR: f32 = 0.75;

/// Writes the `k` nearest of `points` (local indices + `base`) for every query into its row of
/// `indices` / `valid` (`[queries.len(), k]`). Requires `points.len() > k`; `tree` and
/// `blocks` hold the same `points`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn chunked_knn<const D: usize, T>(
    tree: &T,
    blocks: &BlockTree,
    points: &[[f32; D]],
    base: u32,
    queries: &[[f32; D]],
    k: usize,
    indices: &mut [u32],
    valid: &mut [bool],
) where
    T: TreeQueries<D> + Sync,
{
    assert!(points.len() > k && k > 0, "chunked search needs more than k = {k} support points");
    assert_eq!(indices.len(), queries.len() * k);
    assert_eq!(valid.len(), queries.len() * k);
    let flat: Vec<f32> = queries.iter().flatten().copied().collect();
    let order = spatial_order(&flat, D);
    let rows = RowWriter { indices: indices.as_mut_ptr(), valid: valid.as_mut_ptr(), k };
    order.par_chunks(CHUNK).for_each_init(Scratch::default, |scratch, chunk| {
        search_chunk(tree, blocks, points, base, queries, chunk, k, scratch, &rows);
    });
}

/// What the chunked search needs from a tree: a k-NN query, unsorted, as local indices.
pub(crate) trait TreeQueries<const D: usize> {
    /// The `k` nearest points' indices (any order).
    fn nearest(&self, q: &[f32; D], k: usize, out: &mut Vec<u32>);
}

impl<const D: usize> TreeQueries<D> for kiddo::ImmutableKdTree<f32, D> {
    fn nearest(&self, q: &[f32; D], k: usize, out: &mut Vec<u32>) {
        let k = std::num::NonZeroUsize::new(k).expect("k > 0");
        out.clear();
        out.extend(self.query(q).nearest_n::<SquaredEuclidean<f32>>(k).unsorted().execute().iter().map(|r| r.item));
    }
}

/// A point of one to three axes as x, y, z (missing axes 0).
fn in_space<const D: usize>(p: &[f32; D]) -> [f32; 3] {
    std::array::from_fn(|axis| if axis < D { p[axis] } else { 0.0 })
}

/// A squared bound on the k-th distance of a point `squared_apart` (squared) from another whose k
/// nearest all lie within `radius`: by the triangle inequality they all lie within
/// `sqrt(squared_apart) + radius` of it. Padded for rounding in the distances it is compared with.
fn triangle_bound(squared_apart: f32, radius: f32) -> f32 {
    let reach = squared_apart.sqrt() + radius;
    reach * reach * (1.0 + 1e-5) + f32::MIN_POSITIVE
}

/// Disjoint row writes from several threads.
struct RowWriter {
    indices: *mut u32,
    valid: *mut bool,
    k: usize,
}

// SAFETY: every query (row) belongs to exactly one chunk (`order` is a permutation), so no two
// threads ever write the same row.
unsafe impl Sync for RowWriter {}

impl RowWriter {
    /// # Safety
    /// `row` must be in bounds and written by one thread only.
    // The point of the type: disjoint rows of one table handed out to the search threads.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, row: usize) -> (&mut [u32], &mut [bool]) {
        unsafe {
            (
                std::slice::from_raw_parts_mut(self.indices.add(row * self.k), self.k),
                std::slice::from_raw_parts_mut(self.valid.add(row * self.k), self.k),
            )
        }
    }
}

#[derive(Default)]
struct Scratch {
    seed: Vec<u32>,
    candidates: BallPoints,
    picked: Vec<(f32, u32)>,
    /// One member's kept candidates as `candidate_keys::distance_key`s (`c + 8` entries).
    keys: Vec<u64>,
}

#[allow(clippy::too_many_arguments)]
fn search_chunk<const D: usize, T: TreeQueries<D>>(
    tree: &T,
    blocks: &BlockTree,
    points: &[[f32; D]],
    base: u32,
    queries: &[[f32; D]],
    chunk: &[u32],
    k: usize,
    s: &mut Scratch,
    rows: &RowWriter,
) {
    // Groups around successive centres: the first member not yet searched becomes a centre, and
    // every other open member near it joins its group.
    let mut open = [true; CHUNK];
    // The previous group's centre and squared reach: its candidates are every point in that ball.
    let mut previous: Option<([f32; D], f32)> = None;
    for first in 0..chunk.len() {
        if !open[first] {
            continue;
        }
        let centre = queries[chunk[first] as usize];
        // Any k points bound every member's k-th distance (the k-th nearest is no farther than
        // the farthest of any k points): the centre's k nearest among the previous group's
        // candidates when the centre lies in that group's ball, else from the tree.
        let centre_bound = match previous {
            Some((c, r2)) if squared_distance(&centre, &c) <= r2 && s.candidates.len() >= k => {
                let ([xs, ys, zs], at) = (&s.candidates.coords, in_space(&centre));
                s.picked.clear();
                s.picked.extend(s.candidates.ids.iter().enumerate().map(|(i, &p)| {
                    let (dx, dy, dz) = (at[0] - xs[i], at[1] - ys[i], at[2] - zs[i]);
                    (dx * dx + dy * dy + dz * dz, p)
                }));
                let (_, &mut kth, _) = s.picked.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
                s.seed.clear();
                s.seed.extend(s.picked[..k].iter().map(|&(_, p)| p));
                kth.0
            }
            _ => {
                tree.nearest(&centre, k, &mut s.seed);
                s.seed.iter().map(|&p| squared_distance(&centre, &points[p as usize])).fold(0.0f32, f32::max)
            }
        };
        let near2 = NEAR * NEAR * centre_bound;
        let centre_radius = centre_bound.sqrt();
        let mut reach = 0.0f32;
        let mut bounds = [f32::NAN; CHUNK];
        for member in first..chunk.len() {
            let qp = &queries[chunk[member] as usize];
            let to_centre = squared_distance(qp, &centre);
            if !open[member] || (member != first && to_centre > near2) {
                continue;
            }
            open[member] = false;
            // Every seed is within the centre's radius of the centre, so within this of the member.
            let bound = triangle_bound(to_centre, centre_radius);
            bounds[member] = bound;
            reach = reach.max(to_centre.sqrt() + bound.sqrt());
        }
        // Every point within a member's bound lies within `reach` of the centre; pad for rounding.
        // When that ball lies inside the previous group's, its candidates are already at hand.
        let inside = previous.is_some_and(|(c, r2)| squared_distance(&centre, &c).sqrt() + reach <= r2.sqrt() * (1.0 - 1e-4));
        if !inside {
            let r2 = reach * reach * (1.0 + 1e-4) + f32::MIN_POSITIVE;
            blocks.within(in_space(&centre), r2, &mut s.candidates);
            previous = Some((centre, reach * reach));
        }
        pick_group(points, base, queries, chunk, &bounds, k, s, rows);
    }
}

/// Each member with a bound picks its `k` nearest from the group's candidates.
#[allow(clippy::too_many_arguments)]
fn pick_group<const D: usize>(
    points: &[[f32; D]],
    base: u32,
    queries: &[[f32; D]],
    chunk: &[u32],
    bounds: &[f32; CHUNK],
    k: usize,
    s: &mut Scratch,
    rows: &RowWriter,
) {
    let c = s.candidates.len();
    let [xs, ys, zs] = &s.candidates.coords;
    s.keys.clear();
    s.keys.resize(c + 8, 0);
    // The member searched last.
    let mut previous: Option<u32> = None;
    for (&q, &centre_bound) in chunk.iter().zip(bounds) {
        if centre_bound.is_nan() {
            continue; // another group's member
        }
        let mut bound = centre_bound;
        let qp = &queries[q as usize];
        // The previous member's k neighbours bound this member's k-th distance too, often more
        // tightly than the centre's (members follow each other in Morton order); fewer keys
        // pass the filter and the sort below is shorter.
        if let Some(previous) = previous {
            let previous_kth = f32::from_bits((s.keys[k - 1] >> 32) as u32);
            bound = bound.min(triangle_bound(squared_distance(qp, &queries[previous as usize]), previous_kth.sqrt()));
        }
        previous = Some(q);
        let mut kept = keep_within([xs, ys, zs], &s.candidates.ids, base, in_space(qp), bound, &mut s.keys);
        if kept < k {
            // Only rounding in the triangle bounds can leave fewer than k; the seeds' own farthest
            // distance is a bound by construction, and no larger than the centre's triangle bound
            // the group's ball was fetched for.
            let seeds_bound = s.seed.iter().map(|&p| squared_distance(qp, &points[p as usize])).fold(0.0f32, f32::max);
            kept = keep_within([xs, ys, zs], &s.candidates.ids, base, in_space(qp), seeds_bound, &mut s.keys);
            assert!(kept >= k, "the chunked search lost a neighbour: {kept} < k = {k} candidates within the seeds' bound");
        }
        s.keys[..kept].sort_unstable();
        // SAFETY: q < queries.len() and this chunk owns row q.
        let (row_indices, row_valid) = unsafe { rows.row(q as usize) };
        for ((index, valid), &key) in row_indices.iter_mut().zip(row_valid.iter_mut()).zip(&s.keys[..k]) {
            *index = key as u32;
            *valid = true;
        }
    }
}
