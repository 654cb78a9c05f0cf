//! One user file through a shape classifier: its points sampled and normalised as the training
//! shapes were, and the class scores.

use std::collections::BTreeMap;
use std::time::Instant;

use burn::tensor::Device;
use burn::tensor::activation::softmax;
use indicatif::ProgressBar;

use super::input_files::InputFile;
use super::report::{ClassScore, FilePrediction, PredictOptions};
use crate::data::{SHAPE_FEATURES, SegmentationBatch, SegmentationCloud, TaskData, sample_indices};
use crate::error::{PccnError, Result};
use crate::eval::TrainedRun;
use crate::geometry::NeighborWindow;
use crate::io::{PointTable, normalize_to_unit_sphere, read_point_file};
use crate::models::ShapeClassifier;

/// Seed of the sample drawn from a file with more points than the network was trained on.
const SAMPLE_SEED: u64 = 0xC1A5_5EED;

/// The `top` most likely classes of the shape in `table`, best first. The file's points are
/// sampled down to `points` (the training shapes' count; all of them when fewer) and
/// normalised to the unit sphere, as the training meshes' surface samples were.
///
/// # Errors
/// A file without x/y/z, or without the points the neighbourhood needs.
#[allow(clippy::too_many_arguments)]
pub fn classify_table(
    model: &ShapeClassifier,
    table: &PointTable,
    points: usize,
    window: NeighborWindow,
    class_names: &[String],
    top: usize,
    device: &Device,
) -> Result<Vec<ClassScore>> {
    let all = table.positions()?;
    let n = all.len() / 3;
    if n == 0 {
        return Err(PccnError::format(&table.path, "holds no point"));
    }
    let mut rows = sample_indices(n, points.min(n), SAMPLE_SEED);
    rows.sort_unstable();
    let mut positions: Vec<f32> = rows.iter().flat_map(|&i| all[i * 3..i * 3 + 3].iter().copied()).collect();
    normalize_to_unit_sphere(&mut positions);
    let shape = SegmentationCloud {
        name: String::new(),
        features: positions.clone(),
        labels: vec![0; rows.len()],
        positions,
        feature_dim: SHAPE_FEATURES,
        xyz_feature_origin: Some([0.0; 3]),
    };
    let neighborhood = shape.neighborhood(window).map_err(|e| PccnError::format(&table.path, e.to_string()))?;
    let batch = SegmentationBatch::new(&[(&shape, &neighborhood)], usize::MAX, device);
    let logits = model.forward(batch.features, batch.positions, &batch.neighbors, &batch.offsets);
    let scores: Vec<f32> = softmax(logits, 1).into_data().convert::<f32>().try_to_vec::<f32>().expect("float data");
    let mut ranked: Vec<(usize, f32)> = scores.into_iter().enumerate().collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    Ok(ranked
        .into_iter()
        .take(top)
        .map(|(c, score)| ClassScore { class: class_names.get(c).cloned().unwrap_or_else(|| format!("class {c}")), score })
        .collect())
}

/// Every input file classified by the network of `run`: `(what the network reads, one
/// prediction per file)`.
pub(super) fn classify_files(
    run: &TrainedRun,
    inputs: &[InputFile],
    options: &PredictOptions,
    device: &Device,
    bar: &ProgressBar,
) -> Result<(String, Vec<FilePrediction>)> {
    let spec = run.experiment.spec();
    let class_names = run.class_names();
    let points = match spec.dataset.data() {
        TaskData::Classification(dataset) => dataset.points(),
        TaskData::Segmentation(_) | TaskData::Flow(_) => {
            return Err(PccnError::Unsupported(format!(
                "{}: a classifier of a dataset that is not a shape set",
                run.checkpoint.location().display()
            )));
        }
    };
    let model = run.classifier(class_names.len(), device)?;
    let mut files = Vec::with_capacity(inputs.len());
    for input in inputs {
        let started = Instant::now();
        let table = read_point_file(&input.path, &options.read)?;
        let top = classify_table(&model, &table, points, spec.neighbors, &class_names, options.top.max(1), device)?;
        files.push(FilePrediction {
            input: input.path.display().to_string(),
            points: table.len(),
            classes: BTreeMap::new(),
            top,
            mean_flow: None,
            outputs: vec![],
            seconds: started.elapsed().as_secs_f64(),
        });
        bar.inc(1);
    }
    Ok(("xyz (normalised to the unit sphere)".to_string(), files))
}
