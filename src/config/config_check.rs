//! Checking the values of an experiment file: each failed check becomes a [`ConfigError`] that
//! points at the field's line and column in the file.

use std::path::Path;

use super::config_error::{ConfigError, DataHint, Location, locate};

/// The most layers (or blocks, or widths listed) a network may have; the shipped configs have at
/// most 16. A count from a damaged file must not size an allocation.
pub const MAX_LAYERS: usize = 1024;
/// The widest layer a network may have (the shipped configs: at most 2,048); one
/// `MAX_WIDTH x MAX_WIDTH` f32 weight is 1 GiB.
pub const MAX_WIDTH: usize = 16_384;

/// The file being checked: its path and text, to locate the fields that fail.
pub struct ConfigCheck<'a> {
    pub(crate) path: &'a Path,
    pub(crate) text: &'a str,
    /// Whether the dataset folder must be there ([`ConfigCheck::data_folder`]).
    pub(crate) data: bool,
}

impl ConfigCheck<'_> {
    /// Where the field `keys` (`["dataset", "root"]`) is written.
    pub fn at(&self, keys: &[&str]) -> Location {
        Location { path: self.path.to_path_buf(), line_col: locate(self.text, keys) }
    }

    /// An invalid value of `field`, located at `keys`.
    pub fn invalid(&self, keys: &[&str], field: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid { at: self.at(keys), field: field.to_string(), message: message.into() }
    }

    /// `Ok` when `ok`, else the field `keys` is invalid with `message`.
    pub fn require(&self, ok: bool, keys: &[&str], message: impl FnOnce() -> String) -> Result<(), ConfigError> {
        if ok { Ok(()) } else { Err(self.invalid(keys, &keys.join("."), message())) }
    }

    /// The layer count or width at `keys` is at least 1 and at most [`MAX_LAYERS`] (a field named
    /// `layers`) or [`MAX_WIDTH`].
    pub fn positive(&self, keys: &[&str], value: usize) -> Result<(), ConfigError> {
        self.require(value >= 1, keys, || format!("must be at least 1, got {value}"))?;
        let max = if keys.last() == Some(&"layers") { MAX_LAYERS } else { MAX_WIDTH };
        self.require(value <= max, keys, || format!("must be at most {max} (the largest network pccn builds), got {value}"))
    }

    /// The list of layer widths at `keys` has at least one entry, every entry at least 1, and
    /// is [bounded](Self::bounded_widths).
    pub fn widths(&self, keys: &[&str], widths: &[usize]) -> Result<(), ConfigError> {
        self.require(!widths.is_empty() && widths.iter().all(|v| *v >= 1), keys, || {
            format!("must list at least one positive width, got {widths:?}")
        })?;
        self.bounded_widths(keys, widths)
    }

    /// The list of widths at `keys` has at most [`MAX_LAYERS`] entries of at most [`MAX_WIDTH`].
    pub fn bounded_widths(&self, keys: &[&str], widths: &[usize]) -> Result<(), ConfigError> {
        self.require(widths.len() <= MAX_LAYERS && widths.iter().all(|v| *v <= MAX_WIDTH), keys, || {
            format!(
                "must list at most {MAX_LAYERS} widths of at most {MAX_WIDTH} (the largest network pccn builds), got {} up to {}",
                widths.len(),
                widths.iter().max().unwrap_or(&0)
            )
        })
    }

    /// The first of `problems` (`(field of the dataset, message)`), as an error.
    pub fn dataset_problems(&self, problems: Vec<(&'static str, String)>) -> Result<(), ConfigError> {
        match problems.into_iter().next() {
            Some((field, message)) => Err(self.invalid(&["dataset", field], &format!("dataset.{field}"), message)),
            None => Ok(()),
        }
    }

    /// Checks that the dataset folder `root` exists and `looks_right`, else says what layout
    /// was expected and where the data comes from.
    pub fn data_folder(
        &self,
        root: &Path,
        looks_right: impl Fn(&Path) -> bool,
        expected: &str,
        source_hint: &str,
    ) -> Result<(), ConfigError> {
        self.data_folder_at("root", root, looks_right, expected, source_hint)
    }

    /// [`Self::data_folder`] for a dataset whose folder is the field `dataset.<field>`.
    pub fn data_folder_at(
        &self,
        field: &str,
        root: &Path,
        looks_right: impl Fn(&Path) -> bool,
        expected: &str,
        source_hint: &str,
    ) -> Result<(), ConfigError> {
        let message = if !self.data {
            return Ok(());
        } else if !root.is_dir() {
            format!("the data folder {} does not exist", root.display())
        } else if !looks_right(root) {
            format!("the data folder {} does not hold the expected layout", root.display())
        } else {
            return Ok(());
        };
        Err(ConfigError::MissingData {
            at: self.at(&["dataset", field]),
            field: format!("dataset.{field}"),
            message,
            hint: Box::new(DataHint { expected: expected.into(), source_hint: source_hint.into() }),
        })
    }
}
