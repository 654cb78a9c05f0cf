//! Cutting a room in two across a horizontal axis: a training side and a held-out side, for
//! samples with a single test room.

use serde::{Deserialize, Serialize};

use super::room_file::S3disRoom;

/// Where a room is cut into a training part and a held-out part.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomCut {
    /// The axis cut across (`X` or `Y`).
    pub axis: HorizontalAxis,
    /// The fraction of the room's extent along the axis, from its low end, that trains.
    pub train_fraction: f32,
}

/// A horizontal axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum HorizontalAxis {
    /// x
    X,
    /// y
    Y,
}

/// A room cut across `cut.axis` at `min + train_fraction * extent`: the points below (the
/// training side) or the rest.
pub(crate) fn cut_room(room: S3disRoom, cut: &RoomCut, low_side: bool) -> S3disRoom {
    let axis = match cut.axis {
        HorizontalAxis::X => 0,
        HorizontalAxis::Y => 1,
    };
    let coordinate = |i: usize| room.positions[i * 3 + axis];
    let n = room.labels.len();
    let (lo, hi) = (0..n).fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), i| (lo.min(coordinate(i)), hi.max(coordinate(i))));
    let at = lo + cut.train_fraction * (hi - lo);
    let picked: Vec<usize> = (0..n).filter(|&i| (coordinate(i) < at) == low_side).collect();
    S3disRoom {
        name: format!("{}_{}", room.name, if low_side { "train" } else { "test" }),
        positions: picked.iter().flat_map(|&i| room.positions[i * 3..i * 3 + 3].to_vec()).collect(),
        colours: picked.iter().flat_map(|&i| room.colours[i * 3..i * 3 + 3].to_vec()).collect(),
        labels: picked.iter().map(|&i| room.labels[i]).collect(),
        skipped: vec![],
    }
}
