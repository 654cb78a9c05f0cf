//! One user file through a segmentation network: read, mapped to the features the network was
//! trained on, every point predicted, and written back as `<stem>.pred.ply` (and, for LAS/LAZ
//! input, a copy with the classification field set).

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::Device;
use indicatif::ProgressBar;

use super::bars::block_bar;
use super::input_files::InputFile;
use super::report::{FilePrediction, PredictOptions};
use super::tiled_file::{TiledNetwork, predict_in_tiles, write_tiled_predictions};
use crate::data::{EvalSpec, PointRecipe, for_each_prefetched};
use crate::error::{PccnError, Result};
use crate::eval::{PlannedCloud, TrainedRun, plan_read_cloud, predict_planned_reporting};
use crate::experiment::ExperimentFile;
use crate::geometry::VoxelGrid;
use crate::io::{PointChunks, PointFormat, PointTable, ReadOptions, read_point_file, write_atomically, write_class_ply, write_las_classes};
use crate::models::{SegmentationNet, model_grid};
use crate::viz::{PictureStyle, ViewerCloud, ViewerPage};

pub use super::report::NOT_PREDICTED;

/// A file read and planned (on a prefetch thread).
pub struct PlannedFile {
    /// The file as read.
    pub table: PointTable,
    /// The network's input and how it runs over it.
    pub planned: PlannedCloud,
    /// The file's rows in the network's input (`None`: all of them).
    pub kept: Option<Vec<usize>>,
}

/// Reads `path` and plans the network's pass over it.
///
/// # Errors
/// An unreadable file, a field the network needs and the file lacks, or no point in the crop.
pub fn plan_file(path: &Path, read: &ReadOptions, recipe: &PointRecipe, spec: &ExperimentFile) -> Result<PlannedFile> {
    let table = read_point_file(path, read)?;
    let (cloud, kept) = recipe.from_table(&table, None)?;
    if cloud.is_empty() {
        let why = if recipe.crop.is_some() { "holds no point inside the crop the network was trained on" } else { "holds no point" };
        return Err(PccnError::format(path, why));
    }
    let planned = plan_read_cloud(cloud, &spec.sampling.eval, spec.neighbors)?;
    Ok(PlannedFile { table, planned, kept })
}

/// The class of every row of the file: the network's, or [`NOT_PREDICTED`] outside the crop.
/// `passed(i)` is called after each of the plan's passes.
pub fn predict_file(
    model: &SegmentationNet,
    file: &mut PlannedFile,
    spec: &ExperimentFile,
    grid: Option<&VoxelGrid>,
    device: &Device,
    passed: impl FnMut(usize),
) -> Result<Vec<u32>> {
    let predicted = predict_planned_reporting(model, &mut file.planned, spec.neighbors, grid, device, passed)?;
    Ok(match &file.kept {
        None => predicted,
        Some(rows) => {
            let mut all = vec![NOT_PREDICTED; file.table.len()];
            for (&row, &class) in rows.iter().zip(&predicted) {
                all[row] = class;
            }
            all
        }
    })
}

/// Writes `dir/<stem>.pred.ply` (every point, a `class` property and class colours) and, for
/// LAS/LAZ input, `dir/<stem>.pred.las` (`.laz` for LAZ input) with the classification field
/// set (points not predicted keep theirs). Returns the files written.
pub fn write_file_predictions(dir: &Path, stem: &str, file: &PlannedFile, classes: &[u32], style: PictureStyle) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let table = &file.table;
    // One colour per class (grey for the points not predicted), indexed by class.
    let palette: Vec<[u8; 3]> = (0..=NOT_PREDICTED).map(|c| if c == NOT_PREDICTED { [128, 128, 128] } else { style.colour(c) }).collect();
    let ply = dir.join(format!("{stem}.pred.ply"));
    write_class_ply(&ply, &table.positions()?, table.origin, classes, &palette)?;
    let mut written = vec![ply];
    if table.format == PointFormat::Las {
        let laz = table.path.extension().is_some_and(|e| e.eq_ignore_ascii_case("laz"));
        let las = dir.join(format!("{stem}.pred.{}", if laz { "laz" } else { "las" }));
        let original = table.column("classification");
        let las_classes: Vec<u32> =
            classes.iter().enumerate().map(|(i, &c)| if c == NOT_PREDICTED { original.map_or(0, |o| o[i] as u32) } else { c }).collect();
        write_las_classes(&table.path, &las, &las_classes)?;
        written.push(las);
    }
    Ok(written)
}

/// A file made ready on the prefetch thread: read whole and planned, or (with `Blocks`) opened
/// for the passes of a prediction in tiles.
enum ReadAhead {
    Whole(Box<PlannedFile>),
    Tiled(PointChunks),
}

/// Every input file through the segmentation network of `run`, files read and planned on a
/// prefetch thread while the one before runs: `(what the network reads, one prediction per
/// file)`. With `sampling.eval: Blocks(points: P)` a file is never read whole: it runs in
/// tiles of its x-y plane with their surroundings ([`predict_in_tiles`]).
pub(super) fn segment_files(
    run: &TrainedRun,
    inputs: &[InputFile],
    options: &PredictOptions,
    device: &Device,
    bar: &ProgressBar,
) -> Result<(String, Vec<FilePrediction>)> {
    let spec = run.experiment.spec();
    let class_names = run.class_names();
    let recipe = run.point_recipe()?;
    let trained = run.segmentation_network(device)?;
    let model = if options.keep_batch_norm { trained } else { trained.fold_batch_norm() };
    let grid = model_grid(&spec.model);
    let style = spec.dataset.picture_style();
    let mut files = Vec::with_capacity(inputs.len());
    let stopped = for_each_prefetched(
        inputs.len(),
        1,
        |i| {
            let ahead = match spec.sampling.eval {
                EvalSpec::Blocks { .. } => ReadAhead::Tiled(PointChunks::open(&inputs[i].path, &options.read)?),
                _ => ReadAhead::Whole(Box::new(plan_file(&inputs[i].path, &options.read, &recipe, spec)?)),
            };
            Ok::<_, PccnError>((Instant::now(), ahead))
        },
        |i, planned| {
            let step = || -> Result<FilePrediction> {
                let (started, ahead) = planned?;
                let name = inputs[i].path.display().to_string();
                bar.set_message(name.clone());
                let mut file = match ahead {
                    ReadAhead::Whole(file) => *file,
                    ReadAhead::Tiled(chunks) => {
                        let EvalSpec::Blocks { points } = spec.sampling.eval else { unreachable!("tiles only for Blocks") };
                        let network = TiledNetwork { model: &model, recipe: &recipe, window: spec.neighbors, grid: grid.as_ref(), device };
                        let blocks = if options.quiet { ProgressBar::hidden() } else { block_bar(0) };
                        std::fs::create_dir_all(&options.output).map_err(|e| PccnError::io(&options.output, e))?;
                        let classes = predict_in_tiles(&network, &chunks, points, &options.output, |done, tiles| {
                            blocks.set_length(tiles as u64);
                            blocks.set_position(done as u64);
                            blocks.set_message(name.clone());
                        })?;
                        blocks.finish_and_clear();
                        let page = options.html.then_some(class_names.as_slice());
                        let outputs = write_tiled_predictions(&options.output, &inputs[i].stem, &chunks, &classes, style, page)?;
                        return Ok(file_prediction(name, &classes, &class_names, &outputs, started));
                    }
                };
                let passes = file.planned.passes();
                // A large cloud evaluated in blocks: a bar over its blocks.
                let blocks = if passes > 1 && !options.quiet { block_bar(passes) } else { ProgressBar::hidden() };
                let classes = predict_file(&model, &mut file, spec, grid.as_ref(), device, |done| {
                    blocks.set_position(done as u64);
                    blocks.set_message(name.clone());
                })?;
                blocks.finish_and_clear();
                let mut outputs = write_file_predictions(&options.output, &inputs[i].stem, &file, &classes, style)?;
                if options.html {
                    outputs.push(write_file_page(&options.output, &inputs[i].stem, &file.table, &classes, &class_names, style)?);
                }
                Ok(file_prediction(name, &classes, &class_names, &outputs, started))
            };
            bar.inc(1);
            match step() {
                Ok(prediction) => {
                    files.push(prediction);
                    ControlFlow::Continue(())
                }
                Err(e) => ControlFlow::Break(e),
            }
        },
    );
    if let Some(e) = stopped {
        bar.abandon();
        return Err(e);
    }
    Ok((recipe.describe(), files))
}

/// The report of one segmented file.
fn file_prediction<C: Copy + Into<u32>>(
    input: String,
    classes: &[C],
    names: &[String],
    outputs: &[PathBuf],
    started: Instant,
) -> FilePrediction {
    FilePrediction {
        input,
        points: classes.len(),
        classes: class_counts(classes, names),
        top: vec![],
        mean_flow: None,
        outputs: outputs.iter().map(|p| p.display().to_string()).collect(),
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// Points per class name; [`NOT_PREDICTED`] counts as `not predicted`.
fn class_counts<C: Copy + Into<u32>>(classes: &[C], names: &[String]) -> BTreeMap<String, u64> {
    let mut per_class: BTreeMap<u32, u64> = BTreeMap::new();
    for &c in classes {
        *per_class.entry(c.into()).or_insert(0) += 1;
    }
    let mut counts = BTreeMap::new();
    for (c, n) in per_class {
        let name = if c == NOT_PREDICTED {
            "not predicted".to_string()
        } else {
            names.get(c as usize).cloned().unwrap_or_else(|| format!("class {c}"))
        };
        *counts.entry(name).or_insert(0) += n;
    }
    counts
}

/// `<stem>.html` in `dir`: the file's points coloured by `classes` (one per row), its own fields
/// (a true class, colours, intensity) as further choices.
fn write_file_page(dir: &Path, stem: &str, table: &PointTable, classes: &[u32], names: &[String], style: PictureStyle) -> Result<PathBuf> {
    let name = table.path.file_name().map_or_else(|| stem.to_string(), |n| n.to_string_lossy().into_owned());
    let mut cloud = ViewerCloud::from_table(&name, table)?;
    cloud.predicted = Some(classes.to_vec());
    let page = ViewerPage::styled(name, names.to_vec(), style, vec![cloud]);
    let path = dir.join(format!("{stem}.html"));
    write_atomically(&path, page.html().as_bytes())?;
    Ok(path)
}
