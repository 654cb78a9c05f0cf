//! `pccn-predict` with `Blocks(points: P)`: one file through the network in tiles, never held
//! whole. Three passes over the file's chunks ([`PointChunks`], which read it once more to open
//! it) and one to write the outputs: the first finds the points'
//! extent and checks their fields and values; the second counts them in the cells of a grid
//! over the x-y plane, which is cut into tiles of at most P / 2 points ([`TileGrid`]); the
//! third writes every point to a spill file beside the predictions, tile after tile
//! ([`TileSpill`]); then each tile's block (the tile and its surroundings, about P points) is
//! read back and run, and the tile's own points take their classes from it. What stays in
//! memory per point of the file is its class (one byte); the rest is the grid and one block.

use std::path::Path;

use burn::tensor::Device;

use super::report::NOT_PREDICTED;
use super::tile_grid::{CellRect, TileGrid};
use super::tile_spill::TileSpill;
use crate::data::{EvalSpec, PointFeature, PointRecipe, SegmentationCloud, XyzOrigin};
use crate::error::{PccnError, Result};
use crate::eval::{plan_read_cloud, predict_planned};
use crate::geometry::{NeighborWindow, VoxelGrid};
use crate::io::{PointChunks, PointTable};
use crate::models::SegmentationNet;

/// The network and how it reads points, for [`predict_in_tiles`].
pub struct TiledNetwork<'a> {
    /// The network.
    pub model: &'a SegmentationNet,
    /// Its per-point input.
    pub recipe: &'a PointRecipe,
    /// Its neighbourhoods.
    pub window: NeighborWindow,
    /// Its voxel grid, for the networks that read voxels.
    pub grid: Option<&'a VoxelGrid>,
    /// Where it runs.
    pub device: &'a Device,
}

/// Values per point besides x, y, z: the recipe's colour (3) and intensity (1), in its order.
fn attribute_width(recipe: &PointRecipe) -> usize {
    recipe.features.iter().filter(|f| **f != PointFeature::Xyz).map(|f| f.width()).sum()
}

/// One chunk's positions `[m, 3]` and attributes `[m, attribute_width]`, checked finite (the
/// first value that is not names its file row).
fn chunk_values(path: &Path, recipe: &PointRecipe, first_row: usize, chunk: &PointTable) -> Result<(Vec<f32>, Vec<f32>)> {
    let positions = chunk.positions()?;
    let colours = if recipe.features.contains(&PointFeature::Rgb) { chunk.colours() } else { None };
    let intensity = chunk.column("intensity");
    let m = chunk.len();
    let mut attributes = Vec::with_capacity(m * attribute_width(recipe));
    for r in 0..m {
        for feature in &recipe.features {
            match feature {
                PointFeature::Xyz => {}
                PointFeature::Rgb => attributes.extend_from_slice(&colours.as_ref().expect("fields checked")[r * 3..r * 3 + 3]),
                PointFeature::Intensity => attributes.push(intensity.expect("fields checked")[r]),
            }
        }
    }
    let width = attribute_width(recipe);
    let bad = positions
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
        .map(|(i, v)| (i / 3, ["x", "y", "z"][i % 3], *v))
        .or_else(|| attributes.iter().enumerate().find(|(_, v)| !v.is_finite()).map(|(i, v)| (i / width.max(1), "a feature", *v)));
    if let Some((r, what, v)) = bad {
        let message = format!("point {} has {what} = {v}; a cloud must hold finite numbers only", first_row + r);
        return Err(PccnError::format(path, message));
    }
    Ok((positions, attributes))
}

/// The class (below [`NOT_PREDICTED`]) of every row of the file the network sees, in tiles
/// around blocks of `block_points`; [`NOT_PREDICTED`] outside the recipe's crop. The spill file
/// is written to `spill_dir` and removed. `passed(done, tiles)` after each tile.
///
/// # Errors
/// An unreadable file or spill, a field the network needs and the file lacks, a value that is
/// not finite, no point inside the crop, or a network of 255 classes or more.
pub fn predict_in_tiles(
    network: &TiledNetwork,
    chunks: &PointChunks,
    block_points: usize,
    spill_dir: &Path,
    mut passed: impl FnMut(usize, usize),
) -> Result<Vec<u8>> {
    let path = chunks.path();
    let recipe = network.recipe;
    let rows = chunks.len();
    if u32::try_from(rows).is_err() {
        return Err(PccnError::format(path, format!("holds {rows} points; pccn-predict reads at most {} from one file", u32::MAX)));
    }
    let kept = |p: &[f32]| recipe.crop.is_none_or(|crop| crop.contains(p));

    // First pass: the extent of the points the network sees.
    let (mut min, mut max, mut seen) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3], 0usize);
    chunks.for_each_chunk(|first, chunk| {
        if first == 0 {
            recipe.check_fields(&chunk)?;
        }
        let (positions, _) = chunk_values(path, recipe, first, &chunk)?;
        for p in positions.chunks_exact(3).filter(|p| kept(p)) {
            seen += 1;
            for a in 0..3 {
                min[a] = min[a].min(p[a]);
                max[a] = max[a].max(p[a]);
            }
        }
        Ok(())
    })?;
    if seen == 0 {
        let why = if recipe.crop.is_some() { "holds no point inside the crop the network was trained on" } else { "holds no point" };
        return Err(PccnError::format(path, why));
    }
    // The xyz features' origin is the whole cloud's, as when it is read whole.
    let feature_origin = match recipe.xyz_origin {
        XyzOrigin::AsRead => [0.0; 3],
        XyzOrigin::FloorCentre => [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0, min[2]],
    };

    // Second pass: counts per cell; the tiles and the tile of every cell.
    let mut grid = TileGrid::new([min[0], min[1]], [max[0], max[1]], seen, block_points);
    chunks.for_each_chunk(|_, chunk| {
        let positions = chunk.positions()?;
        positions.chunks_exact(3).filter(|p| kept(p)).for_each(|p| grid.count(grid.cell_of(p[0], p[1])));
        Ok(())
    })?;
    grid.finish_counts();
    let tiles = grid.tiles((block_points / 2).max(1));
    let mut tile_of_cell = vec![u32::MAX; grid.cells[0] * grid.cells[1]];
    for (t, r) in tiles.iter().enumerate() {
        for y in r.y0..r.y1 {
            tile_of_cell[y * grid.cells[0] + r.x0..y * grid.cells[0] + r.x1].fill(t as u32);
        }
    }
    let counts: Vec<u64> = tiles.iter().map(|r| grid.points_in(*r)).collect();

    // Third pass: every point to its tile's place in the spill file.
    let stem = path.file_stem().map_or_else(|| "cloud".to_string(), |s| s.to_string_lossy().into_owned());
    let width = attribute_width(recipe);
    let mut spill = TileSpill::create(spill_dir, &stem, &counts, 3 + width)?;
    chunks.for_each_chunk(|first, chunk| {
        let (positions, attributes) = chunk_values(path, recipe, first, &chunk)?;
        let mut values = Vec::with_capacity(3 + width);
        for (r, p) in positions.chunks_exact(3).enumerate().filter(|(_, p)| kept(p)) {
            let cell = grid.cell_index(grid.cell_of(p[0], p[1]));
            values.clear();
            values.extend_from_slice(p);
            values.extend_from_slice(&attributes[r * width..(r + 1) * width]);
            spill.push(tile_of_cell[cell] as usize, &values, (first + r) as u32, cell as u32)?;
        }
        Ok(())
    })?;
    spill.finish_writing()?;

    // Each tile's block through the network.
    let mut classes = vec![NOT_PREDICTED as u8; rows];
    let mut last_seen = vec![usize::MAX; tiles.len()];
    for (t, tile) in tiles.iter().enumerate() {
        let block = grid.block_around(*tile, block_points);
        let mut around = Vec::new();
        for y in block.y0..block.y1 {
            for &u in &tile_of_cell[y * grid.cells[0] + block.x0..y * grid.cells[0] + block.x1] {
                if u != u32::MAX && last_seen[u as usize] != t {
                    last_seen[u as usize] = t;
                    around.push(u as usize);
                }
            }
        }
        around.sort_unstable();
        let (cloud, core_rows) = block_cloud(&spill, &around, t, block, grid.cells[0], recipe, feature_origin, &stem)?;
        let mut planned = plan_read_cloud(cloud, &EvalSpec::EveryPoint, network.window)?;
        let predicted = predict_planned(network.model, &mut planned, network.window, network.grid, network.device)?;
        for (i, row) in core_rows {
            let class = predicted[i];
            if class >= NOT_PREDICTED {
                return Err(PccnError::Unsupported(format!("a network of {} classes or more cannot predict in tiles", NOT_PREDICTED)));
            }
            classes[row as usize] = class as u8;
        }
        passed(t + 1, tiles.len());
    }
    Ok(classes)
}

/// The points of the tiles `around` that lie in `block`, as the network's input, and for the
/// points of tile `core` their place in the block and their file row.
#[allow(clippy::too_many_arguments)]
fn block_cloud(
    spill: &TileSpill,
    around: &[usize],
    core: usize,
    block: CellRect,
    columns: usize,
    recipe: &PointRecipe,
    feature_origin: [f32; 3],
    name: &str,
) -> Result<(SegmentationCloud, Vec<(usize, u32)>)> {
    let width = attribute_width(recipe);
    let (mut positions, mut features, mut core_rows) = (Vec::new(), Vec::new(), Vec::new());
    for &u in around {
        let points = spill.read(u)?;
        for (i, (&row, &cell)) in points.rows.iter().zip(&points.cells).enumerate() {
            let cell = cell as usize;
            if !block.contains(cell % columns, cell / columns) {
                continue;
            }
            if u == core {
                core_rows.push((positions.len() / 3, row));
            }
            let values = &points.values[i * (3 + width)..(i + 1) * (3 + width)];
            positions.extend_from_slice(&values[..3]);
            let mut attributes = values[3..].iter();
            for feature in &recipe.features {
                match feature {
                    PointFeature::Xyz => features.extend((0..3).map(|a| values[a] - feature_origin[a])),
                    other => features.extend(attributes.by_ref().take(other.width())),
                }
            }
        }
    }
    let n = positions.len() / 3;
    let cloud = SegmentationCloud {
        name: name.to_string(),
        positions,
        features,
        feature_dim: recipe.feature_dim(),
        xyz_feature_origin: recipe.features.first().filter(|f| **f == PointFeature::Xyz).map(|_| feature_origin),
        labels: vec![0; n],
    };
    Ok((cloud, core_rows))
}

/// Points a page of [`write_tiled_predictions`] shows, at most (an even subsample).
const PAGE_POINTS: usize = 200_000;

/// Writes the predictions of a file predicted in tiles, in one more pass over it:
/// `dir/<stem>.pred.ply` (every point, its class and class colour, grey where
/// [`NOT_PREDICTED`]), for LAS/LAZ input `<stem>.pred.las` / `.laz` (points not predicted keep
/// their classification), and with `page` (the class names) `<stem>.html` of an even subsample.
/// Returns the files written.
///
/// # Errors
/// A read or write that fails, naming the file.
pub fn write_tiled_predictions(
    dir: &Path,
    stem: &str,
    chunks: &PointChunks,
    classes: &[u8],
    style: crate::viz::PictureStyle,
    page: Option<&[String]>,
) -> Result<Vec<std::path::PathBuf>> {
    use crate::io::{ClassPlyWriter, PointFormat, write_las_classes};
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let palette: Vec<[u8; 3]> = (0..=NOT_PREDICTED).map(|c| if c == NOT_PREDICTED { [128, 128, 128] } else { style.colour(c) }).collect();
    let ply = dir.join(format!("{stem}.pred.ply"));
    let max_class = classes.iter().copied().max().map_or(0, u32::from);
    let mut writer = ClassPlyWriter::create(&ply, classes.len(), chunks.origin(), max_class, &palette)?;
    let las = chunks.format() == PointFormat::Las;
    let mut las_classes: Vec<u8> = Vec::with_capacity(if las { classes.len() } else { 0 });
    let every = classes.len().div_ceil(PAGE_POINTS).max(1);
    let (mut shown, mut shown_classes) = (Vec::new(), Vec::new());
    chunks.for_each_chunk(|first, chunk| {
        let positions = chunk.positions()?;
        let these = &classes[first..first + chunk.len()];
        writer.write(&positions, these)?;
        if las {
            let original = chunk.column("classification");
            las_classes.extend(
                these.iter().enumerate().map(|(i, &c)| if u32::from(c) == NOT_PREDICTED { original.map_or(0, |o| o[i] as u8) } else { c }),
            );
        }
        if page.is_some() {
            for r in (first.next_multiple_of(every) - first..chunk.len()).step_by(every) {
                shown.extend_from_slice(&positions[r * 3..r * 3 + 3]);
                shown_classes.push(u32::from(these[r]));
            }
        }
        Ok(())
    })?;
    writer.finish()?;
    let mut written = vec![ply];
    if las {
        let laz = chunks.path().extension().is_some_and(|e| e.eq_ignore_ascii_case("laz"));
        let out = dir.join(format!("{stem}.pred.{}", if laz { "laz" } else { "las" }));
        write_las_classes(chunks.path(), &out, &las_classes)?;
        written.push(out);
    }
    if let Some(names) = page {
        let name = chunks.path().file_name().map_or_else(|| stem.to_string(), |n| n.to_string_lossy().into_owned());
        // The legend counts every point of the file, not only the shown ones.
        let mut counts = [0u64; 256];
        classes.iter().for_each(|&c| counts[usize::from(c)] += 1);
        let predicted = (0..=255u32).zip(counts).filter(|&(_, n)| n > 0).collect();
        let whole = crate::viz::WholeCloud { points: classes.len(), predicted, truth: Default::default() };
        let cloud = crate::viz::ViewerCloud {
            name: name.clone(),
            positions: shown,
            predicted: Some(shown_classes),
            whole: Some(whole),
            ..Default::default()
        };
        let html = crate::viz::ViewerPage::styled(name, names.to_vec(), style, vec![cloud]);
        let path = dir.join(format!("{stem}.html"));
        crate::io::write_atomically(&path, html.html().as_bytes())?;
        written.push(path);
    }
    Ok(written)
}
