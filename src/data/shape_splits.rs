//! Shapes labelled with one class each (ModelNet's, a shape folder's), and a classification
//! experiment's training and test sets of them.
//!
//! A shape is held as a [`SegmentationCloud`] whose every point carries the shape's class: the
//! same batching, neighbourhoods and augmentation serve both tasks, and the class of cloud `c`
//! is `labels[0]`.

use super::segmentation_batch::SegmentationCloud;
use super::splits::Split;

/// Features per point of a shape: its normalised x, y, z.
pub const SHAPE_FEATURES: usize = 3;

/// One shape: `[points, 3]` on its surface and its class.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassifiedShape {
    /// The mesh file name without extension (`desk_0001`).
    pub name: String,
    /// `[points, 3]`, centred, farthest point at distance 1.
    pub positions: Vec<f32>,
    /// Index into the dataset's class names.
    pub class: u32,
}

/// The shapes of one split and the class names.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeSet {
    /// Class names, alphabetical (the folder names).
    pub class_names: Vec<String>,
    /// The shapes, class by class, files in name order.
    pub clouds: Vec<ClassifiedShape>,
}

/// The shapes of a classification experiment.
#[derive(Clone, Debug)]
pub struct ShapeSplits {
    /// Training shapes (every sampling of every training mesh).
    pub train: Vec<SegmentationCloud>,
    /// Test shapes.
    pub test: Vec<SegmentationCloud>,
    /// Class names, alphabetical (the folder names).
    pub class_names: Vec<String>,
}

impl ShapeSplits {
    /// The shapes of `split` (validation has none: ModelNet ships train and test only).
    pub fn get(&self, split: Split) -> &[SegmentationCloud] {
        match split {
            Split::Train => &self.train,
            Split::Val => &[],
            Split::Test => &self.test,
        }
    }
}

/// The class of every shape.
pub fn shape_classes(shapes: &[SegmentationCloud]) -> Vec<u32> {
    shapes.iter().map(|s| s.labels.first().copied().unwrap_or(0)).collect()
}

/// Sampling `sampling` of a shape as a cloud whose every point carries its class.
pub(crate) fn as_cloud(shape: ClassifiedShape, sampling: usize) -> SegmentationCloud {
    let n = shape.positions.len() / 3;
    SegmentationCloud {
        name: if sampling == 0 { shape.name } else { format!("{}_s{sampling}", shape.name) },
        features: shape.positions.clone(),
        positions: shape.positions,
        feature_dim: SHAPE_FEATURES,
        xyz_feature_origin: Some([0.0; 3]),
        labels: vec![shape.class; n],
    }
}
