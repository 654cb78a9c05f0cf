//! A regular voxel grid over a box: occupancy volumes for the 3D-FCN, and the trilinear weights
//! that carry a coarser feature volume back to the points.

use serde::{Deserialize, Serialize};

/// An axis-aligned box cut into cubic voxels.
///
/// The paper's driving grid is 0.2 m voxels over 160 m x 80 m x 6.4 m: 800 x 400 x 32.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoxelGrid {
    /// The box's lower corner, metres.
    pub min: [f32; 3],
    /// The box's upper corner, metres.
    pub max: [f32; 3],
    /// Edge of a voxel, metres.
    pub voxel: f32,
}

impl VoxelGrid {
    /// The paper's driving grid: x in [-80, 80], y in [-40, 40], z in [-3.2, 3.2], 0.2 m voxels.
    pub fn paper_driving() -> Self {
        VoxelGrid { min: [-80.0, -40.0, -3.2], max: [80.0, 40.0, 3.2], voxel: 0.2 }
    }

    /// Voxels along x, y and z.
    pub fn dims(&self) -> [usize; 3] {
        std::array::from_fn(|a| (((self.max[a] - self.min[a]) / self.voxel).round() as usize).max(1))
    }

    /// Voxels in the grid.
    pub fn voxel_count(&self) -> usize {
        self.dims().iter().product()
    }

    /// What is wrong with the grid, if anything (for configuration checks).
    pub fn problem(&self) -> Option<String> {
        if !(self.voxel.is_finite() && self.voxel > 0.0) {
            return Some(format!("voxel must be a positive size in metres, got {}", self.voxel));
        }
        if (0..3).any(|a| !(self.min[a].is_finite() && self.max[a].is_finite() && self.max[a] > self.min[a])) {
            return Some(format!("max must exceed min on every axis, got min {:?} max {:?}", self.min, self.max));
        }
        None
    }

    /// A point's continuous coordinate in voxel units (voxel `i` spans `[i, i + 1)`).
    fn grid_coordinate(&self, p: &[f32]) -> [f32; 3] {
        std::array::from_fn(|a| (p[a] - self.min[a]) / self.voxel)
    }

    /// Occupancy of one cloud (`[n, 3]`): 1 in every voxel that holds a point, 0 elsewhere, laid
    /// out `[X, Y, Z]` row-major. Points outside the box (or not finite) are left out.
    pub fn occupancy(&self, positions: &[f32]) -> Vec<f32> {
        let [nx, ny, nz] = self.dims();
        let mut volume = vec![0.0f32; nx * ny * nz];
        for p in positions.chunks_exact(3) {
            let c = self.grid_coordinate(p);
            if c.iter().any(|v| !v.is_finite() || *v < 0.0) {
                continue;
            }
            let [i, j, k] = [c[0] as usize, c[1] as usize, c[2] as usize];
            if i < nx && j < ny && k < nz {
                volume[(i * ny + j) * nz + k] = 1.0;
            }
        }
        volume
    }

    /// Whether a point (`[3]`) falls in a voxel of the grid (what [`VoxelGrid::occupancy`]
    /// marks); a point outside reads the nearest border cell ([`VoxelGrid::trilinear_corners`]).
    pub fn contains(&self, point: &[f32]) -> bool {
        let dims = self.dims();
        let c = self.grid_coordinate(point);
        (0..3).all(|a| c[a].is_finite() && c[a] >= 0.0 && (c[a] as usize) < dims[a])
    }

    /// For every point (`[n, 3]`) of cloud `cloud` in a batch, the 8 corners and weights of the
    /// trilinear interpolation of a feature volume computed at `stride` voxels per cell (dims
    /// `ceil(dims / stride)`), flattened over `[clouds, X', Y', Z']`. Sampling the coarse volume
    /// at a point equals upsampling it trilinearly to every voxel and reading the point's value
    /// there (align-corners-false convention), without building the dense volume. Points outside
    /// the grid take the nearest border cell.
    ///
    /// Returns `([n * 8] indices, [n * 8] weights)`; each point's weights sum to 1.
    pub fn trilinear_corners(&self, positions: &[f32], cloud: usize, stride: usize) -> (Vec<i64>, Vec<f32>) {
        let coarse = self.coarse_dims(stride);
        let cells: usize = coarse.iter().product();
        let base = (cloud * cells) as i64;
        let n = positions.len() / 3;
        let (mut indices, mut weights) = (Vec::with_capacity(n * 8), Vec::with_capacity(n * 8));
        for p in positions.chunks_exact(3) {
            let fine = self.grid_coordinate(p);
            // Low corner and fraction along each axis, clamped into the volume.
            let mut low = [0usize; 3];
            let mut frac = [0.0f32; 3];
            for a in 0..3 {
                let size = coarse[a];
                let u = if fine[a].is_finite() { fine[a] / stride as f32 - 0.5 } else { 0.0 };
                let u = u.clamp(0.0, (size - 1) as f32);
                low[a] = (u.floor() as usize).min(size.saturating_sub(2));
                frac[a] = if size == 1 { 0.0 } else { u - low[a] as f32 };
            }
            for corner in 0..8 {
                let mut flat = 0usize;
                let mut weight = 1.0f32;
                for a in 0..3 {
                    let up = (corner >> (2 - a)) & 1 == 1;
                    let at = if up { (low[a] + 1).min(coarse[a] - 1) } else { low[a] };
                    flat = flat * coarse[a] + at;
                    weight *= if up { frac[a] } else { 1.0 - frac[a] };
                }
                indices.push(base + flat as i64);
                weights.push(weight);
            }
        }
        (indices, weights)
    }

    /// Cells along each axis of a volume computed with `stride` (convolutions with padding
    /// `kernel / 2` give `ceil(dims / stride)`).
    pub fn coarse_dims(&self, stride: usize) -> [usize; 3] {
        self.dims().map(|d| d.div_ceil(stride.max(1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_grid() -> VoxelGrid {
        VoxelGrid { min: [0.0; 3], max: [4.0, 4.0, 2.0], voxel: 1.0 }
    }

    #[test]
    fn the_papers_grid_is_800_by_400_by_32() {
        assert_eq!(VoxelGrid::paper_driving().dims(), [800, 400, 32]);
    }

    #[test]
    fn occupancy_marks_the_voxels_that_hold_points_and_skips_the_rest() {
        let grid = unit_grid();
        let volume = grid.occupancy(&[0.5, 0.5, 0.5, 3.9, 0.1, 1.5, 9.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, -0.1, 0.0, 0.0]);
        assert_eq!(volume.iter().sum::<f32>(), 2.0);
        assert_eq!(volume[0], 1.0);
        assert_eq!(volume[(3 * 4) * 2 + 1], 1.0);
    }

    #[test]
    fn at_stride_one_a_voxel_centre_reads_its_own_voxel() {
        let grid = unit_grid();
        let (indices, weights) = grid.trilinear_corners(&[2.5, 1.5, 0.5], 0, 1);
        let value: f32 = indices.iter().zip(&weights).map(|(&i, &w)| w * i as f32).sum();
        assert!((value - ((2 * 4 + 1) * 2) as f32).abs() < 1e-5, "{value}");
        assert!((weights.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn trilinear_weights_reproduce_a_linear_field() {
        // A field linear in the cell coordinates is reproduced exactly inside the volume.
        let grid = VoxelGrid { min: [0.0; 3], max: [8.0, 8.0, 8.0], voxel: 1.0 };
        let stride = 2;
        let [_, cy, cz] = grid.coarse_dims(stride);
        let field = |flat: i64| {
            let (x, rest) = (flat as usize / (cy * cz), flat as usize % (cy * cz));
            let (y, z) = (rest / cz, rest % cz);
            x as f32 + 2.0 * y as f32 - z as f32
        };
        let p = [3.3f32, 4.1, 2.7];
        let (indices, weights) = grid.trilinear_corners(&p, 0, stride);
        let value: f32 = indices.iter().zip(&weights).map(|(&i, &w)| w * field(i)).sum();
        let u = p.map(|v| v / 2.0 - 0.5);
        assert!((value - (u[0] + 2.0 * u[1] - u[2])).abs() < 1e-4, "{value}");
    }

    #[test]
    fn later_clouds_index_their_own_volume() {
        let grid = unit_grid();
        let (indices, _) = grid.trilinear_corners(&[0.5, 0.5, 0.5], 2, 1);
        assert!(indices.iter().all(|&i| (2 * 32..3 * 32).contains(&i)));
    }

    #[test]
    fn contains_what_occupancy_marks() {
        let grid = VoxelGrid { min: [0.0; 3], max: [2.0, 2.0, 1.0], voxel: 0.5 };
        for p in [[0.0, 0.0, 0.0], [1.99, 1.99, 0.99], [2.0, 1.0, 0.5], [-0.01, 1.0, 0.5], [1.0, 1.0, f32::NAN]] {
            let occupied = grid.occupancy(&p).iter().any(|v| *v > 0.0);
            assert_eq!(grid.contains(&p), occupied, "{p:?}");
        }
        assert!(grid.contains(&[1.0, 1.0, 0.5]) && !grid.contains(&[1.0, 1.0, 1.5]));
    }
}
