//! How a whole cloud becomes training examples (drawn afresh every epoch) and how evaluation
//! runs the network over every point of a cloud.

use serde::{Deserialize, Serialize};

use super::segmentation_batch::SegmentationCloud;
use super::splits::sample_indices;
use crate::geometry::{CloudBatch, NeighborError, NeighborWindow, SupportIndex, spatial_order};
use crate::rng::SplitMix64;

/// The `sampling` section of an experiment. The default trains and evaluates on every point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplingSpec {
    /// What one training example is; drawn afresh from its cloud every epoch.
    #[serde(default)]
    pub train: ExampleSpec,
    /// Training examples drawn from every cloud per epoch.
    #[serde(default = "one")]
    pub examples_per_cloud: usize,
    /// How validation and `pccn-eval` run the network over a cloud.
    #[serde(default)]
    pub eval: EvalSpec,
}

fn one() -> usize {
    1
}

impl Default for SamplingSpec {
    fn default() -> Self {
        SamplingSpec { train: ExampleSpec::All, examples_per_cloud: 1, eval: EvalSpec::EveryPoint }
    }
}

impl SamplingSpec {
    /// True when the section is left at its default.
    pub fn is_default(&self) -> bool {
        *self == SamplingSpec::default()
    }

    /// A problem with the values, as `(field, message)`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if self.examples_per_cloud == 0 {
            return Some(("examples_per_cloud", "must be at least 1, got 0".into()));
        }
        let points = match self.train {
            ExampleSpec::All => None,
            ExampleSpec::Random { points } | ExampleSpec::Nearest { points } => Some(points),
            ExampleSpec::Column { size, points } => {
                if !(size.is_finite() && size > 0.0) {
                    return Some(("train", format!("Column size must be a positive distance, got {size}")));
                }
                Some(points)
            }
        };
        if points.is_some_and(|p| p < 16) {
            return Some(("train", format!("an example needs at least 16 points, got {}", points.unwrap_or(0))));
        }
        match self.eval {
            EvalSpec::EveryPoint => None,
            EvalSpec::Blocks { points } | EvalSpec::NearestSample { points } if points < 16 => {
                Some(("eval", format!("needs at least 16 points per block or sample, got {points}")))
            }
            _ => None,
        }
    }
}

/// One training example of a cloud. The points of a drawn example (all but `All`, which keeps
/// the cloud as it is) come in the Morton order of their positions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub enum ExampleSpec {
    /// Every point of the cloud.
    #[default]
    All,
    /// `points` points drawn uniformly from the whole cloud (every point when it has fewer):
    /// the cloud seen at a lower density.
    Random {
        /// Points per example.
        points: usize,
    },
    /// A vertical column of `size` x `size` metres in x-y around a random point of the cloud
    /// (PointNet's S3DIS blocks), `points` drawn from it (all of them when it holds fewer).
    Column {
        /// Side of the column, metres.
        size: f32,
        /// Points per example at most.
        points: usize,
    },
    /// The `points` points nearest to a random point of the cloud, at the cloud's own density
    /// (Pointcept's sphere crop).
    Nearest {
        /// Points per example.
        points: usize,
    },
}

/// How evaluation runs the network over a cloud. Every mode scores every original point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub enum EvalSpec {
    /// The whole cloud at once, at full resolution: memory grows with the largest cloud.
    #[default]
    EveryPoint,
    /// Overlapping blocks of the `points` points nearest to centres spread over the cloud, each
    /// run on its own; a point's class is the argmax of its summed class probabilities over the
    /// blocks that hold it. For clouds too large for the device, and for networks trained on
    /// `Nearest` examples whose global feature should see what it saw in training.
    /// `pccn-predict` runs a file in tiles instead (`predict::predict_in_tiles`): each point
    /// takes its class from the block around its own tile, and the file is never held whole.
    Blocks {
        /// Points per block.
        points: usize,
    },
    /// The network runs on `points` points drawn at random (a fixed seed); every other point
    /// takes the prediction of its nearest drawn point. Only for networks trained on `Random`
    /// examples, which saw the clouds at that density.
    NearestSample {
        /// Points drawn.
        points: usize,
    },
}

/// The training example `spec` draws from `cloud` with `seed` (a function of the training
/// seed, the epoch and the example, so a resumed run draws the same).
pub fn draw_example(cloud: &SegmentationCloud, spec: &ExampleSpec, seed: u64) -> SegmentationCloud {
    let n = cloud.len();
    match *spec {
        ExampleSpec::All => cloud.clone(),
        ExampleSpec::Random { points } => {
            let picked = sample_indices(n, points, seed);
            select_points(cloud, &in_spatial_order(&cloud.positions, picked))
        }
        ExampleSpec::Column { size, points } => {
            let mut rng = SplitMix64::new(seed);
            let centre = cloud.positions.chunks_exact(3).nth(rng.below(n.max(1))).map_or([0.0; 2], |p| [p[0], p[1]]);
            let half = size / 2.0;
            let inside: Vec<usize> = (0..n)
                .filter(|&i| {
                    let p = &cloud.positions[i * 3..i * 3 + 2];
                    (p[0] - centre[0]).abs() <= half && (p[1] - centre[1]).abs() <= half
                })
                .collect();
            let picked: Vec<usize> = sample_indices(inside.len(), points, rng.next_u64()).into_iter().map(|i| inside[i]).collect();
            select_points(cloud, &in_spatial_order(&cloud.positions, picked))
        }
        ExampleSpec::Nearest { points } => {
            let mut rng = SplitMix64::new(seed);
            let centre = rng.below(n.max(1));
            select_points(cloud, &in_spatial_order(&cloud.positions, nearest_points(&cloud.positions, centre, points)))
        }
    }
}

/// The rows `picked` of `positions` (`[n, 3]`) reordered by the Morton order of their points
/// ([`spatial_order`]), so that an example's neighbouring points are also neighbouring rows:
/// the fused convolution then reads a point's neighbour rows from a few cache lines instead of
/// from all over the example (the training step on a 16,384-point example, see BENCHMARKS.md).
/// The order of the points in an example changes nothing else: every layer is a function of
/// each point's neighbourhood, the losses and metrics sums over points.
pub(crate) fn in_spatial_order(positions: &[f32], picked: Vec<usize>) -> Vec<usize> {
    let coords: Vec<f32> = picked.iter().flat_map(|&i| positions[i * 3..i * 3 + 3].iter().copied()).collect();
    spatial_order(&coords, 3).into_iter().map(|row| picked[row as usize]).collect()
}

/// The rows `picked` of `cloud` (in that order), with the same feature layout.
pub fn select_points(cloud: &SegmentationCloud, picked: &[usize]) -> SegmentationCloud {
    let f = cloud.feature_dim;
    SegmentationCloud {
        name: cloud.name.clone(),
        positions: picked.iter().flat_map(|&i| cloud.positions[i * 3..i * 3 + 3].iter().copied()).collect(),
        features: picked.iter().flat_map(|&i| cloud.features[i * f..i * f + f].iter().copied()).collect(),
        feature_dim: f,
        xyz_feature_origin: cloud.xyz_feature_origin,
        labels: picked.iter().map(|&i| cloud.labels[i]).collect(),
    }
}

/// The `count` points of `positions` (`[n, 3]`) nearest to point `centre`, in index order
/// (ties broken by index, so the result is fixed by the input). One pass and a selection:
/// O(n), no tree.
pub fn nearest_points(positions: &[f32], centre: usize, count: usize) -> Vec<usize> {
    let n = positions.len() / 3;
    if count >= n {
        return (0..n).collect();
    }
    let c = &positions[centre * 3..centre * 3 + 3];
    let mut keyed: Vec<(f32, u32)> = positions
        .chunks_exact(3)
        .enumerate()
        .map(|(i, p)| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2), i as u32))
        .collect();
    keyed.select_nth_unstable_by(count - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut picked: Vec<usize> = keyed[..count].iter().map(|&(_, i)| i as usize).collect();
    picked.sort_unstable();
    picked
}

/// Overlapping blocks of `points` nearest points that together hold every point of
/// `positions` (`[n, 3]`). The cloud is split like a k-d tree (at the median of its longest
/// side) into cells of at most `points / 2` points; each cell's block is the `points` points
/// nearest to the cell's point closest to its centroid, so a block holds its cell and about as
/// much again around it, and neighbouring blocks overlap. A point left outside every block (a
/// long thin cell) gets a block of its own. The blocks are found with one k-d tree over the
/// cloud, so the work grows as `n log n`, not with blocks x points.
///
/// # Errors
/// A NaN or infinite coordinate (naming the point).
pub fn cover_with_blocks(positions: &[f32], points: usize) -> Result<Vec<Vec<usize>>, NeighborError> {
    let n = positions.len() / 3;
    if points >= n {
        return Ok(vec![(0..n).collect()]);
    }
    let mut cells = Vec::new();
    split_cells(positions, (0..n as u32).collect(), (points / 2).max(1), &mut cells);
    let centres: Vec<usize> = cells
        .iter()
        .map(|cell| {
            let mut centroid = [0.0f64; 3];
            for &i in cell {
                for a in 0..3 {
                    centroid[a] += positions[i as usize * 3 + a] as f64 / cell.len() as f64;
                }
            }
            let distance = |i: u32| (0..3).map(|a| (positions[i as usize * 3 + a] as f64 - centroid[a]).powi(2)).sum::<f64>();
            cell.iter().copied().min_by(|&a, &b| distance(a).total_cmp(&distance(b)).then(a.cmp(&b))).expect("cells are not empty") as usize
        })
        .collect();
    let tree = SupportIndex::build(&CloudBatch::single(positions.to_vec(), 3))?;
    // A few centres per query, so the neighbour table stays small.
    let blocks_around = |centres: &[usize]| -> Result<Vec<Vec<usize>>, NeighborError> {
        let coords = centres.iter().flat_map(|&c| positions[c * 3..c * 3 + 3].iter().copied()).collect();
        let found = tree.query(&CloudBatch::single(coords, 3), NeighborWindow::Knn { k: points })?;
        Ok((0..centres.len())
            .map(|q| {
                let (indices, valid) = found.row(q);
                let mut block: Vec<usize> = indices.iter().zip(valid).filter(|(_, v)| **v).map(|(&i, _)| i as usize).collect();
                block.sort_unstable();
                block
            })
            .collect())
    };
    let mut covered = vec![false; n];
    let mut blocks = Vec::with_capacity(centres.len());
    for chunk in centres.chunks(16) {
        for block in blocks_around(chunk)? {
            block.iter().for_each(|&i| covered[i] = true);
            blocks.push(block);
        }
    }
    for i in 0..n {
        if !covered[i] {
            let block = blocks_around(&[i])?.remove(0);
            block.iter().for_each(|&j| covered[j] = true);
            blocks.push(block);
        }
    }
    Ok(blocks)
}

/// Splits `indices` at the median of the longest side of their bounding box until every cell
/// holds at most `max` points.
fn split_cells(positions: &[f32], mut indices: Vec<u32>, max: usize, cells: &mut Vec<Vec<u32>>) {
    if indices.len() <= max {
        if !indices.is_empty() {
            cells.push(indices);
        }
        return;
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for &i in &indices {
        for a in 0..3 {
            let v = positions[i as usize * 3 + a];
            lo[a] = lo[a].min(v);
            hi[a] = hi[a].max(v);
        }
    }
    let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
    let mid = indices.len() / 2;
    let key = |i: &u32| (positions[*i as usize * 3 + axis], *i);
    indices.select_nth_unstable_by(mid, |a, b| key(a).0.total_cmp(&key(b).0).then(key(a).1.cmp(&key(b).1)));
    let upper = indices.split_off(mid);
    split_cells(positions, indices, max, cells);
    split_cells(positions, upper, max, cells);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_cloud(n: usize) -> SegmentationCloud {
        SegmentationCloud {
            name: "line".into(),
            positions: (0..n).flat_map(|i| [i as f32, (i % 7) as f32 * 0.1, 0.0]).collect(),
            features: (0..n).flat_map(|i| [i as f32, 1.0]).collect(),
            feature_dim: 2,
            xyz_feature_origin: None,
            labels: (0..n as u32).collect(),
        }
    }

    #[test]
    fn nearest_points_are_the_closest_ones_in_index_order() {
        let cloud = line_cloud(100);
        assert_eq!(nearest_points(&cloud.positions, 50, 5), vec![48, 49, 50, 51, 52]);
        assert_eq!(nearest_points(&cloud.positions, 0, 3), vec![0, 1, 2]);
        assert_eq!(nearest_points(&cloud.positions, 3, 500).len(), 100);
    }

    #[test]
    fn examples_are_fixed_by_the_seed_and_differ_between_seeds() {
        let cloud = line_cloud(1000);
        for spec in
            [ExampleSpec::Random { points: 100 }, ExampleSpec::Nearest { points: 100 }, ExampleSpec::Column { size: 50.0, points: 30 }]
        {
            let a = draw_example(&cloud, &spec, 7);
            assert_eq!(a, draw_example(&cloud, &spec, 7), "{spec:?}");
            assert_ne!(a.labels, draw_example(&cloud, &spec, 8).labels, "{spec:?}");
            // Rows stay together: the label is the point's index, as is its first feature.
            for (i, &l) in a.labels.iter().enumerate() {
                assert_eq!(a.features[i * 2], l as f32);
                assert_eq!(a.positions[i * 3], l as f32);
            }
        }
        assert_eq!(draw_example(&cloud, &ExampleSpec::Random { points: 100 }, 1).len(), 100);
        assert_eq!(draw_example(&cloud, &ExampleSpec::All, 1), cloud);
    }

    #[test]
    fn drawn_points_come_in_spatial_order() {
        // The line's points in a scrambled row order: an example must not keep it.
        let line = line_cloud(1000);
        let scrambled: Vec<usize> = (0..1000).map(|i| i * 367 % 1000).collect();
        let cloud = select_points(&line, &scrambled);
        for spec in
            [ExampleSpec::Random { points: 200 }, ExampleSpec::Nearest { points: 200 }, ExampleSpec::Column { size: 500.0, points: 200 }]
        {
            let example = draw_example(&cloud, &spec, 5);
            let order = spatial_order(&example.positions, 3);
            assert!(order.iter().enumerate().all(|(row, &old)| row == old as usize), "{spec:?}: rows not in Morton order");
            let mut labels = example.labels.clone();
            labels.sort_unstable();
            labels.dedup();
            assert_eq!(labels.len(), example.len(), "{spec:?}: a point drawn twice");
        }
    }

    #[test]
    fn a_column_holds_only_points_inside_it() {
        let cloud = line_cloud(1000);
        let example = draw_example(&cloud, &ExampleSpec::Column { size: 10.0, points: 1000 }, 3);
        let xs: Vec<f32> = example.positions.chunks_exact(3).map(|p| p[0]).collect();
        let (lo, hi) = xs.iter().fold((f32::MAX, f32::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(hi - lo <= 10.0 && xs.len() >= 10, "{lo}..{hi}, {} points", xs.len());
    }

    #[test]
    fn blocks_cover_every_point_with_overlap() {
        let cloud = line_cloud(5000);
        let blocks = cover_with_blocks(&cloud.positions, 400).unwrap();
        let mut seen = vec![0usize; 5000];
        for block in &blocks {
            assert_eq!(block.len(), 400);
            for &i in block {
                seen[i] += 1;
            }
        }
        assert!(seen.iter().all(|&s| s >= 1));
        let total: usize = seen.iter().sum();
        assert!(total >= 5000 * 3 / 2, "blocks overlap: {total} memberships for 5000 points");
        assert!(blocks.len() <= 4 * 5000 / 400, "{} blocks: at most about three memberships per point", blocks.len());
        assert_eq!(cover_with_blocks(&cloud.positions, 9000).unwrap(), vec![(0..5000).collect::<Vec<_>>()]);
    }
}
