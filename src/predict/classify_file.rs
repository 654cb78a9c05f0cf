//! One user file through a shape classifier: its points sampled and normalised as the training
//! shapes were, and the class scores.

use burn::tensor::Device;
use burn::tensor::activation::softmax;
use serde::Serialize;

use crate::data::{SHAPE_FEATURES, SegmentationBatch, SegmentationCloud, normalize_to_unit_sphere, sample_indices};
use crate::error::{PccnError, Result};
use crate::geometry::NeighborWindow;
use crate::io::PointTable;
use crate::models::ShapeClassifier;

/// Seed of the sample drawn from a file with more points than the network was trained on.
const SAMPLE_SEED: u64 = 0xC1A5_5EED;

/// A class and its softmax score.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassScore {
    /// The class name.
    pub class: String,
    /// Its probability.
    pub score: f32,
}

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
