//! Tiles of a large cloud in the x-y plane, found from point counts alone: a grid of small
//! cells over the cloud's footprint, cut into strips and the strips into pieces of at most half
//! a block each (as few as can be, so they are close to half a block), and around each tile the
//! block the network runs on: the tile grown ring by ring until it holds a block's points. Each point belongs to one tile and takes
//! its class from its tile's block; the rest of the block is the tile's surroundings.

/// Cells of the grid, at most (16 MB of counts and as much of prefix sums and tile numbers).
const MAX_CELLS: usize = 1 << 22;

/// Cells per block on average: small enough that a tile's outline follows the points.
const CELLS_PER_BLOCK: usize = 256;

/// A rectangle of cells, `x0..x1` by `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellRect {
    /// First column.
    pub x0: usize,
    /// One past the last column.
    pub x1: usize,
    /// First row.
    pub y0: usize,
    /// One past the last row.
    pub y1: usize,
}

impl CellRect {
    /// True when cell `(x, y)` lies inside.
    pub fn contains(&self, x: usize, y: usize) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }
}

/// The grid over a cloud's footprint and its point counts.
pub struct TileGrid {
    min: [f32; 2],
    side: f32,
    /// Columns and rows.
    pub cells: [usize; 2],
    /// Points per cell, row-major (`y * columns + x`), then replaced by prefix sums.
    sums: Vec<u64>,
}

impl TileGrid {
    /// A grid over `min..max` (x and y) for `points` points in blocks of `block_points`.
    pub fn new(min: [f32; 2], max: [f32; 2], points: usize, block_points: usize) -> TileGrid {
        let extent = [(max[0] - min[0]).max(1e-3), (max[1] - min[1]).max(1e-3)];
        let wanted = (points.saturating_mul(CELLS_PER_BLOCK) / block_points.max(1)).clamp(1, MAX_CELLS);
        let mut side = ((extent[0] as f64 * extent[1] as f64) / wanted as f64).sqrt() as f32;
        let columns = |side: f32| [(extent[0] / side).ceil().max(1.0) as usize, (extent[1] / side).ceil().max(1.0) as usize];
        // A long thin footprint: cells no wider than the narrow side allows, within the limit.
        while columns(side)[0] * columns(side)[1] > MAX_CELLS {
            side *= 1.25;
        }
        let cells = columns(side);
        TileGrid { min, side, cells, sums: vec![0; (cells[0] + 1) * (cells[1] + 1)] }
    }

    /// The cell of a point.
    pub fn cell_of(&self, x: f32, y: f32) -> (usize, usize) {
        let at = |v: f32, min: f32, count: usize| (((v - min) / self.side).floor().max(0.0) as usize).min(count - 1);
        (at(x, self.min[0], self.cells[0]), at(y, self.min[1], self.cells[1]))
    }

    /// Cell `(x, y)` as one number, `y * columns + x`.
    pub fn cell_index(&self, (x, y): (usize, usize)) -> usize {
        y * self.cells[0] + x
    }

    /// Counts one point in its cell (before [`TileGrid::finish_counts`]).
    pub fn count(&mut self, cell: (usize, usize)) {
        // Counts sit at (x + 1, y + 1) of the (columns + 1) x (rows + 1) table of sums.
        let w = self.cells[0] + 1;
        self.sums[(cell.1 + 1) * w + cell.0 + 1] += 1;
    }

    /// Turns the counts into prefix sums, so any rectangle's count is four lookups.
    pub fn finish_counts(&mut self) {
        let w = self.cells[0] + 1;
        for y in 1..=self.cells[1] {
            for x in 1..=self.cells[0] {
                self.sums[y * w + x] += self.sums[y * w + x - 1] + self.sums[(y - 1) * w + x] - self.sums[(y - 1) * w + x - 1];
            }
        }
    }

    /// Points inside `r` (after [`TileGrid::finish_counts`]).
    pub fn points_in(&self, r: CellRect) -> u64 {
        let w = self.cells[0] + 1;
        self.sums[r.y1 * w + r.x1] + self.sums[r.y0 * w + r.x0] - self.sums[r.y0 * w + r.x1] - self.sums[r.y1 * w + r.x0]
    }

    /// The whole grid.
    pub fn all(&self) -> CellRect {
        CellRect { x0: 0, x1: self.cells[0], y0: 0, y1: self.cells[1] }
    }

    /// The tiles: strips across x of equal point counts, each cut along y into pieces of
    /// equal counts, as few as hold at most `max_points` each (a piece can exceed it by less
    /// than a row of its cells: cuts fall between cells). None is empty; strips left to right,
    /// pieces in each from low y to high.
    pub fn tiles(&self, max_points: usize) -> Vec<CellRect> {
        let all = self.all();
        let total = self.points_in(all);
        if total == 0 {
            return vec![];
        }
        let wanted = total.div_ceil(max_points.max(1) as u64).max(1);
        let strips = ((wanted as f64 * self.cells[0] as f64 / self.cells[1] as f64).sqrt().round() as u64).clamp(1, self.cells[0] as u64);
        let mut tiles = Vec::new();
        for strip in self.cuts(all, strips, true) {
            let pieces = self.points_in(strip).div_ceil(max_points.max(1) as u64).clamp(1, (strip.y1 - strip.y0) as u64);
            tiles.extend(self.cuts(strip, pieces, false));
        }
        tiles
    }

    /// `r` cut into up to `parts` rectangles of about equal point counts, across x (`along_x`)
    /// or y, the empty ones left out.
    fn cuts(&self, r: CellRect, parts: u64, along_x: bool) -> Vec<CellRect> {
        let total = self.points_in(r);
        let (start, end) = if along_x { (r.x0, r.x1) } else { (r.y0, r.y1) };
        let part = |a: usize, b: usize| if along_x { CellRect { x0: a, x1: b, ..r } } else { CellRect { y0: a, y1: b, ..r } };
        let mut bounds = vec![start];
        for j in 1..parts {
            // The first cut at or past j / parts of the points, after the last one.
            let goal = total * j / parts;
            let (mut lo, mut hi) = (*bounds.last().unwrap() + 1, end);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if self.points_in(part(start, mid)) >= goal { hi = mid } else { lo = mid + 1 }
            }
            if lo < end {
                bounds.push(lo);
            }
        }
        bounds.push(end);
        bounds.windows(2).map(|w| part(w[0], w[1])).filter(|p| self.points_in(*p) > 0).collect()
    }

    /// The block around `tile`: the tile grown by whole rings of cells, the fewest that bring
    /// it to `block_points` points (or the whole grid).
    pub fn block_around(&self, tile: CellRect, block_points: usize) -> CellRect {
        let grown = |ring: usize| CellRect {
            x0: tile.x0.saturating_sub(ring),
            x1: (tile.x1 + ring).min(self.cells[0]),
            y0: tile.y0.saturating_sub(ring),
            y1: (tile.y1 + ring).min(self.cells[1]),
        };
        let (mut lo, mut hi) = (0, self.cells[0].max(self.cells[1]));
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.points_in(grown(mid)) >= block_points as u64 { hi = mid } else { lo = mid + 1 }
        }
        grown(lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_of(points: &[[f32; 2]], block: usize) -> TileGrid {
        let mut grid = TileGrid::new([0.0, 0.0], [100.0, 50.0], points.len(), block);
        for p in points {
            grid.count(grid.cell_of(p[0], p[1]));
        }
        grid.finish_counts();
        grid
    }

    fn cloud() -> Vec<[f32; 2]> {
        // Denser in one corner, as real scans are.
        (0..20_000).map(|i| [(i % 200) as f32 * 0.5, 50.0 * ((i / 200) as f32 / 100.0).powf(1.5)]).collect()
    }

    #[test]
    fn tiles_hold_every_point_once_and_at_most_half_a_block() {
        let points = cloud();
        let grid = grid_of(&points, 2_000);
        let tiles = grid.tiles(1_000);
        assert!((20..=26).contains(&tiles.len()), "{} tiles: close to half a block each", tiles.len());
        assert_eq!(tiles.iter().map(|t| grid.points_in(*t)).sum::<u64>(), 20_000);
        for t in &tiles {
            // A cut falls between rows of cells: a piece may pass the limit by less than a row.
            let row = grid.points_in(CellRect { y1: t.y0 + 1, ..*t });
            assert!(grid.points_in(*t) <= 1_000 + row, "{t:?}");
        }
        for p in &points {
            let (x, y) = grid.cell_of(p[0], p[1]);
            assert_eq!(tiles.iter().filter(|t| t.contains(x, y)).count(), 1, "point {p:?}");
        }
    }

    #[test]
    fn a_block_is_the_tile_and_its_surroundings_up_to_a_block_of_points() {
        let grid = grid_of(&cloud(), 2_000);
        for tile in grid.tiles(1_000) {
            let block = grid.block_around(tile, 2_000);
            assert!(block.x0 <= tile.x0 && block.x1 >= tile.x1 && block.y0 <= tile.y0 && block.y1 >= tile.y1);
            assert!(grid.points_in(block) >= 2_000, "{block:?}");
            assert!(grid.points_in(block) <= 6_000, "a block is not much more than a block of points: {block:?}");
        }
    }

    #[test]
    fn points_at_the_edges_fall_in_the_grid() {
        let grid = TileGrid::new([0.0, 0.0], [10.0, 10.0], 1_000, 100);
        let last = (grid.cells[0] - 1, grid.cells[1] - 1);
        assert_eq!(grid.cell_of(10.0, 10.0), last);
        assert_eq!(grid.cell_of(-1.0, 0.0), (0, 0));
    }
}
