//! Segmentation: every point of a cloud through the network (whole, in overlapping blocks, or
//! by nearest-sample carry-back), clouds one at a time with the next one read ahead, the
//! confusion matrix accumulated as they go, and prediction files.

use std::ops::ControlFlow;
use std::path::Path;

use burn::tensor::Device;
use burn::tensor::activation::softmax;

use crate::data::{CloudEntry, EvalSpec, SegmentationCloud, cover_with_blocks, for_each_prefetched, select_points};
use crate::error::{PccnError, Result};
use crate::geometry::{CloudBatch, NeighborWindow, Neighborhood, VoxelGrid, search_neighbors};
use crate::io::{write_npy_i64, write_ply};
use crate::metrics::ConfusionMatrix;
use crate::models::SegmentationNet;
use crate::viz::PictureStyle;

/// Seed of the sample that [`EvalSpec::NearestSample`] draws: fixed, so evaluation is too.
const EVAL_SAMPLE_SEED: u64 = 0x5E_ED0F_E7A1;

/// A cloud read and planned for evaluation (on a prefetch thread): the parts the network runs
/// on, with their neighbourhoods where they are cheap to hold.
pub struct PlannedCloud {
    /// Every point of the cloud.
    pub cloud: SegmentationCloud,
    plan: Plan,
}

/// The neighbourhoods held here move into the network's batch when it runs (so they are not
/// held twice); a plan predicted again searches again.
enum Plan {
    /// The whole cloud and its neighbourhood.
    Whole(Option<Neighborhood>),
    /// Rows of overlapping blocks; their neighbourhoods are found when each runs.
    Blocks(Vec<Vec<usize>>),
    /// A sample, its neighbourhood, and for every point its nearest sampled point.
    Sample { rows: Vec<usize>, neighborhood: Option<Neighborhood>, nearest: Vec<u32> },
}

fn neighborhood_of(cloud: &SegmentationCloud, window: NeighborWindow) -> Result<Neighborhood> {
    cloud.neighborhood(window).map_err(|e| PccnError::format(&cloud.name, e.to_string()))
}

/// Reads `entry` and plans how `eval` runs the network over it.
pub fn plan_cloud(entry: &CloudEntry, eval: &EvalSpec, window: NeighborWindow) -> Result<PlannedCloud> {
    plan_read_cloud(entry.read()?, eval, window)
}

/// Plans how `eval` runs the network over a cloud already read.
pub fn plan_read_cloud(cloud: SegmentationCloud, eval: &EvalSpec, window: NeighborWindow) -> Result<PlannedCloud> {
    let plan = match *eval {
        EvalSpec::EveryPoint => Plan::Whole(Some(neighborhood_of(&cloud, window)?)),
        EvalSpec::Blocks { points } => {
            Plan::Blocks(cover_with_blocks(&cloud.positions, points).map_err(|e| PccnError::format(&cloud.name, e.to_string()))?)
        }
        EvalSpec::NearestSample { points } => {
            let mut rows = crate::data::sample_indices(cloud.len(), points, EVAL_SAMPLE_SEED);
            rows.sort_unstable();
            let sample = select_points(&cloud, &rows);
            let neighborhood = neighborhood_of(&sample, window)?;
            let support = CloudBatch::single(sample.positions.clone(), 3);
            let queries = CloudBatch::single(cloud.positions.clone(), 3);
            let nearest = search_neighbors(&support, &queries, NeighborWindow::Knn { k: 1 })
                .map_err(|e| PccnError::format(&cloud.name, e.to_string()))?
                .indices;
            Plan::Sample { rows, neighborhood: Some(neighborhood), nearest }
        }
    };
    Ok(PlannedCloud { cloud, plan })
}

/// Per-point logits `[n, classes]` of one cloud (any subset of one), as host rows.
fn logits_of(
    model: &SegmentationNet,
    cloud: &SegmentationCloud,
    neighborhood: Neighborhood,
    grid: Option<&VoxelGrid>,
    device: &Device,
    probabilities: bool,
) -> (Vec<f32>, usize) {
    let batch = model.batch_single(cloud, neighborhood, usize::MAX, grid, device);
    let logits = model.infer(&batch);
    let classes = logits.dims()[1];
    let values = if probabilities { softmax(logits, 1) } else { logits };
    (values.into_data().convert::<f32>().try_to_vec::<f32>().expect("float data"), classes)
}

fn argmax_rows(values: &[f32], classes: usize) -> Vec<u32> {
    values
        .chunks_exact(classes)
        .map(|row| {
            row.iter().enumerate().fold((0usize, f32::NEG_INFINITY), |best, (c, &v)| if v > best.1 { (c, v) } else { best }).0 as u32
        })
        .collect()
}

impl PlannedCloud {
    /// The blocks the network runs on one after the other (1 for a whole cloud or a sample).
    pub fn passes(&self) -> usize {
        match &self.plan {
            Plan::Blocks(blocks) => blocks.len(),
            Plan::Whole(_) | Plan::Sample { .. } => 1,
        }
    }
}

/// The predicted class of every point of a planned cloud.
pub fn predict_planned(
    model: &SegmentationNet,
    planned: &mut PlannedCloud,
    window: NeighborWindow,
    grid: Option<&VoxelGrid>,
    device: &Device,
) -> Result<Vec<u32>> {
    predict_planned_reporting(model, planned, window, grid, device, |_| {})
}

/// [`predict_planned`], calling `passed(i)` after the network's `i`-th pass of
/// [`PlannedCloud::passes`] (for a progress bar over a large cloud's blocks).
pub fn predict_planned_reporting(
    model: &SegmentationNet,
    planned: &mut PlannedCloud,
    window: NeighborWindow,
    grid: Option<&VoxelGrid>,
    device: &Device,
    mut passed: impl FnMut(usize),
) -> Result<Vec<u32>> {
    let cloud = &planned.cloud;
    match &mut planned.plan {
        Plan::Whole(neighborhood) => {
            let neighborhood = match neighborhood.take() {
                Some(found) => found,
                None => neighborhood_of(cloud, window)?,
            };
            let (logits, classes) = logits_of(model, cloud, neighborhood, grid, device, false);
            passed(1);
            Ok(argmax_rows(&logits, classes))
        }
        Plan::Sample { rows, neighborhood, nearest } => {
            let sample = select_points(cloud, rows);
            let neighborhood = match neighborhood.take() {
                Some(found) => found,
                None => neighborhood_of(&sample, window)?,
            };
            let (logits, classes) = logits_of(model, &sample, neighborhood, grid, device, false);
            let predicted = argmax_rows(&logits, classes);
            passed(1);
            Ok(nearest.iter().map(|&j| predicted[j as usize]).collect())
        }
        Plan::Blocks(blocks) => {
            let mut votes: Vec<f32> = Vec::new();
            let mut classes = 0;
            for (b, rows) in blocks.iter().enumerate() {
                let block = select_points(cloud, rows);
                let (probabilities, c) = logits_of(model, &block, neighborhood_of(&block, window)?, grid, device, true);
                if votes.is_empty() {
                    classes = c;
                    votes = vec![0.0; cloud.len() * c];
                }
                for (r, &i) in rows.iter().enumerate() {
                    for k in 0..c {
                        votes[i * c + k] += probabilities[r * c + k];
                    }
                }
                passed(b + 1);
            }
            Ok(argmax_rows(&votes, classes.max(1)))
        }
    }
}

/// Runs the network over every point of every cloud of `entries`, one cloud at a time (the
/// next `prefetch` read and planned ahead), and returns the confusion matrix over every
/// original point. `each` sees every cloud with its predictions (to write files); memory holds
/// only the clouds in flight.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_segmentation(
    model: &SegmentationNet,
    entries: &[CloudEntry],
    eval: &EvalSpec,
    window: NeighborWindow,
    classes: usize,
    grid: Option<&VoxelGrid>,
    device: &Device,
    prefetch: usize,
    mut each: impl FnMut(usize, &SegmentationCloud, &[u32]) -> Result<()>,
) -> Result<ConfusionMatrix> {
    let mut matrix = ConfusionMatrix::new(classes);
    let stopped = for_each_prefetched(
        entries.len(),
        prefetch,
        |i| plan_cloud(&entries[i], eval, window),
        |i, planned| {
            let step = || -> Result<()> {
                let mut planned = planned?;
                let predicted = predict_planned(model, &mut planned, window, grid, device)?;
                matrix.add_all(&planned.cloud.labels, &predicted);
                each(i, &planned.cloud, &predicted)
            };
            match step() {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => ControlFlow::Break(e),
            }
        },
    );
    match stopped {
        Some(e) => Err(e),
        None => Ok(matrix),
    }
}

/// `<name>.html` in `dir`: the cloud in 3D coloured by its predicted or true classes, or by
/// right / wrong ([`crate::viz::ViewerPage`]).
///
/// # Errors
/// The page cannot be written (naming it).
pub fn save_cloud_page(
    dir: &Path,
    cloud: &SegmentationCloud,
    predicted: &[u32],
    class_names: &[String],
    style: PictureStyle,
) -> Result<()> {
    let view = crate::viz::ViewerCloud {
        name: cloud.name.clone(),
        positions: cloud.positions.clone(),
        predicted: Some(predicted.to_vec()),
        truth: Some(cloud.labels.clone()),
        ..crate::viz::ViewerCloud::default()
    };
    let page = crate::viz::ViewerPage::styled(cloud.name.clone(), class_names.to_vec(), style, vec![view]);
    crate::io::write_atomically(&dir.join(format!("{}.html", cloud.name)), page.html().as_bytes())
}

/// Writes, for one cloud, `<name>.pred.npy` and `<name>.labels.npy` (int64 `[n]`) and three
/// coloured PLY files: `<name>.gt.ply`, `<name>.pred.ply` (class colours) and
/// `<name>.errors.ply` (green where right, red where wrong); for driving scenes also the
/// bird's-eye-view picture `<name>.bev.png`.
pub fn save_cloud_predictions(dir: &Path, cloud: &SegmentationCloud, predicted: &[u32], style: PictureStyle) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let colour = |c: u32| style.colour(c);
    let (positions, labels) = (&cloud.positions, &cloud.labels);
    let n = labels.len();
    let as_i64 = |v: &[u32]| v.iter().map(|&x| x as i64).collect::<Vec<_>>();
    write_npy_i64(&dir.join(format!("{}.pred.npy", cloud.name)), &[n], &as_i64(predicted))?;
    write_npy_i64(&dir.join(format!("{}.labels.npy", cloud.name)), &[n], &as_i64(labels))?;
    let gt: Vec<[u8; 3]> = labels.iter().map(|&c| colour(c)).collect();
    let pred: Vec<[u8; 3]> = predicted.iter().map(|&c| colour(c)).collect();
    let errors: Vec<[u8; 3]> = labels.iter().zip(predicted).map(|(t, p)| if t == p { [40, 200, 40] } else { [230, 30, 30] }).collect();
    write_ply(&dir.join(format!("{}.gt.ply", cloud.name)), positions, &gt)?;
    write_ply(&dir.join(format!("{}.pred.ply", cloud.name)), positions, &pred)?;
    write_ply(&dir.join(format!("{}.errors.ply", cloud.name)), positions, &errors)?;
    if style.bird_eye_view() {
        let picture = crate::viz::segmentation_figure(positions, labels, predicted, &colour, Some(crate::data::IGNORE_LABEL), 1200);
        crate::viz::write_png(&dir.join(format!("{}.bev.png", cloud.name)), &picture)?;
    }
    Ok(())
}
