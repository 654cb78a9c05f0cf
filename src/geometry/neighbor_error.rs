//! What neighbour search refuses, and why.

/// Which point set of a search a problem was found in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointRole {
    /// The support points `x_j` (the points that carry features).
    Support,
    /// The query points `y_i` (where outputs are computed).
    Query,
}

impl std::fmt::Display for PointRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PointRole::Support => "support",
            PointRole::Query => "query",
        })
    }
}

/// Invalid input to neighbour search.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NeighborError {
    /// A cloud with no points: there is nothing to search (support) or nothing to compute (query).
    #[error("{role} cloud {cloud} of the batch is empty")]
    EmptyCloud {
        /// Support or query.
        role: PointRole,
        /// The cloud's place in the batch.
        cloud: usize,
    },

    /// A NaN or infinite coordinate.
    #[error("{role} point {point} (cloud {cloud}, point {local} within it) has a non-finite coordinate {value} on axis {axis}")]
    NonFinite {
        /// Support or query.
        role: PointRole,
        /// The cloud's place in the batch.
        cloud: usize,
        /// The point's index in the whole batch.
        point: usize,
        /// The point's index within its cloud.
        local: usize,
        /// The coordinate (0 for x).
        axis: usize,
        /// The value found there.
        value: f32,
    },

    /// Support and query batches hold different numbers of clouds.
    #[error("the support batch has {support} clouds but the query batch has {query}")]
    CloudCountMismatch {
        /// Clouds in the support batch.
        support: usize,
        /// Clouds in the query batch.
        query: usize,
    },

    /// Support and query points live in spaces of different dimension.
    #[error("support points have {support} coordinates but query points have {query}")]
    DimensionMismatch {
        /// Coordinates per support point.
        support: usize,
        /// Coordinates per query point.
        query: usize,
    },

    /// A coordinate buffer whose length is not a whole number of points, or offsets that do not
    /// cover it.
    #[error("{role} batch: {message}")]
    BadLayout {
        /// Support or query.
        role: PointRole,
        /// What does not fit.
        message: String,
    },

    /// k = 0, a radius that is not a positive finite number, or a cap of 0.
    #[error("invalid neighbour window: {0}")]
    InvalidWindow(String),

    /// More support points in one cloud than the u32 neighbour indices can address.
    #[error("the support batch holds {0} points; at most u32::MAX are supported")]
    TooManyPoints(usize),
}
