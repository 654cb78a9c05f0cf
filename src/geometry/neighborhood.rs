//! Neighbour lists and the window that defines them.

use serde::{Deserialize, Serialize};

use super::neighbor_error::NeighborError;

/// How the support domain `S(y_i)` of an output point is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum NeighborWindow {
    /// The `k` nearest support points.
    Knn {
        /// Neighbours per point (the point itself among them when it is a support point).
        k: usize,
    },
    /// Support points within `radius` (inclusive), the nearest `max_neighbors` of them.
    Radius {
        /// The ball's radius, in the positions' unit.
        radius: f32,
        /// The most neighbours kept per point (the nearest).
        max_neighbors: usize,
    },
}

impl NeighborWindow {
    /// Slots per query point: `k` or `max_neighbors`.
    pub fn slots(&self) -> usize {
        match *self {
            NeighborWindow::Knn { k } => k,
            NeighborWindow::Radius { max_neighbors, .. } => max_neighbors,
        }
    }

    /// The squared radius, or `None` for KNN.
    pub(crate) fn squared_radius(&self) -> Option<f32> {
        match *self {
            NeighborWindow::Knn { .. } => None,
            NeighborWindow::Radius { radius, .. } => Some(radius * radius),
        }
    }

    /// Rejects k = 0, a cap of 0 and a radius that is not a positive finite number.
    pub fn validate(&self) -> Result<(), NeighborError> {
        match *self {
            NeighborWindow::Knn { k: 0 } => Err(NeighborError::InvalidWindow("k must be at least 1".into())),
            NeighborWindow::Radius { max_neighbors: 0, .. } => Err(NeighborError::InvalidWindow("max_neighbors must be at least 1".into())),
            NeighborWindow::Radius { radius, .. } if !(radius.is_finite() && radius > 0.0) => {
                Err(NeighborError::InvalidWindow(format!("radius must be a positive finite number, got {radius}")))
            }
            NeighborWindow::Knn { .. } | NeighborWindow::Radius { .. } => Ok(()),
        }
    }
}

/// The neighbours of `queries` output points: `k` slots each, nearest first, ties broken by the
/// lower support index.
///
/// Slots beyond the neighbours found (a radius window with fewer points in range, or a cloud
/// with fewer than `k` support points) are marked invalid; their index repeats the query's
/// first neighbour (or the first point of its cloud when there is none), so that gathering
/// through it always reads a real point of the same cloud.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Neighborhood {
    /// Global support indices, row-major `[queries, k]`.
    pub indices: Vec<u32>,
    /// Which slots hold a real neighbour, `[queries, k]`.
    pub valid: Vec<bool>,
    /// Number of query points `m`.
    pub queries: usize,
    /// Slots per query point.
    pub k: usize,
}

impl Neighborhood {
    /// An all-invalid neighbourhood to be filled row by row.
    pub(crate) fn empty(queries: usize, k: usize) -> Self {
        Neighborhood { indices: vec![0; queries * k], valid: vec![false; queries * k], queries, k }
    }

    /// The indices and validity of query `i`'s slots.
    pub fn row(&self, i: usize) -> (&[u32], &[bool]) {
        let span = i * self.k..(i + 1) * self.k;
        (&self.indices[span.clone()], &self.valid[span])
    }

    /// How many real neighbours query `i` has.
    pub fn valid_count(&self, i: usize) -> usize {
        self.row(i).1.iter().filter(|v| **v).count()
    }

    /// Total neighbour entries `m * k`.
    pub fn entries(&self) -> usize {
        self.queries * self.k
    }
}

/// Squared Euclidean distance, summed axis by axis in order (the one definition used by the
/// tree search and the brute-force reference, so the two agree to the bit).
#[inline]
pub(crate) fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Writes the nearest `indices.len()` candidates, ordered by `(distance, index)`, into one row;
/// marks the rest invalid and points them at the first neighbour (or `fallback`).
pub(crate) fn fill_row(candidates: &mut [(f32, u32)], fallback: u32, indices: &mut [u32], valid: &mut [bool]) {
    candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let found = candidates.len().min(indices.len());
    for (slot, (_, index)) in candidates[..found].iter().enumerate() {
        indices[slot] = *index;
        valid[slot] = true;
    }
    let pad = if found > 0 { candidates[0].1 } else { fallback };
    for slot in found..indices.len() {
        indices[slot] = pad;
        valid[slot] = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_go_to_the_lower_index_and_missing_slots_are_masked() {
        let mut candidates = vec![(1.0, 7), (0.5, 3), (1.0, 2)];
        let mut indices = [0; 4];
        let mut valid = [true; 4];
        fill_row(&mut candidates, 99, &mut indices, &mut valid);
        assert_eq!(indices, [3, 2, 7, 3]);
        assert_eq!(valid, [true, true, true, false]);
    }

    #[test]
    fn windows_are_checked() {
        assert!(NeighborWindow::Knn { k: 0 }.validate().is_err());
        assert!(NeighborWindow::Radius { radius: -1.0, max_neighbors: 4 }.validate().is_err());
        assert!(NeighborWindow::Radius { radius: f32::NAN, max_neighbors: 4 }.validate().is_err());
        assert!(NeighborWindow::Radius { radius: 1.0, max_neighbors: 0 }.validate().is_err());
        assert!(NeighborWindow::Radius { radius: 1.0, max_neighbors: 4 }.validate().is_ok());
    }
}
