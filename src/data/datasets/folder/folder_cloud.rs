//! One file of a folder dataset as a cloud: its fields read by the point-file readers, the
//! label field mapped to classes (the ignore label to [`IGNORE_LABEL`]), the recipe applied.

use std::path::PathBuf;

use crate::data::cloud_index::file_fingerprint;
use crate::data::cloud_source::CloudSource;
use crate::data::point_recipe::PointRecipe;
use crate::data::segmentation_batch::{IGNORE_LABEL, SegmentationCloud};
use crate::data::segmentation_splits::absolute;
use crate::error::{PccnError, Result};
use crate::io::{PointFormat, ReadOptions, read_point_file};

/// One file of a folder dataset, and how to read it.
#[derive(Clone, Debug, PartialEq)]
pub struct FolderCloud {
    /// The file.
    pub path: PathBuf,
    /// How its fields are read.
    pub format: Option<PointFormat>,
    /// Column names for npy and header-less text.
    pub columns: Option<Vec<String>>,
    /// Its features.
    pub recipe: PointRecipe,
    /// The label field.
    pub label: String,
    /// Number of classes.
    pub classes: usize,
    /// The label that marks unlabelled points.
    pub ignore_label: Option<u32>,
}

impl FolderCloud {
    /// The read options of the file.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions { format: self.format, columns: self.columns.clone() }
    }

    /// Reads the file: every point with its features and class ([`IGNORE_LABEL`] for the
    /// ignore label). Errors name the file, and the row of a label that is not a class.
    pub fn read(&self, name: &str) -> Result<SegmentationCloud> {
        let table = read_point_file(&self.path, &self.read_options())?;
        // The readers drop CloudCompare's `scalar_` prefix: `scalar_label` is read as `label`.
        let lower = self.label.to_lowercase();
        let label = [self.label.as_str(), lower.as_str(), lower.strip_prefix("scalar_").unwrap_or(&lower)]
            .into_iter()
            .find(|name| table.has(name))
            .unwrap_or(&self.label);
        if !table.has(label) {
            return Err(PccnError::format(
                &self.path,
                format!("has no label field `{}` (its fields: {}); set dataset.label", self.label, table.names().join(", ")),
            ));
        }
        let mut labels = table.labels(label)?;
        for (row, label) in labels.iter_mut().enumerate() {
            if Some(*label) == self.ignore_label {
                *label = IGNORE_LABEL;
            } else if *label as usize >= self.classes {
                return Err(PccnError::format(
                    &self.path,
                    format!(
                        "point {row}: label {label} is not a class (dataset.classes names {}{})",
                        self.classes,
                        match self.ignore_label {
                            Some(l) => format!(", ignore_label is {l}"),
                            None => String::new(),
                        }
                    ),
                ));
            }
        }
        let (mut cloud, _) = self.recipe.from_table(&table, Some(labels))?;
        cloud.name = name.to_string();
        Ok(cloud)
    }

    /// The fingerprint of the file and of everything that changes what is counted.
    pub fn fingerprint(&self) -> Result<u64> {
        let recipe = format!(
            "folder {:?} {:?} {:?} {} {} {:?}",
            self.format, self.columns, self.recipe, self.label, self.classes, self.ignore_label
        );
        file_fingerprint(&[&self.path], &recipe)
    }
}

impl CloudSource for FolderCloud {
    fn read_points(&self) -> Result<SegmentationCloud> {
        self.read("")
    }

    fn file(&self, _name: &str) -> PathBuf {
        self.path.clone()
    }

    fn empty_reason(&self) -> &'static str {
        "holds no point (inside the crop)"
    }

    fn index_key(&self, _name: &str) -> String {
        absolute(&self.path).display().to_string()
    }

    fn fingerprint(&self) -> Result<u64> {
        FolderCloud::fingerprint(self)
    }
}
