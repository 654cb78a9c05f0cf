//! Two frames of points and the motion of every point of the first.

/// One pair of frames with the flow of every point of the first.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowPair {
    /// The pair's folder name.
    pub name: String,
    /// Frame 1, `[n, 3]`.
    pub source: Vec<f32>,
    /// Frame 2, `[m, 3]`: for HPLFlowNet's pairs point `i` is where point `i` of frame 1 went
    /// (`m = n`); for lidar sweeps an independent scan.
    pub target: Vec<f32>,
    /// Where every point of frame 1 moves, `[n, 3]` (`target - source` for HPLFlowNet's pairs).
    pub flow: Vec<f32>,
}

impl FlowPair {
    /// Number of first-frame points.
    pub fn len(&self) -> usize {
        self.source.len() / 3
    }

    /// True when no point survived the depth cut.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }
}
