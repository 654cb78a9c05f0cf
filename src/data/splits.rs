//! The parts of a dataset (training, validation, test) and what an experiment would load.

use serde::{Deserialize, Serialize};

use std::path::Path;

use super::off_mesh::read_off;
use super::scene_flow::{FLOW_DEPTH_LIMIT, read_flow_pair};
use super::segmentation_dataset::{SegmentationDataset, list_segmentation};
use crate::config::{DatasetSpec, Experiment};
use crate::error::Result;
use crate::io::sorted_entries;

/// Which part of a dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// What the model is fitted on.
    Train,
    /// What is scored after every epoch (and picks the best checkpoint).
    Val,
    /// Held out for the final report.
    #[default]
    Test,
}

/// What an experiment would load: clouds, points and the class histogram per split. A real
/// dataset's files are each read once, into the dataset index, so the first unreadable one is
/// reported (as an error); later runs read the index only.
pub fn describe_dataset(experiment: &Experiment) -> Result<String> {
    let header = format!("{}: {}\n", experiment.path().display(), experiment.spec().name);
    let body = match &experiment.spec().dataset {
        DatasetSpec::SyntheticRooms { .. } | DatasetSpec::S3dis { .. } | DatasetSpec::SemanticKitti { .. } | DatasetSpec::Folder(_) => {
            describe_segmentation(&list_segmentation(experiment)?)
        }
        DatasetSpec::ModelNet40 { root, .. } => describe_modelnet(root)?,
        DatasetSpec::ShapeFolder(shapes) => shapes.describe()?,
        DatasetSpec::SceneFlow { root, .. } => describe_scene_flow(root)?,
    };
    Ok(header + &body)
}

fn describe_segmentation(dataset: &SegmentationDataset) -> String {
    let mut out = format!("{} features per point\n", dataset.feature_dim);
    for split in [Split::Train, Split::Val, Split::Test] {
        let clouds = dataset.get(split);
        let points: u64 = clouds.iter().map(|c| c.points).sum();
        out += &format!("{split:?}: {} clouds, {points} points\n", clouds.len());
        out += &histogram_lines(&dataset.class_names, &dataset.histogram(split), None);
    }
    out
}

fn histogram_lines(names: &[impl AsRef<str>], counts: &[u64], ignored: Option<u64>) -> String {
    let mut out: String = names.iter().zip(counts).map(|(name, count)| format!("  {:<14} {count}\n", name.as_ref())).collect();
    if let Some(ignored) = ignored {
        out += &format!("  {:<14} {ignored}\n", "(ignored)");
    }
    out
}

fn describe_modelnet(root: &Path) -> Result<String> {
    let mut out = String::new();
    for class in sorted_entries(root)?.into_iter().filter(|p| p.is_dir()) {
        let mut counts = Vec::new();
        for split in ["train", "test"] {
            let dir = class.join(split);
            let mut meshes = 0;
            if dir.is_dir() {
                for file in sorted_entries(&dir)?.into_iter().filter(|p| p.extension().is_some_and(|e| e == "off")) {
                    read_off(&file)?;
                    meshes += 1;
                }
            }
            counts.push(meshes);
        }
        let name = class.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        out += &format!("  {name:<14} train {:>5}  test {:>5}\n", counts[0], counts[1]);
    }
    Ok(out)
}

fn describe_scene_flow(root: &Path) -> Result<String> {
    let (mut pairs, mut points) = (0usize, 0usize);
    for dir in sorted_entries(root)?.into_iter().filter(|p| p.join("pc1.npy").is_file()) {
        points += read_flow_pair(&dir)?.len();
        pairs += 1;
    }
    Ok(format!("{pairs} pairs, {points} points within {FLOW_DEPTH_LIMIT} m\n"))
}

/// `take` distinct indices of `0..n` drawn from `seed` (all of them, in order, when `take >= n`).
pub(crate) fn sample_indices(n: usize, take: usize, seed: u64) -> Vec<usize> {
    if take >= n {
        return (0..n).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = crate::rng::SplitMix64::new(seed);
    for i in 0..take {
        order.swap(i, i + rng.below(n - i));
    }
    order.truncate(take);
    order
}

