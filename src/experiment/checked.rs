//! The checked experiment: only a file that passed every check becomes an [`Experiment`].

use std::path::{Path, PathBuf};

use super::experiment_file::ExperimentFile;
use super::inheritance::resolve_bases;
use crate::config::{ClassWeights, ConfigCheck, ConfigError, FieldSetting, Location, LrSchedule, blank_some_wrappers, set_field};
use crate::device::DeviceChoice;
use crate::geometry::NeighborWindow;

/// Command-line overrides of the fields people change most. Applied before validation and
/// written into the copy of the experiment saved with the run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// `--device`
    pub device: Option<DeviceChoice>,
    /// `--devices`: data-parallel training on these.
    pub devices: Option<Vec<DeviceChoice>>,
    /// `--epochs`
    pub epochs: Option<usize>,
    /// `--output`: the run folder.
    pub output: Option<PathBuf>,
    /// `--data-root`: the dataset folder.
    pub data_root: Option<PathBuf>,
    /// `--set PATH=VALUE`: any field, applied in order after the others.
    pub set: Vec<FieldSetting>,
}

/// An experiment that passed validation; the only kind the trainer accepts.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    spec: ExperimentFile,
    path: PathBuf,
    bases: Vec<PathBuf>,
}

impl Experiment {
    /// Reads, parses, overrides and validates `path`.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self, ConfigError> {
        let bytes = std::fs::read(path).map_err(|error| ConfigError::Read { path: path.to_path_buf(), error })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            ConfigError::Parse {
                at: Location { path: path.to_path_buf(), line_col: Some(crate::io::line_column(e.as_bytes(), at)) },
                message: format!("not UTF-8 text (byte {:#04x})", e.as_bytes()[at]),
            }
        })?;
        Self::from_source(path, &text, overrides)
    }

    /// Parses and validates experiment text; `path` is only used in messages and to resolve
    /// relative folders (relative to the working directory, like every command-line path).
    pub fn from_source(path: &Path, text: &str, overrides: &Overrides) -> Result<Self, ConfigError> {
        Self::checked(path, text, overrides, true)
    }

    /// Reads, parses, overrides and validates `path` like [`Experiment::load`], except that the
    /// dataset folder need not exist: for what needs only the network (its size, benchmarks of
    /// it). Reading data through it fails with the reader's own error.
    pub fn load_without_data(path: &Path, overrides: &Overrides) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read { path: path.to_path_buf(), error })?;
        Self::checked(path, &text, overrides, false)
    }

    fn checked(path: &Path, text: &str, overrides: &Overrides, data: bool) -> Result<Self, ConfigError> {
        let resolved = resolve_bases(path, text)?;
        let text = resolved.text.as_str();
        // Optional fields are written bare (`output: "runs/a"`), not as `Some("runs/a")`.
        let parsed = parse_experiment(text).map_err(|e| ConfigError::Parse {
            at: Location { path: path.to_path_buf(), line_col: Some((e.span.start.line, e.span.start.col)) },
            message: e.code.to_string(),
        });
        let checker = ConfigCheck { path, text, data };
        let checked = parsed.and_then(|mut spec| {
            apply_overrides(&mut spec, overrides, &checker)?;
            checker.validate(&spec)?;
            Ok(spec)
        });
        let spec = checked.map_err(|e| with_bases(e, &resolved.bases))?;
        Ok(Experiment { spec, path: path.to_path_buf(), bases: resolved.bases })
    }

    /// The experiment files this one starts from (`base`), nearest first; empty when it has no
    /// base.
    pub fn bases(&self) -> &[PathBuf] {
        &self.bases
    }

    /// The validated values.
    pub fn spec(&self) -> &ExperimentFile {
        &self.spec
    }

    /// The devices training runs on: `devices`, or `device` alone when that is empty. The first
    /// holds the network and the optimiser and validates.
    pub fn training_devices(&self) -> Vec<DeviceChoice> {
        if self.spec.devices.is_empty() { vec![self.spec.device] } else { self.spec.devices.clone() }
    }

    /// The file it was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run folder: `output`, or `checkpoints/<name>`.
    pub fn run_dir(&self) -> PathBuf {
        self.spec.output.clone().unwrap_or_else(|| PathBuf::from("checkpoints").join(&self.spec.name))
    }

    /// Number of classes the dataset labels with.
    pub fn classes(&self) -> usize {
        self.spec.dataset.classes()
    }

    /// The experiment as run, overrides included, as RON.
    pub fn to_ron(&self) -> String {
        let text = spec_to_ron(&self.spec, ron::ser::PrettyConfig::new());
        format!("// The experiment as run (overrides included), written by pccn.\nExperiment{text}\n")
    }
}

/// `error` saying which bases the file starts from (a field it does not write comes from them,
/// and the error's line is that of the bracket the base's fields were added before).
fn with_bases(error: ConfigError, bases: &[PathBuf]) -> ConfigError {
    if bases.is_empty() {
        return error;
    }
    let from = bases.iter().map(|b| b.display().to_string()).collect::<Vec<_>>().join(", then ");
    let note = format!(" (this file starts from {from}: the fields it does not write are that file's)");
    match error {
        ConfigError::Parse { at, message } => ConfigError::Parse { at, message: message + &note },
        ConfigError::Invalid { at, field, message } => ConfigError::Invalid { at, field, message: message + &note },
        other @ (ConfigError::NotFound { .. } | ConfigError::Read { .. } | ConfigError::MissingData { .. }) => other,
    }
}

/// How experiment text is read: optional fields written bare (`output: "runs/a"`), and a dataset
/// whose payload is its own type written `Folder(root: ...)`, not `Folder((root: ...))`.
fn ron_options() -> ron::Options {
    use ron::extensions::Extensions;
    ron::Options::default().with_default_extension(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES)
}

/// Parses an experiment. Unwrapping newtype variants also unwraps `Some(...)`, so a struct
/// written `Some((axis: Y, ...))` (files and saved runs from before) has the wrapper blanked
/// first ([`blank_some_wrappers`]; positions in errors stay right).
fn parse_experiment(text: &str) -> Result<ExperimentFile, ron::error::SpannedError> {
    ron_options().from_str(&blank_some_wrappers(text))
}

/// The experiment as RON in the layout [`ron_options`] reads (newtype variants unwrapped),
/// without the `#![enable(...)]` line the serialiser writes for it.
fn spec_to_ron(spec: &ExperimentFile, layout: ron::ser::PrettyConfig) -> String {
    let layout = layout.extensions(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES);
    let text = ron::ser::to_string_pretty(spec, layout).expect("experiment serialises");
    text.lines().skip_while(|line| line.starts_with("#![")).collect::<Vec<_>>().join("\n")
}

/// Applies `--set` settings: the experiment written as RON, each value replaced in the text,
/// and the text parsed again, so a value is checked as if it were written in the file.
fn apply_settings(spec: &mut ExperimentFile, settings: &[FieldSetting], checker: &ConfigCheck) -> Result<(), ConfigError> {
    if settings.is_empty() {
        return Ok(());
    }
    let mut text = spec_to_ron(spec, ron::ser::PrettyConfig::new().compact_arrays(true).compact_structs(true));
    for setting in settings {
        let refused = |message: String| ConfigError::Invalid {
            at: Location { path: checker.path.to_path_buf(), line_col: None },
            field: setting.dotted(),
            message: format!("--set {}={}: {message}", setting.dotted(), setting.value),
        };
        text = set_field(&text, setting).map_err(refused)?;
        // Parse after each one, so an error names the setting that caused it.
        ron_options().from_str::<ExperimentFile>(&text).map_err(|e| refused(e.code.to_string()))?;
    }
    *spec = ron_options().from_str(&text).expect("checked just above");
    Ok(())
}

fn apply_overrides(spec: &mut ExperimentFile, o: &Overrides, checker: &ConfigCheck) -> Result<(), ConfigError> {
    if let Some(device) = o.device {
        spec.device = device;
    }
    if let Some(devices) = &o.devices {
        spec.devices = devices.clone();
    }
    if let Some(epochs) = o.epochs {
        spec.training.epochs = epochs;
    }
    if let Some(output) = &o.output {
        spec.output = Some(output.clone());
    }
    if let Some(data_root) = &o.data_root {
        spec.dataset.dataset_mut().set_root(data_root.clone()).map_err(|message| checker.invalid(&["dataset"], "dataset", message))?;
    }
    apply_settings(spec, &o.set, checker)
}

impl ConfigCheck<'_> {
    fn validate(&self, spec: &ExperimentFile) -> Result<(), ConfigError> {
        self.require(!spec.name.is_empty() && !spec.name.contains(['/', '\\']), &["name"], || {
            format!("must be a non-empty name without slashes, got {:?}", spec.name)
        })?;
        self.validate_training(spec)?;
        self.validate_neighbors(&spec.neighbors)?;
        if let Some((field, message)) = spec.augmentation.problem() {
            return Err(self.invalid(&["augmentation", field], &format!("augmentation.{field}"), message));
        }
        self.require(
            spec.dataset.task() == crate::config::Task::Segmentation || spec.training.class_weights == ClassWeights::Uniform,
            &["training", "class_weights"],
            || format!("are for segmentation; a {} experiment is trained without them", spec.dataset.task()),
        )?;
        let a = &spec.augmentation;
        let point_augmentation = a.rotate_up || a.scale != (1.0, 1.0) || a.jitter > 0.0 || a.dropout > 0.0 || a.stretch > 0.0;
        match spec.dataset.task() {
            crate::config::Task::Flow => self.require(!point_augmentation, &["augmentation"], || {
                "scene flow experiments take only shift_second_frame (rotation, scale, jitter and dropout are for single clouds)"
                    .to_string()
            })?,
            crate::config::Task::Segmentation | crate::config::Task::Classification => {
                self.require(a.shift_second_frame == 0.0, &["augmentation", "shift_second_frame"], || {
                    "is for scene flow experiments only".to_string()
                })?
            }
        }
        if let Some((field, message)) = spec.sampling.problem() {
            return Err(self.invalid(&["sampling", field], &format!("sampling.{field}"), message));
        }
        self.require(spec.dataset.task() == crate::config::Task::Segmentation || spec.sampling.is_default(), &["sampling"], || {
            format!("is for segmentation datasets; a {} dataset draws its points in its own section", spec.dataset.task())
        })?;
        self.validate_model(spec)?;
        spec.dataset.dataset().check(self)
    }

    fn validate_training(&self, spec: &ExperimentFile) -> Result<(), ConfigError> {
        let t = &spec.training;
        let key = |k: &'static str| ["training", k];
        self.require(t.epochs >= 1, &key("epochs"), || format!("must be at least 1, got {}", t.epochs))?;
        self.require(t.batch_size >= 1, &key("batch_size"), || format!("must be at least 1, got {}", t.batch_size))?;
        self.require(t.learning_rate.is_finite() && t.learning_rate > 0.0, &key("learning_rate"), || {
            format!("must be a positive number, got {}", t.learning_rate)
        })?;
        self.require(t.weight_decay.is_finite() && t.weight_decay >= 0.0, &key("weight_decay"), || {
            format!("must be zero or positive, got {}", t.weight_decay)
        })?;
        self.require(t.checkpoint_every >= 1, &key("checkpoint_every"), || format!("must be at least 1, got {}", t.checkpoint_every))?;
        let a = &t.adam;
        for (name, beta) in [("beta1", a.beta1), ("beta2", a.beta2)] {
            self.require((0.0..1.0).contains(&beta), &["training", "adam", name], || format!("must be in [0, 1), got {beta}"))?;
        }
        self.require(a.epsilon > 0.0 && a.epsilon.is_finite(), &["training", "adam", "epsilon"], || {
            format!("must be positive, got {}", a.epsilon)
        })?;
        match t.schedule {
            LrSchedule::Constant => {}
            LrSchedule::Step { every, gamma } => {
                self.require(every >= 1, &["training", "schedule", "every"], || format!("must be at least 1, got {every}"))?;
                self.require(gamma > 0.0 && gamma.is_finite(), &["training", "schedule", "gamma"], || {
                    format!("must be positive, got {gamma}")
                })?;
            }
            LrSchedule::Cosine { min_learning_rate } => {
                self.require((0.0..=t.learning_rate).contains(&min_learning_rate), &["training", "schedule", "min_learning_rate"], || {
                    format!("must be between 0 and learning_rate ({}), got {min_learning_rate}", t.learning_rate)
                })?;
            }
        }
        if let ClassWeights::Given(weights) = &t.class_weights {
            let classes = spec.dataset.classes();
            self.require(weights.len() == classes, &key("class_weights"), || {
                format!("gives {} weights but the dataset has {classes} classes", weights.len())
            })?;
            self.require(weights.iter().all(|w| w.is_finite() && *w >= 0.0), &key("class_weights"), || {
                format!("weights must be zero or positive, got {weights:?}")
            })?;
        }
        Ok(())
    }

    fn validate_neighbors(&self, window: &NeighborWindow) -> Result<(), ConfigError> {
        match *window {
            NeighborWindow::Knn { k } => self.require(k >= 1, &["neighbors", "k"], || format!("k must be at least 1, got {k}")),
            NeighborWindow::Radius { radius, max_neighbors } => {
                self.require(radius.is_finite() && radius > 0.0, &["neighbors", "radius"], || {
                    format!("must be a positive distance, got {radius}")
                })?;
                self.require(max_neighbors >= 1, &["neighbors", "max_neighbors"], || format!("must be at least 1, got {max_neighbors}"))
            }
        }
    }

    fn validate_model(&self, spec: &ExperimentFile) -> Result<(), ConfigError> {
        let model = &spec.model;
        let (model_task, data_task) = (model.task(), spec.dataset.task());
        self.require(model_task == data_task, &["model"], || {
            format!("{} is a {model_task} network but the dataset is a {data_task} dataset", model.name())
        })?;
        if let crate::models::ModelSpec::PointNet(pointnet) = model {
            pointnet.check_batch(self, spec.training.batch_size)?;
        }
        model.check(self)
    }
}
