//! Aerial-lidar-like LAS tiles of any size (`pccn-bench synth --dataset aerial-las`): rolling
//! ground, box buildings and round tree crowns, about 20 points per square metre, with colour,
//! intensity and the ASPRS classes (2 ground, 5 high vegetation, 6 building), in UTM-sized
//! coordinates. Each point is generated and handed to a buffered writer, so a 50 M-point file
//! needs no more memory than a small one.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use las::{Builder, Color, Point, Transform, Vector, Version, Writer};

use super::layout_output::{SynthSummary, prepare_out};
use crate::error::{PccnError, Result};
use crate::rng::SplitMix64;

/// Points per square metre.
const DENSITY: f64 = 20.0;
/// Side of the square cells that hold at most one building each, metres.
const BUILDING_CELL: f64 = 40.0;
/// Side of the square cells that hold at most one tree each, metres.
const TREE_CELL: f64 = 9.0;
/// The tile's south-west corner (a UTM-like easting and northing).
const CORNER: [f64; 2] = [500_000.0, 4_200_000.0];

/// What `write_synthetic_aerial_las` writes.
#[derive(Clone, Debug)]
pub struct AerialSynth {
    /// Files (`tile_000.las`, ...), each a tile of its own.
    pub tiles: usize,
    /// Points per tile.
    pub points_per_tile: usize,
    /// Seed of everything generated.
    pub seed: u64,
}

/// The scene's class at a place, and the height of its surface there.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Surface {
    Ground,
    Building(f64),
    Tree(f64),
}

/// A hash of a cell and the seed, uniform in 0..1.
fn cell_random(seed: u64, cell: [i64; 2], salt: u64) -> f64 {
    let mut rng = SplitMix64::new(seed ^ (cell[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (cell[1] as u64).rotate_left(29) ^ salt);
    rng.next_u64();
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Ground height at `(x, y)` (metres from the corner): gentle hills.
fn ground(x: f64, y: f64) -> f64 {
    8.0 * (x / 310.0).sin() * (y / 270.0).cos() + 3.0 * (x / 90.0 + y / 120.0).sin()
}

fn surface(seed: u64, x: f64, y: f64) -> Surface {
    let cell = [(x / BUILDING_CELL).floor() as i64, (y / BUILDING_CELL).floor() as i64];
    if cell_random(seed, cell, 1) < 0.45 {
        let (w, d) = (12.0 + 18.0 * cell_random(seed, cell, 2), 10.0 + 16.0 * cell_random(seed, cell, 3));
        let (ox, oy) = (cell[0] as f64 * BUILDING_CELL + 4.0, cell[1] as f64 * BUILDING_CELL + 4.0);
        if x >= ox && x < ox + w && y >= oy && y < oy + d {
            return Surface::Building(4.0 + 20.0 * cell_random(seed, cell, 4));
        }
    }
    let tree = [(x / TREE_CELL).floor() as i64, (y / TREE_CELL).floor() as i64];
    if cell_random(seed, tree, 5) < 0.5 {
        let radius = 2.0 + 2.5 * cell_random(seed, tree, 6);
        let (cx, cy) = ((tree[0] as f64 + 0.5) * TREE_CELL, (tree[1] as f64 + 0.5) * TREE_CELL);
        let r2 = (x - cx).powi(2) + (y - cy).powi(2);
        if r2 < radius * radius {
            let top = 6.0 + 10.0 * cell_random(seed, tree, 7);
            return Surface::Tree(top * (1.0 - r2 / (radius * radius)).sqrt());
        }
    }
    Surface::Ground
}

fn point(seed: u64, rng: &mut SplitMix64, side: f64) -> Point {
    let (x, y) = (rng.uniform() as f64 * side, rng.uniform() as f64 * side);
    let base = ground(x, y);
    let noise = 0.03 * rng.normal() as f64;
    let (z, class, colour, intensity) = match surface(seed, x, y) {
        Surface::Ground => (base + noise, 2, [110, 125, 80], 0.35),
        Surface::Building(h) => (base + h + noise, 6, [150, 92, 80], 0.55),
        // A crown: returns anywhere between its surface and half-way down.
        Surface::Tree(h) => (base + h * (0.5 + 0.5 * rng.uniform() as f64) + noise, 5, [45, 120, 50], 0.2),
    };
    let shade = (rng.uniform() * 30.0) as u16;
    let [r, g, b] = colour.map(|c: u16| (c + shade) << 8);
    let intensity = ((intensity + 0.1 * rng.uniform() as f64) * 65535.0) as u16;
    Point {
        x: CORNER[0] + x,
        y: CORNER[1] + y,
        z,
        intensity,
        return_number: 1,
        number_of_returns: 1,
        classification: las::point::Classification::new(class).expect("ASPRS classes 2, 5 and 6 exist"),
        color: Some(Color::new(r, g, b)),
        ..Point::default()
    }
}

/// Writes `spec.tiles` LAS files of `spec.points_per_tile` points each into `out` (a new or
/// empty folder), each beside itself and renamed when complete; `progress` after each file.
///
/// # Errors
/// A folder holding anything, or a failed write (naming the file).
pub fn write_synthetic_aerial_las(out: &Path, spec: &AerialSynth, progress: &(dyn Fn() + Sync)) -> Result<SynthSummary> {
    if spec.points_per_tile == 0 {
        return Err(PccnError::Unsupported("a tile needs at least one point".into()));
    }
    prepare_out(out)?;
    let side = (spec.points_per_tile as f64 / DENSITY).sqrt();
    let mut summary = SynthSummary::default();
    for tile in 0..spec.tiles {
        let path = out.join(format!("tile_{tile:03}.las"));
        let partial = out.join(format!(".tile_{tile:03}.las.partial"));
        let seed = spec.seed.wrapping_add(tile as u64);
        let mut builder = Builder::from((1, 2));
        builder.version = Version::new(1, 2);
        builder.point_format = las::point::Format::new(2).expect("point format 2 exists");
        builder.transforms = Vector {
            x: Transform { scale: 0.01, offset: CORNER[0] },
            y: Transform { scale: 0.01, offset: CORNER[1] },
            z: Transform { scale: 0.01, offset: 0.0 },
        };
        builder.generating_software = "pccn-bench synth".to_string();
        let header = builder.into_header().map_err(|e| PccnError::format(&path, e.to_string()))?;
        let file = File::create(&partial).map_err(|e| PccnError::io(&path, e))?;
        let mut writer =
            Writer::new(BufWriter::with_capacity(1 << 20, file), header).map_err(|e| PccnError::format(&path, e.to_string()))?;
        let mut rng = SplitMix64::new(seed);
        for _ in 0..spec.points_per_tile {
            writer.write_point(point(seed, &mut rng, side)).map_err(|e| PccnError::format(&path, e.to_string()))?;
        }
        let file = writer.into_inner().map_err(|e| PccnError::format(&path, e.to_string()))?;
        let file = file.into_inner().map_err(|e| PccnError::io(&path, e.into_error()))?;
        file.sync_all().map_err(|e| PccnError::io(&path, e))?;
        std::fs::rename(&partial, &path).map_err(|e| PccnError::io(&path, e))?;
        summary.clouds += 1;
        summary.files += 1;
        summary.points += spec.points_per_tile as u64;
        summary.bytes += std::fs::metadata(&path).map_err(|e| PccnError::io(&path, e))?.len();
        progress();
    }
    summary.folders.push((".".to_string(), spec.tiles));
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{ReadOptions, read_point_file};

    #[test]
    fn a_tile_reads_back_with_its_classes_colours_and_coordinates() {
        let out = std::env::temp_dir().join(format!("pccn-aerial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let summary = write_synthetic_aerial_las(&out, &AerialSynth { tiles: 1, points_per_tile: 200_000, seed: 3 }, &|| {}).unwrap();
        assert_eq!((summary.files, summary.points), (1, 200_000));
        let table = read_point_file(&out.join("tile_000.las"), &ReadOptions::default()).unwrap();
        assert_eq!(table.len(), 200_000);
        let classes = table.labels("classification").unwrap();
        for class in [2, 5, 6] {
            let share = classes.iter().filter(|&&c| c == class).count() as f64 / 200_000.0;
            assert!(share > 0.02, "class {class} holds {share} of the points");
        }
        assert!(table.colours().is_some());
        assert!(table.origin[0] > 400_000.0, "UTM-sized eastings keep an origin: {:?}", table.origin);
        std::fs::remove_dir_all(&out).unwrap();
    }
}
