//! Scene-flow pairs as an experiment's training and test sets: each frame subsampled on its own
//! (or kept whole where the test split scores every point), the whole frames the occupancy
//! grids are built from, and the neighbourhoods the flow network convolves over.

use super::flow_pair::FlowPair;
use super::flow_source::{FlowEntry, SensorFrame};
use super::sampling::in_spatial_order;
use super::splits::{Split, sample_indices};
use crate::error::{PccnError, Result};
use crate::geometry::{CloudBatch, NeighborWindow, Neighborhood, search_neighbors};

/// One pair as the network sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowSample {
    /// The pair's folder name.
    pub name: String,
    /// First-frame points `[n, 3]`.
    pub source: Vec<f32>,
    /// Second-frame points `[m, 3]`, drawn independently of the first frame's.
    pub target: Vec<f32>,
    /// True flow of every first-frame point `[n, 3]`.
    pub flow: Vec<f32>,
    /// Neighbours of every first-frame point among the first frame.
    pub source_neighbors: Neighborhood,
    /// Neighbours of every first-frame point among the second frame.
    pub cross_neighbors: Neighborhood,
    /// Every point of both frames (`[n0, 3]`, `[m0, 3]`, not only those drawn): the voxel
    /// networks' occupancy grids are built from them.
    pub full_frames: [Vec<f32>; 2],
}

impl FlowSample {
    /// First-frame points.
    pub fn len(&self) -> usize {
        self.source.len() / 3
    }

    /// True when the first frame has no point.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }
}

/// The pairs of a flow experiment, listed (not read): each is read, subsampled and searched
/// when a batch or an evaluation asks for it, always to the same sample.
#[derive(Clone, Debug)]
pub struct FlowSplits {
    /// Training pairs.
    pub train: Vec<FlowEntry>,
    /// Held-out pairs.
    pub test: Vec<FlowEntry>,
    /// Points drawn from each training frame.
    pub points_per_frame: usize,
    /// Points drawn from each test frame; `None`: every point is scored.
    pub test_points: Option<usize>,
    /// The neighbourhoods searched.
    pub window: NeighborWindow,
    /// Seed of the samples.
    pub seed: u64,
    /// The frame the points are in.
    pub frame: SensorFrame,
}

impl FlowSplits {
    /// The pairs of `split` (validation has none).
    pub fn get(&self, split: Split) -> &[FlowEntry] {
        match split {
            Split::Train => &self.train,
            Split::Val => &[],
            Split::Test => &self.test,
        }
    }

    /// Pair `i` of `split` read, subsampled (the same points every time) and its neighbourhoods
    /// found.
    pub fn sample(&self, split: Split, i: usize) -> Result<FlowSample> {
        let (salt, points) = match split {
            Split::Train => (1, Some(self.points_per_frame)),
            Split::Val | Split::Test => (2, self.test_points),
        };
        let pair = self.get(split)[i].read()?;
        flow_sample(&pair, points, self.window, self.seed ^ salt ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
    }
}

fn gather(points: &[f32], picked: &[usize]) -> Vec<f32> {
    picked.iter().flat_map(|&i| points[i * 3..i * 3 + 3].to_vec()).collect()
}

/// A pair with `points` points drawn from each frame (independently, each draw in the Morton
/// order of its points, as segmentation examples; `None`: every point, in that order), its
/// neighbourhoods found, its whole frames kept for the occupancy grid.
pub fn flow_sample(pair: &FlowPair, points: Option<usize>, window: NeighborWindow, seed: u64) -> Result<FlowSample> {
    let m = pair.target.len() / 3;
    let draw = |n: usize, seed: u64| sample_indices(n, points.unwrap_or(n), seed);
    let from_source = in_spatial_order(&pair.source, draw(pair.len(), seed));
    let from_target = in_spatial_order(&pair.target, draw(m, seed ^ 0x5851_F42D_4C95_7F2D));
    let source = gather(&pair.source, &from_source);
    let target = gather(&pair.target, &from_target);
    let flow = gather(&pair.flow, &from_source);
    let own = CloudBatch::single(source.clone(), 3);
    let other = CloudBatch::single(target.clone(), 3);
    let named = |e: crate::geometry::NeighborError| PccnError::format(&pair.name, e.to_string());
    let source_neighbors = search_neighbors(&own, &own, window).map_err(named)?;
    let cross_neighbors = search_neighbors(&other, &own, window).map_err(named)?;
    let full_frames = [pair.source.clone(), pair.target.clone()];
    Ok(FlowSample { name: pair.name.clone(), source, target, flow, source_neighbors, cross_neighbors, full_frames })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::spatial_order;

    #[test]
    fn drawn_frames_come_in_spatial_order_with_their_flow() {
        // Points on a scrambled grid; each point's flow is its own index, so a row that left its
        // flow behind would show.
        let n = 900;
        let source: Vec<f32> = (0..n).flat_map(|i| [(i * 37 % n) as f32 % 30.0, (i * 37 % n / 30) as f32, 0.5]).collect();
        let target: Vec<f32> = source.iter().map(|x| x + 0.25).collect();
        let flow: Vec<f32> = (0..n).flat_map(|i| [i as f32, 0.0, 0.0]).collect();
        let pair = FlowPair { name: "grid".into(), source: source.clone(), target, flow };
        let sample = flow_sample(&pair, Some(300), NeighborWindow::Knn { k: 4 }, 3).unwrap();
        for (frame, points) in [("source", &sample.source), ("target", &sample.target)] {
            let order = spatial_order(points, 3);
            assert!(order.iter().enumerate().all(|(row, &old)| row == old as usize), "{frame} not in Morton order");
        }
        for (p, f) in sample.source.chunks_exact(3).zip(sample.flow.chunks_exact(3)) {
            let i = f[0] as usize;
            assert_eq!(p, &source[i * 3..i * 3 + 3], "the flow of point {i} went to another point");
        }
    }

    #[test]
    fn an_unsampled_pair_keeps_every_point_and_every_sample_its_whole_frames() {
        let n = 500;
        let source: Vec<f32> = (0..n).flat_map(|i| [(i * 37 % n) as f32 % 25.0, (i * 37 % n / 25) as f32, 0.5]).collect();
        let target: Vec<f32> = source.iter().map(|x| x + 0.25).collect();
        let flow = vec![0.25; source.len()];
        let pair = FlowPair { name: "grid".into(), source: source.clone(), target: target.clone(), flow };
        let every = flow_sample(&pair, None, NeighborWindow::Knn { k: 4 }, 3).unwrap();
        assert_eq!(every.len(), n, "every first-frame point is scored");
        assert_eq!(every.target.len(), target.len());
        let drawn = flow_sample(&pair, Some(100), NeighborWindow::Knn { k: 4 }, 3).unwrap();
        assert_eq!(drawn.len(), 100);
        for sample in [&every, &drawn] {
            assert_eq!(sample.full_frames, [source.clone(), target.clone()], "the grid sees the whole frames");
        }
    }
}
