//! Where one cloud of a segmentation dataset comes from, and reading it whole: every point,
//! with the features the networks take. Each dataset implements [`CloudSource`] for its own
//! kind of cloud (a room folder, a scan, a file, a generated room); nothing is read until a
//! batch or an evaluation asks.

use std::fmt::Debug;
use std::path::PathBuf;
use std::sync::Arc;

use super::segmentation_batch::SegmentationCloud;
use crate::error::{PccnError, Result};

/// One cloud of a dataset, readable on demand.
pub trait CloudSource: Debug + Send + Sync {
    /// Reads every point (after any crop or cut), with the network's features. Errors name the
    /// file.
    fn read_points(&self) -> Result<SegmentationCloud>;

    /// The file that errors about the cloud name (`name` for a generated cloud).
    fn file(&self, name: &str) -> PathBuf;

    /// Why a cloud may come out empty, for the error that says it did ("holds no point (inside
    /// the crop)").
    fn empty_reason(&self) -> &'static str;

    /// The cloud's key in the dataset index: the same cloud has the same key in every run.
    fn index_key(&self, name: &str) -> String;

    /// A fingerprint of what the cloud is read from: it changes when the files (or the
    /// settings that shape the cloud) do, so the index counts the cloud again.
    fn fingerprint(&self) -> Result<u64>;
}

/// One cloud of a dataset split, as listed at start-up.
#[derive(Clone, Debug)]
pub struct CloudEntry {
    /// A name for reports and prediction files (no slashes).
    pub name: String,
    /// Where it comes from.
    pub source: Arc<dyn CloudSource>,
    /// Points (after any crop), from the index.
    pub points: u64,
    /// Points per class, from the index.
    pub histogram: Vec<u64>,
}

impl PartialEq for CloudEntry {
    /// The same cloud: the same name, index key and counts.
    fn eq(&self, other: &Self) -> bool {
        (&self.name, self.points, &self.histogram) == (&other.name, other.points, &other.histogram)
            && self.source.index_key(&self.name) == other.source.index_key(&other.name)
    }
}

impl CloudEntry {
    /// Reads the whole cloud.
    ///
    /// # Errors
    /// An unreadable file (named), a cloud left without points, or a NaN or infinite value the
    /// network would read (naming the point).
    pub fn read(&self) -> Result<SegmentationCloud> {
        read_cloud(self.source.as_ref(), &self.name)
    }
}

/// Reads `source` as the cloud `name`, checked: not empty, every value finite.
pub(crate) fn read_cloud(source: &dyn CloudSource, name: &str) -> Result<SegmentationCloud> {
    let mut cloud = source.read_points()?;
    cloud.name = name.to_string();
    if cloud.is_empty() {
        return Err(PccnError::format(source.file(name), source.empty_reason()));
    }
    // Points are counted as kept: after a crop (which drops non-finite positions) or a cut.
    if let Some(what) = cloud.first_non_finite() {
        return Err(PccnError::format(source.file(name), format!("cloud {name}: {what}; {}", super::finite_values::FINITE_ONLY)));
    }
    Ok(cloud)
}
