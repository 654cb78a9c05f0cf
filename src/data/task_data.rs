//! What a dataset offers, whatever it is: the [`DatasetConfig`] every one implements and the
//! interface of its task ([`SegmentationData`], [`ShapeData`] or [`FlowData`]). The datasets
//! themselves live in `datasets/`, one folder each, above this file.

use std::path::{Path, PathBuf};

use super::flow_splits::FlowSplits;
use super::point_recipe::PointRecipe;
use super::segmentation_splits::SegmentationSplits;
use super::shape_splits::ShapeSet;
use crate::config::{ConfigCheck, ConfigError, Task};
use crate::error::Result;
use crate::geometry::NeighborWindow;
use crate::viz::PictureStyle;

/// The `dataset` section of an experiment file, whatever the dataset: its task's interface,
/// its checks and its folder. (Not an indexed source of items, as burn's `Dataset` is: the
/// splits that [`SegmentationData::list`] and the others return are.)
pub trait DatasetConfig {
    /// Its data, as the interface of its task.
    fn data(&self) -> TaskData<'_>;

    /// Checks its values and that its data folder holds the expected layout (nothing is read
    /// beyond a folder listing); errors locate the field in the experiment file.
    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError>;

    /// `--data-root`: reads from `root` instead; `Err` says why the dataset has no folder.
    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String>;
}

/// A dataset's data through its task's interface.
pub enum TaskData<'a> {
    /// A class per point.
    Segmentation(&'a dyn SegmentationData),
    /// A class per shape.
    Classification(&'a dyn ShapeData),
    /// Motion per point between two frames.
    Flow(&'a dyn FlowData),
}

impl TaskData<'_> {
    /// The task.
    pub fn task(&self) -> Task {
        match self {
            TaskData::Segmentation(_) => Task::Segmentation,
            TaskData::Classification(_) => Task::Classification,
            TaskData::Flow(_) => Task::Flow,
        }
    }
}

/// A dataset of clouds labelled per point.
pub trait SegmentationData {
    /// Class names, in label order.
    fn class_names(&self) -> Vec<String>;

    /// How a cloud's points become the network's input.
    fn recipe(&self) -> PointRecipe;

    /// How prediction files are coloured.
    fn picture_style(&self) -> PictureStyle;

    /// Lists the clouds of every split (not read: counts come from the dataset index, which
    /// reads only the clouds it does not know yet).
    fn list(&self) -> Result<SegmentationSplits>;
}

/// A dataset of shapes labelled with one class each.
pub trait ShapeData {
    /// Classes, when fixed by the dataset (0: counted from the class folders when loaded).
    fn class_count(&self) -> usize;

    /// Class names, in label order (reads the class folders).
    fn class_names(&self) -> Result<Vec<String>>;

    /// Points sampled per shape.
    fn points(&self) -> usize;

    /// Independent samplings of every training shape and of every test shape.
    fn samplings(&self) -> (usize, usize);

    /// The folder reported when a split is empty.
    fn root(&self) -> &Path;

    /// Every shape of `split` (`"train"` or `"test"`), sampled with `seed`.
    fn load_split(&self, split: &str, seed: u64) -> Result<ShapeSet>;

    /// Shapes per class, for `--dry-run` (reads every file once).
    fn describe(&self) -> Result<String>;
}

/// A dataset of frame pairs with the motion of every point of the first frame.
pub trait FlowData {
    /// Lists the training and test pairs (reads only what the listing needs: calibration and
    /// poses), to be subsampled with `seed` and searched in `window` when read.
    fn list(&self, window: NeighborWindow, seed: u64) -> Result<FlowSplits>;

    /// Pairs and points, for `--dry-run` (reads every pair once).
    fn describe(&self) -> Result<String>;
}
