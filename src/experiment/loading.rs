//! What an experiment loads for its task: the listed clouds of a segmentation dataset, the
//! pairs of a flow dataset, the sampled shapes of a classification dataset, and what
//! `--dry-run` says of them. Each refuses a dataset of another task, naming the file.

use super::checked::Experiment;
use crate::data::{FlowSplits, SegmentationCloud, SegmentationSplits, ShapeSplits, Split, TaskData, as_cloud};
use crate::error::{PccnError, Result};

/// Lists the clouds of `experiment`'s segmentation dataset: stats its files and reads the
/// dataset index, counting (reading) only the clouds the index does not know yet.
pub fn list_segmentation(experiment: &Experiment) -> Result<SegmentationSplits> {
    match experiment.spec().dataset.data() {
        TaskData::Segmentation(dataset) => dataset.list(),
        other @ (TaskData::Classification(_) | TaskData::Flow(_)) => Err(PccnError::Unsupported(format!(
            "{}: a {} dataset is not a segmentation dataset",
            experiment.path().display(),
            other.task()
        ))),
    }
}

/// Lists the experiment's pairs (see the dataset's [`FlowData::list`](crate::data::FlowData::list)).
pub fn load_flow(experiment: &Experiment) -> Result<FlowSplits> {
    match experiment.spec().dataset.data() {
        TaskData::Flow(dataset) => dataset.list(experiment.spec().neighbors, experiment.spec().training.seed),
        other @ (TaskData::Segmentation(_) | TaskData::Classification(_)) => {
            Err(PccnError::Unsupported(format!("{}: a {} experiment, not a scene-flow one", experiment.path().display(), other.task())))
        }
    }
}

/// Loads the experiment's shapes (ModelNet or a shape folder): `train_samples` samplings of
/// every training shape, `test_samples` of every test shape.
pub fn load_shapes(experiment: &Experiment) -> Result<ShapeSplits> {
    let seed = experiment.spec().training.seed;
    let dataset = match experiment.spec().dataset.data() {
        TaskData::Classification(dataset) => dataset,
        other @ (TaskData::Segmentation(_) | TaskData::Flow(_)) => {
            return Err(PccnError::Unsupported(format!(
                "{}: a {} experiment, not a shape-classification one",
                experiment.path().display(),
                other.task()
            )));
        }
    };
    let (train_samples, test_samples) = dataset.samplings();
    let load = |split: &str, samples: usize, salt: u64| -> Result<(Vec<SegmentationCloud>, Vec<String>)> {
        let mut clouds = Vec::new();
        let mut names = Vec::new();
        for s in 0..samples {
            let loaded = dataset.load_split(split, seed ^ salt ^ (s as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03))?;
            names = loaded.class_names;
            clouds.extend(loaded.clouds.into_iter().map(|c| as_cloud(c, s)));
        }
        Ok((clouds, names))
    };
    let (train, class_names) = load("train", train_samples, 1)?;
    let (test, _) = load("test", test_samples, 2)?;
    if train.is_empty() || test.is_empty() {
        return Err(PccnError::format(dataset.root(), "needs shapes in both the train and the test split"));
    }
    Ok(ShapeSplits { train, test, class_names })
}

/// What an experiment would load: clouds, points and the class histogram per split. A real
/// dataset's files are each read once, into the dataset index, so the first unreadable one is
/// reported (as an error); later runs read the index only.
pub fn describe_dataset(experiment: &Experiment) -> Result<String> {
    let header = format!("{}: {}\n", experiment.path().display(), experiment.spec().name);
    let body = match experiment.spec().dataset.data() {
        TaskData::Segmentation(dataset) => describe_segmentation(&dataset.list()?),
        TaskData::Classification(dataset) => dataset.describe()?,
        TaskData::Flow(dataset) => dataset.describe()?,
    };
    Ok(header + &body)
}

fn describe_segmentation(dataset: &SegmentationSplits) -> String {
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
