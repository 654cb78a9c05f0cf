//! The clouds of a segmentation experiment, listed (not read): training, validation and test
//! entries with their point counts and class histograms from the dataset index.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::cloud_index::{CloudIndex, IndexRequest, histogram_of};
use super::cloud_source::{CloudEntry, CloudSource, read_cloud};
use super::splits::Split;
use crate::error::Result;

/// The listed clouds of a segmentation dataset.
#[derive(Clone, Debug)]
pub struct SegmentationSplits {
    /// Training clouds.
    pub train: Vec<CloudEntry>,
    /// Validation clouds (never the test clouds).
    pub val: Vec<CloudEntry>,
    /// Test clouds.
    pub test: Vec<CloudEntry>,
    /// A second way of scoring the test split (the paper's: a few scans of each snippet), whose
    /// metrics `pccn-eval` reports beside those of every test cloud.
    pub test_protocol: Option<TestProtocol>,
    /// Class names, in label order.
    pub class_names: Vec<String>,
    /// Features per point.
    pub feature_dim: usize,
}

/// A subset of the test clouds scored on its own, beside every test cloud.
#[derive(Clone, Debug, PartialEq)]
pub struct TestProtocol {
    /// What the subset is, for the report.
    pub description: String,
    /// Indices into the test clouds, increasing.
    pub clouds: Vec<usize>,
}

impl SegmentationSplits {
    /// The clouds of `split`.
    pub fn get(&self, split: Split) -> &[CloudEntry] {
        match split {
            Split::Train => &self.train,
            Split::Val => &self.val,
            Split::Test => &self.test,
        }
    }

    /// Points per class over the clouds of `split`.
    pub fn histogram(&self, split: Split) -> Vec<u64> {
        let mut total = vec![0u64; self.class_names.len()];
        for entry in self.get(split) {
            for (t, h) in total.iter_mut().zip(&entry.histogram) {
                *t += h;
            }
        }
        total
    }
}

/// The index entries of `sources`, counting (reading) the ones the index lacks.
pub(crate) fn index_entries(
    index: &mut CloudIndex,
    sources: Vec<(String, Arc<dyn CloudSource>)>,
    classes: usize,
) -> Result<Vec<CloudEntry>> {
    let mut requests = Vec::with_capacity(sources.len());
    for (name, source) in &sources {
        let count = move || -> Result<(u64, Vec<u64>)> {
            let cloud = read_cloud(source.as_ref(), name)?;
            Ok((cloud.len() as u64, histogram_of(&cloud.labels, classes)))
        };
        requests.push(IndexRequest { key: source.index_key(name), fingerprint: source.fingerprint()?, count });
    }
    let found = index.resolve(requests)?;
    Ok(sources
        .into_iter()
        .zip(found)
        .map(|((name, source), e)| CloudEntry { name, source, points: e.points, histogram: e.histogram })
        .collect())
}

/// `path` made absolute (as it is, where that fails): the index keys of files.
pub(crate) fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}
