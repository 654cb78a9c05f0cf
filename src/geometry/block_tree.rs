//! Ball queries for the chunked K-nearest-neighbour search: the support points in Morton order,
//! cut into leaves of `LEAF` consecutive points, under a tree of bounding boxes with `FAN`
//! children per node. A query tests a node's `FAN` child boxes at once and a leaf's points 8 at a
//! time, and hands back the points in the ball with their coordinates (axis-major), so the search
//! reads every candidate's coordinates from one short contiguous buffer instead of gathering
//! them from the cloud. Points of fewer than three axes are stored with zeros for the missing
//! ones (which leaves every squared distance unchanged).

use super::spatial_order::spatial_order;

/// Points per leaf (two 8-lane steps).
const LEAF: usize = 16;
/// Children per node (one 8-lane box test).
const FAN: usize = 8;

/// Axis-aligned boxes, axis-major (`low[axis][box]`), padded with empty boxes (low `+inf`, high
/// `-inf`, which the box test skips even for an infinite radius) to a whole number of `FAN`
/// groups.
struct Boxes {
    low: [Vec<f32>; 3],
    high: [Vec<f32>; 3],
}

/// The support points of one cloud, ready for ball queries.
pub(crate) struct BlockTree {
    /// Coordinates in Morton order, axis-major `[3][padded]`, padded with NaN to whole leaves (a
    /// NaN distance fails every compare, so padding is never found, whatever the radius).
    coords: [Vec<f32>; 3],
    /// Each sorted point's index in the cloud (`u32::MAX` for the padding).
    ids: Vec<u32>,
    /// Points held, padding not included.
    points: usize,
    /// `levels[0]`: one box per leaf; `levels[l]`: one box per `FAN` boxes of level `l - 1`; the
    /// last level has one group of `FAN` (the root's children).
    levels: Vec<Boxes>,
}

/// What one ball query found: the points' cloud indices and their coordinates, axis-major
/// (`coords[axis][i]` belongs to `ids[i]`), roughly in Morton order.
#[derive(Default)]
pub(crate) struct BallPoints {
    pub(crate) ids: Vec<u32>,
    pub(crate) coords: [Vec<f32>; 3],
    /// Traversal stack: `(level, first box)` of the groups still to test.
    stack: Vec<(usize, usize)>,
}

impl BallPoints {
    pub(crate) fn len(&self) -> usize {
        self.ids.len()
    }

    fn clear(&mut self) {
        self.ids.clear();
        self.coords.iter_mut().for_each(Vec::clear);
    }
}

impl BlockTree {
    /// Sorts the points into Morton order and builds the boxes bottom-up: O(n log n) for the
    /// sort, O(n) for the rest; 16 bytes per point.
    pub(crate) fn build<const D: usize>(points: &[[f32; D]]) -> Self {
        assert!((1..=3).contains(&D), "block trees hold points of 1 to 3 axes, not {D}");
        let n = points.len();
        let flat: Vec<f32> = points.iter().flatten().copied().collect();
        let mut ids = spatial_order(&flat, D);
        let padded = n.div_ceil(LEAF) * LEAF;
        let coords: [Vec<f32>; 3] = std::array::from_fn(|axis| {
            let mut values: Vec<f32> = ids.iter().map(|&i| if axis < D { points[i as usize][axis] } else { 0.0 }).collect();
            values.resize(padded, f32::NAN);
            values
        });
        ids.resize(padded, u32::MAX);
        let leaves = Boxes::from_fn(n.div_ceil(LEAF), |leaf, axis| {
            let values = &coords[axis][leaf * LEAF..(leaf * LEAF + LEAF).min(n)];
            (values.iter().copied().fold(f32::INFINITY, f32::min), values.iter().copied().fold(f32::NEG_INFINITY, f32::max))
        });
        let mut levels = vec![leaves];
        while levels.last().expect("the leaf level").count() > FAN {
            let below = levels.last().expect("the leaf level");
            let parents = Boxes::from_fn(below.count() / FAN, |parent, axis| {
                let span = parent * FAN..parent * FAN + FAN;
                let low = below.low[axis][span.clone()].iter().copied().fold(f32::INFINITY, f32::min);
                (low, below.high[axis][span].iter().copied().fold(f32::NEG_INFINITY, f32::max))
            });
            levels.push(parents);
        }
        BlockTree { coords, ids, points: n, levels }
    }

    /// The points' Morton order (`order[new] = old`, as `spatial_order` gives it).
    pub(crate) fn order(&self) -> &[u32] {
        &self.ids[..self.points]
    }

    /// A first guess at the radius that holds `k` points: the cloud's diagonal times `sqrt(k / n)`
    /// (the spacing of points spread over a surface), or 1 for a cloud of one spot. Positive.
    pub(crate) fn typical_radius(&self, k: usize) -> f32 {
        let top = self.levels.last().expect("at least the leaf level");
        let extent: f32 = (0..3)
            .map(|axis| {
                let low = top.low[axis].iter().copied().fold(f32::INFINITY, f32::min);
                let high = top.high[axis].iter().copied().fold(f32::NEG_INFINITY, f32::max);
                (high - low).max(0.0).powi(2)
            })
            .sum();
        let radius = extent.sqrt() * (k as f32 / self.points.max(1) as f32).sqrt();
        if radius.is_finite() && radius > 0.0 { radius } else { 1.0 }
    }

    /// Every point with squared distance (`((dx² + dy²) + dz²`, no fused multiply-add) at most
    /// `r2` from `centre`, into `out` (cleared first).
    pub(crate) fn within(&self, centre: [f32; 3], r2: f32, out: &mut BallPoints) {
        out.clear();
        out.stack.clear();
        out.stack.push((self.levels.len() - 1, 0));
        while let Some((level, first)) = out.stack.pop() {
            let boxes = &self.levels[level];
            let mut hits = boxes.reached(first, centre, r2);
            while hits != 0 {
                let node = first + hits.trailing_zeros() as usize;
                hits &= hits - 1;
                if level == 0 {
                    self.collect_leaf(node, centre, r2, out);
                } else {
                    out.stack.push((level - 1, node * FAN));
                }
            }
        }
    }

    /// Appends the points of `leaf` within the ball to `out`.
    fn collect_leaf(&self, leaf: usize, centre: [f32; 3], r2: f32, out: &mut BallPoints) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present; `leaf` is a real leaf (its box was reached), so its LEAF
            // points lie inside the padded coordinates.
            unsafe { self.collect_leaf_avx2(leaf, centre, r2, out) };
            return;
        }
        self.collect_leaf_scalar(leaf, centre, r2, out);
    }

    /// The definition: one point at a time.
    fn collect_leaf_scalar(&self, leaf: usize, centre: [f32; 3], r2: f32, out: &mut BallPoints) {
        let [xs, ys, zs] = &self.coords;
        for i in leaf * LEAF..(leaf + 1) * LEAF {
            let (dx, dy, dz) = (centre[0] - xs[i], centre[1] - ys[i], centre[2] - zs[i]);
            if dx * dx + dy * dy + dz * dz <= r2 {
                out.ids.push(self.ids[i]);
                out.coords[0].push(xs[i]);
                out.coords[1].push(ys[i]);
                out.coords[2].push(zs[i]);
            }
        }
    }

    /// Eight points per step: distances, one compare, the kept lanes of the indices and of each
    /// axis permuted to the front and stored past the found points.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn collect_leaf_avx2(&self, leaf: usize, centre: [f32; 3], r2: f32, out: &mut BallPoints) {
        use crate::left_pack::LEFT_PACK;
        use std::arch::x86_64::*;
        let found = out.len();
        out.ids.reserve(LEAF);
        out.coords.iter_mut().for_each(|axis| axis.reserve(LEAF));
        let [xs, ys, zs] = &self.coords;
        let (cx, cy, cz) = (_mm256_set1_ps(centre[0]), _mm256_set1_ps(centre[1]), _mm256_set1_ps(centre[2]));
        let limit = _mm256_set1_ps(r2);
        let mut kept = found;
        for start in [leaf * LEAF, leaf * LEAF + 8] {
            // SAFETY: a leaf's 16 entries are in bounds of every axis and of `ids` (all padded
            // to whole leaves; padded lanes are NaN and never pass the compare). Stores land
            // in `[kept, kept + 8)`, inside the LEAF entries reserved past `found`.
            unsafe {
                let x = _mm256_loadu_ps(xs.as_ptr().add(start));
                let y = _mm256_loadu_ps(ys.as_ptr().add(start));
                let z = _mm256_loadu_ps(zs.as_ptr().add(start));
                let (dx, dy, dz) = (_mm256_sub_ps(cx, x), _mm256_sub_ps(cy, y), _mm256_sub_ps(cz, z));
                let distance = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
                let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(distance, limit)) as usize;
                if mask == 0 {
                    continue;
                }
                let pack = _mm256_loadu_si256(LEFT_PACK[mask].as_ptr() as *const __m256i);
                let ids = _mm256_loadu_si256(self.ids.as_ptr().add(start) as *const __m256i);
                _mm256_storeu_si256(out.ids.as_mut_ptr().add(kept) as *mut __m256i, _mm256_permutevar8x32_epi32(ids, pack));
                for (axis, values) in [x, y, z].into_iter().enumerate() {
                    _mm256_storeu_ps(out.coords[axis].as_mut_ptr().add(kept), _mm256_permutevar8x32_ps(values, pack));
                }
                kept += mask.count_ones() as usize;
            }
        }
        // SAFETY: entries `found..kept` were written above, within the reserved capacity.
        unsafe {
            out.ids.set_len(kept);
            out.coords.iter_mut().for_each(|axis| axis.set_len(kept));
        }
    }
}

impl Boxes {
    /// `count` boxes from `bounds(box, axis) = (low, high)`, padded to whole groups of `FAN`
    /// (at least one).
    fn from_fn(count: usize, bounds: impl Fn(usize, usize) -> (f32, f32)) -> Self {
        let padded = count.div_ceil(FAN).max(1) * FAN;
        let mut low: [Vec<f32>; 3] = std::array::from_fn(|_| vec![f32::INFINITY; padded]);
        let mut high: [Vec<f32>; 3] = std::array::from_fn(|_| vec![f32::NEG_INFINITY; padded]);
        for b in 0..count {
            for axis in 0..3 {
                (low[axis][b], high[axis][b]) = bounds(b, axis);
            }
        }
        Boxes { low, high }
    }

    /// Boxes held, padding included.
    fn count(&self) -> usize {
        self.low[0].len()
    }

    /// A bit per box of `first..first + FAN` that the ball reaches (squared distance from the
    /// centre to the box at most `r2`; never an empty box). Never misses a box holding a point
    /// the leaf test keeps: per axis the gap to the box is at most the gap to any point in it,
    /// also after rounding (and an infinite gap only where the point's distance is infinite too).
    fn reached(&self, first: usize, centre: [f32; 3], r2: f32) -> u32 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present; `first` starts a whole group of FAN padded boxes.
            return unsafe { self.reached_avx2(first, centre, r2) };
        }
        self.reached_scalar(first, centre, r2)
    }

    fn reached_scalar(&self, first: usize, centre: [f32; 3], r2: f32) -> u32 {
        let mut hits = 0;
        for b in 0..FAN {
            let mut distance = 0.0f32;
            for (axis, &c) in centre.iter().enumerate() {
                let gap = (self.low[axis][first + b] - c).max(c - self.high[axis][first + b]).max(0.0);
                distance += gap * gap;
            }
            let holds_points = self.low[0][first + b] <= self.high[0][first + b];
            hits |= u32::from(distance <= r2 && holds_points) << b;
        }
        hits
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn reached_avx2(&self, first: usize, centre: [f32; 3], r2: f32) -> u32 {
        use std::arch::x86_64::*;
        let zero = _mm256_setzero_ps();
        let mut distance = zero;
        // SAFETY: as below.
        let holds_points = unsafe {
            _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_loadu_ps(self.low[0].as_ptr().add(first)), _mm256_loadu_ps(self.high[0].as_ptr().add(first)))
        };
        for (axis, &c) in centre.iter().enumerate() {
            // SAFETY: first + FAN <= count for every axis (whole padded groups).
            let gap = unsafe {
                let c = _mm256_set1_ps(c);
                let below = _mm256_sub_ps(_mm256_loadu_ps(self.low[axis].as_ptr().add(first)), c);
                let above = _mm256_sub_ps(c, _mm256_loadu_ps(self.high[axis].as_ptr().add(first)));
                _mm256_max_ps(_mm256_max_ps(below, above), zero)
            };
            distance = _mm256_add_ps(distance, _mm256_mul_ps(gap, gap));
        }
        _mm256_movemask_ps(_mm256_and_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(distance, _mm256_set1_ps(r2)), holds_points)) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::neighborhood::squared_distance;
    use crate::rng::SplitMix64;

    /// Clusters, duplicates and a thin ring: the shapes Morton blocks find hard.
    fn cloud(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = SplitMix64::new(seed);
        let mut points: Vec<[f32; 3]> = (0..n)
            .map(|i| match i % 3 {
                0 => [rng.uniform_in(-20.0, 20.0), rng.uniform_in(-20.0, 20.0), rng.uniform_in(-2.0, 2.0)],
                1 => {
                    let angle = rng.uniform_in(0.0, std::f32::consts::TAU);
                    [8.0 * angle.cos(), 8.0 * angle.sin(), -1.7]
                }
                _ => [rng.uniform_in(3.0, 3.5), rng.uniform_in(-1.0, -0.5), rng.uniform_in(0.0, 0.2)],
            })
            .collect();
        for i in (0..n).step_by(11) {
            points[i] = points[i / 2];
        }
        points
    }

    fn expected(points: &[[f32; 3]], centre: [f32; 3], r2: f32) -> Vec<u32> {
        (0..points.len() as u32).filter(|&i| squared_distance(&centre, &points[i as usize]) <= r2).collect()
    }

    fn sorted_ids(found: &BallPoints) -> Vec<u32> {
        let mut ids = found.ids.clone();
        ids.sort_unstable();
        ids
    }

    #[test]
    fn a_ball_finds_exactly_the_points_within_it_with_their_coordinates() {
        for (n, seed) in [(0, 1), (1, 2), (15, 3), (16, 4), (17, 5), (130, 6), (3000, 7)] {
            let points = cloud(n, seed);
            let tree = BlockTree::build(&points);
            let mut rng = SplitMix64::new(seed + 100);
            let mut found = BallPoints::default();
            for _ in 0..40 {
                let centre = match points.len() {
                    0 => [0.0; 3],
                    len => points[(rng.next_u64() % len as u64) as usize],
                };
                for r2 in [0.0, 0.01, 0.5, 4.0, 1e4, f32::INFINITY] {
                    tree.within(centre, r2, &mut found);
                    assert_eq!(sorted_ids(&found), expected(&points, centre, r2), "n = {n}, r2 = {r2}");
                    for (i, &id) in found.ids.iter().enumerate() {
                        let at = [found.coords[0][i], found.coords[1][i], found.coords[2][i]];
                        assert_eq!(at, points[id as usize], "coordinates of point {id}");
                    }
                }
            }
        }
    }

    #[test]
    fn vector_and_scalar_leaves_and_box_tests_agree() {
        let points = cloud(500, 9);
        let tree = BlockTree::build(&points);
        let (mut fast, mut scalar) = (BallPoints::default(), BallPoints::default());
        for leaf in 0..500usize.div_ceil(LEAF) {
            for r2 in [0.0, 1.0, 30.0, f32::INFINITY] {
                let centre = points[leaf * 7 % 500];
                fast.clear();
                scalar.clear();
                tree.collect_leaf(leaf, centre, r2, &mut fast);
                tree.collect_leaf_scalar(leaf, centre, r2, &mut scalar);
                assert_eq!((&fast.ids, &fast.coords), (&scalar.ids, &scalar.coords), "leaf {leaf}, r2 = {r2}");
            }
        }
        for (level, boxes) in tree.levels.iter().enumerate() {
            for first in (0..boxes.count()).step_by(FAN) {
                for r2 in [0.0, 2.0, 50.0, f32::INFINITY] {
                    let centre = points[first % 500];
                    assert_eq!(boxes.reached(first, centre, r2), boxes.reached_scalar(first, centre, r2), "level {level}");
                }
            }
        }
    }

    #[test]
    fn points_of_two_axes_are_searched_in_their_plane() {
        let points: Vec<[f32; 2]> = (0..200).map(|i| [(i % 20) as f32, (i / 20) as f32]).collect();
        let tree = BlockTree::build(&points);
        let mut found = BallPoints::default();
        tree.within([5.0, 5.0, 0.0], 1.0, &mut found);
        assert_eq!(sorted_ids(&found), vec![85, 104, 105, 106, 125]);
        assert!(found.coords[2].iter().all(|&z| z == 0.0));
    }
}
