//! A cloud's output points in tiles of nearby points (Morton order), each with the support rows
//! its neighbours read: a layer run tile by tile never holds its `[n, o]` output, nor the
//! projection `[n, o]` of every support point, only a tile's.

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::neighbor_tensors::NeighborTensors;
use crate::geometry::spatial_order;

/// One tile: output rows of the cloud, the support rows their neighbours use, and the neighbour
/// table in the tile's own numbering.
pub struct PointTile {
    /// The tile's output rows (rows of the cloud), `[m]`.
    pub rows: Tensor<1, Int>,
    /// The same rows on the host.
    pub row_indices: Vec<u32>,
    /// Every support row any of them reads, ascending, `[s]`.
    pub support: Tensor<1, Int>,
    /// The tile's neighbours as rows of `support`, `[m, k]`.
    pub neighbors: NeighborTensors,
}

/// The tiles of a cloud, visited in Morton order of its points.
pub struct PointTiles<'a> {
    order: Vec<u32>,
    tile_points: usize,
    neighbors: &'a NeighborTensors,
}

impl<'a> PointTiles<'a> {
    /// Tiles of at most `tile_points` output points of the cloud at `positions` (`[n, 3]` on the
    /// host) whose neighbours are `neighbors` (`[n, k]`, rows of the same cloud).
    pub fn new(positions: &[f32], neighbors: &'a NeighborTensors, tile_points: usize) -> Self {
        PointTiles { order: spatial_order(positions, 3), tile_points: tile_points.max(1), neighbors }
    }

    /// The number of tiles.
    pub fn len(&self) -> usize {
        self.order.len().div_ceil(self.tile_points)
    }

    /// True for a cloud without points.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Tile `t` of [`PointTiles::len`], its tensors on `device`.
    pub fn tile(&self, t: usize, device: &Device) -> PointTile {
        let start = t * self.tile_points;
        let row_indices = self.order[start..(start + self.tile_points).min(self.order.len())].to_vec();
        let m = row_indices.len();
        let k = self.neighbors.dims()[1];
        let rows = int_tensor(&row_indices, device);
        let global: Vec<i32> = self
            .neighbors
            .indices
            .clone()
            .select(0, rows.clone())
            .into_data()
            .convert::<i32>()
            .try_into_vec::<i32>()
            .expect("neighbour indices read as i32");
        let mut support: Vec<u32> = global.iter().map(|&i| i as u32).collect();
        support.sort_unstable();
        support.dedup();
        let local: Vec<i32> =
            global.iter().map(|&i| support.binary_search(&(i as u32)).expect("every index is in the support") as i32).collect();
        let neighbors = NeighborTensors {
            indices: Tensor::<2, Int>::from_data(TensorData::new(local, [m, k]), device),
            mask: self.neighbors.mask.clone().map(|mask| mask.select(0, rows.clone())),
            inverse_count: self.neighbors.inverse_count.clone().select(0, rows.clone()),
        };
        PointTile { rows, row_indices, support: int_tensor(&support, device), neighbors }
    }
}

fn int_tensor(values: &[u32], device: &Device) -> Tensor<1, Int> {
    let values: Vec<i32> = values.iter().map(|&v| v as i32).collect();
    let n = values.len();
    Tensor::<1, Int>::from_data(TensorData::new(values, [n]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{CloudBatch, NeighborWindow, search_neighbors};

    #[test]
    fn tiles_cover_every_point_once_and_keep_each_neighbour() {
        let device = Device::flex();
        let positions: Vec<f32> = (0..300).flat_map(|i| [(i % 17) as f32, (i / 17) as f32 * 0.5, (i % 5) as f32 * 0.1]).collect();
        let found = search_neighbors(
            &CloudBatch::single(positions.clone(), 3),
            &CloudBatch::single(positions.clone(), 3),
            NeighborWindow::Knn { k: 6 },
        )
        .unwrap();
        let global = found.indices.clone();
        let neighbors = NeighborTensors::new(&found, &device);
        let tiles = PointTiles::new(&positions, &neighbors, 64);
        assert_eq!(tiles.len(), 5);
        let mut seen = vec![0; 300];
        for t in 0..tiles.len() {
            let tile = tiles.tile(t, &device);
            let support: Vec<i64> = tile.support.into_data().convert::<i64>().try_into_vec().unwrap();
            let local: Vec<i64> = tile.neighbors.indices.into_data().convert::<i64>().try_into_vec().unwrap();
            assert!(support.len() < 300, "a tile reads only the rows near it");
            for (r, &row) in tile.row_indices.iter().enumerate() {
                seen[row as usize] += 1;
                for slot in 0..6 {
                    let through_tile = support[local[r * 6 + slot] as usize];
                    assert_eq!(through_tile, global[row as usize * 6 + slot] as i64, "row {row} slot {slot}");
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "every point in exactly one tile");
    }
}
