//! What every neighbour search checks before it starts.

use super::cloud_batch::CloudBatch;
use super::neighbor_error::{NeighborError, PointRole};
use super::neighborhood::NeighborWindow;

/// Checks both batches and the window before any search.
pub(crate) fn check_inputs(support: &CloudBatch, queries: &CloudBatch, window: NeighborWindow) -> Result<(), NeighborError> {
    window.validate()?;
    support.validate(PointRole::Support)?;
    queries.validate(PointRole::Query)?;
    if support.dim != queries.dim {
        return Err(NeighborError::DimensionMismatch { support: support.dim, query: queries.dim });
    }
    if support.clouds() != queries.clouds() {
        return Err(NeighborError::CloudCountMismatch { support: support.clouds(), query: queries.clouds() });
    }
    Ok(())
}
