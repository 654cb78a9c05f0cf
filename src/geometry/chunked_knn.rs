//! K nearest neighbours for many queries at once: queries in Morton order are taken in small,
//! compact chunks; within a chunk, groups of nearby queries share the centre's k nearest, which
//! bound every member's k-th distance, and one ball query (`BlockTree`) that fetches every
//! support point that could be among their neighbours, with its coordinates; each member then
//! picks its `k` from that short candidate list with a vectorised distance loop
//! (`candidate_keys`). Exact: it returns what the per-query search returns (the `k` smallest by
//! `(squared distance, index)`). Clouds of one or two axes are searched as points with z = 0.

use rayon::prelude::*;

use super::block_tree::{BallPoints, BlockTree};
use super::candidate_keys::keep_within;
use super::neighborhood::squared_distance;
use super::spatial_order::spatial_order;

/// Queries per chunk. Within a chunk a group reuses the previous group's candidates, so longer
/// chunks save tree queries: on the 124,668-point lidar frame with k = 50, 256 took 187 ms
/// against 202 ms for 64 and 221 ms for 32 (512 and 1024: no better).
const CHUNK: usize = 256;

/// The first seed ball has the last group's k-th radius times this; each next one this much more.
const SEED_GROWTH: f32 = 1.5;
/// A search task's first seed ball has the block tree's typical radius divided by this.
const FIRST_SEED_SHRINK: f32 = 64.0;

/// A member's k-th distance is first guessed as the previous member's plus this fraction of the
/// distance between the two (the triangle bound takes all of it); when fewer than k candidates
/// lie within the guess, the bound decides. On the 124,668-point frame with k = 50, 0.25 kept 59
/// keys a member on average (83% at most 64, the sorting network's size) and fell back for 10%
/// of members; 0.5 kept 65 (70%, 3% fell back), the bound alone 77 (45%).
const GUESS: f32 = 0.25;

/// Members farther than this fraction of the centre's k-th distance from the centre go to a
/// later group: one outlier would otherwise inflate the whole group's ball.
const NEAR: f32 = 0.75;

/// Writes the `k` nearest of `points` (local indices + `base`) for every query into its row of
/// `indices` / `valid` (`[queries.len(), k]`). Requires `points.len() > k`; `blocks` holds the
/// same `points`.
pub(crate) fn chunked_knn<const D: usize>(
    blocks: &BlockTree,
    points: &[[f32; D]],
    base: u32,
    queries: &[[f32; D]],
    k: usize,
    indices: &mut [u32],
    valid: &mut [bool],
) {
    assert!(points.len() > k && k > 0, "chunked search needs more than k = {k} support points");
    assert_eq!(indices.len(), queries.len() * k);
    assert_eq!(valid.len(), queries.len() * k);
    // The queries in Morton order: the block tree's own order when they are its points.
    let order = if queries == points {
        std::borrow::Cow::Borrowed(blocks.order())
    } else {
        let flat: Vec<f32> = queries.iter().flatten().copied().collect();
        std::borrow::Cow::Owned(spatial_order(&flat, D))
    };
    let rows = RowWriter { indices: indices.as_mut_ptr(), valid: valid.as_mut_ptr(), k };
    order.par_chunks(CHUNK).for_each_init(Scratch::default, |scratch, chunk| {
        search_chunk(blocks, points, base, queries, chunk, k, scratch, &rows);
    });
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
    /// The ball of the centre's seeds, when they do not come from the candidates.
    seed_ball: BallPoints,
    /// The last group's centre's k-th distance (not squared).
    seed_radius: Option<f32>,
    picked: Vec<(f32, u32)>,
    /// One member's kept candidates as `candidate_keys::distance_key`s (`c + 8` entries).
    keys: Vec<u64>,
}

/// The `k` nearest of `found` to `at` into `seed` (any order); returns the k-th squared distance.
/// Requires `found.len() >= k`.
fn nearest_among(found: &BallPoints, at: [f32; 3], k: usize, picked: &mut Vec<(f32, u32)>, seed: &mut Vec<u32>) -> f32 {
    let [xs, ys, zs] = &found.coords;
    picked.clear();
    picked.extend(found.ids.iter().enumerate().map(|(i, &p)| {
        let (dx, dy, dz) = (at[0] - xs[i], at[1] - ys[i], at[2] - zs[i]);
        (dx * dx + dy * dy + dz * dz, p)
    }));
    let (_, &mut (kth, _), _) = picked.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
    seed.clear();
    seed.extend(picked[..k].iter().map(|&(_, p)| p));
    kth
}

/// The centre's `k` nearest from ball queries around it, the first one with the last group's
/// k-th radius times `SEED_GROWTH` (neighbouring groups have similar densities), growing by that
/// factor while the ball holds fewer than `k` points: a ball with at least `k` points holds the
/// centre's `k` nearest. A search task's first group (a fresh scratch) has no radius to start
/// from: it starts from the block tree's typical radius over `FIRST_SEED_SHRINK` and doubles (one
/// cloud-wide guess is far too large near a lidar, where a ball of it can hold thousands of points). Ends: the radius grows
/// to infinity at worst, and that ball holds all of the more than `k` points.
fn seeds_from_ball(blocks: &BlockTree, at: [f32; 3], k: usize, s: &mut Scratch) -> f32 {
    let (mut radius, growth) = match s.seed_radius {
        Some(r) if r > 0.0 => (r * SEED_GROWTH, SEED_GROWTH),
        _ => (blocks.typical_radius(k) / FIRST_SEED_SHRINK, 2.0),
    };
    loop {
        blocks.within(at, radius * radius, &mut s.seed_ball);
        if s.seed_ball.len() >= k {
            return nearest_among(&s.seed_ball, at, k, &mut s.picked, &mut s.seed);
        }
        radius *= growth;
    }
}

#[allow(clippy::too_many_arguments)]
fn search_chunk<const D: usize>(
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
        // candidates when the centre lies in that group's ball, else from a ball around it.
        let at = in_space(&centre);
        let centre_bound = match previous {
            Some((c, r2)) if squared_distance(&centre, &c) <= r2 && s.candidates.len() >= k => {
                nearest_among(&s.candidates, at, k, &mut s.picked, &mut s.seed)
            }
            _ => seeds_from_ball(blocks, at, k, s),
        };
        s.seed_radius = Some(centre_bound.sqrt());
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
        let qp = &queries[q as usize];
        let mut bound = centre_bound;
        let mut guess = centre_bound;
        // The previous member's k neighbours bound this member's k-th distance too, often more
        // tightly than the centre's (members follow each other in Morton order); a guess below
        // that bound, kept when at least k candidates lie within it, shortens the sort further.
        if let Some(previous) = previous {
            let previous_kth = f32::from_bits((s.keys[k - 1] >> 32) as u32).sqrt();
            let apart = squared_distance(qp, &queries[previous as usize]);
            bound = bound.min(triangle_bound(apart, previous_kth));
            let g = previous_kth + GUESS * apart.sqrt();
            guess = bound.min(g * g);
        }
        previous = Some(q);
        let mut kept = keep_within([xs, ys, zs], &s.candidates.ids, base, in_space(qp), guess, &mut s.keys);
        if kept < k && guess < bound {
            kept = keep_within([xs, ys, zs], &s.candidates.ids, base, in_space(qp), bound, &mut s.keys);
        }
        if kept < k {
            // Only rounding in the triangle bounds can leave fewer than k; the seeds' own farthest
            // distance is a bound by construction, and no larger than the centre's triangle bound
            // the group's ball was fetched for.
            let seeds_bound = s.seed.iter().map(|&p| squared_distance(qp, &points[p as usize])).fold(0.0f32, f32::max);
            kept = keep_within([xs, ys, zs], &s.candidates.ids, base, in_space(qp), seeds_bound, &mut s.keys);
            assert!(kept >= k, "the chunked search lost a neighbour: {kept} < k = {k} candidates within the seeds' bound");
        }
        super::key_sort::sort_keys(&mut s.keys[..kept]);
        // SAFETY: q < queries.len() and this chunk owns row q.
        let (row_indices, row_valid) = unsafe { rows.row(q as usize) };
        for ((index, valid), &key) in row_indices.iter_mut().zip(row_valid.iter_mut()).zip(&s.keys[..k]) {
            *index = key as u32;
            *valid = true;
        }
    }
}
