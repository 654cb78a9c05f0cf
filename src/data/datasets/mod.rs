//! The datasets an experiment can name, one folder each: its RON payload, its checks, how its
//! files become splits, how one cloud (or pair, or shape) is read and what `--dry-run` says of
//! it. [`DatasetSpec`] is the only match on datasets, and it only delegates.
//!
//! Adding a dataset: a folder here with a payload type implementing
//! [`DatasetConfig`](super::DatasetConfig) and one of [`SegmentationData`](super::SegmentationData),
//! [`ShapeData`](super::ShapeData) or [`FlowData`](super::FlowData), plus one variant and one
//! arm in each of the two matches below (`docs/adding-a-dataset.md` walks through one).

pub(crate) mod folder;
pub(crate) mod lidar_flow;
pub(crate) mod modelnet40;
pub(crate) mod s3dis;
pub(crate) mod scene_flow;
pub(crate) mod semantic_kitti;
pub(crate) mod shape_folder;
pub(crate) mod synthetic;

use serde::{Deserialize, Serialize};

use super::point_recipe::PointRecipe;
use super::task_data::{DatasetConfig, TaskData};
use crate::config::Task;
use crate::viz::PictureStyle;

/// The dataset of an experiment, written by its name and its fields:
/// `S3dis(root: "...", test_area: 5)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum DatasetSpec {
    /// Procedurally generated indoor rooms in the S3DIS class set: needs no download.
    SyntheticRooms(synthetic::SyntheticRoomsDataset),
    /// Stanford 3D Indoor Spaces, `Stanford3dDataset_v1.2_Aligned_Version`.
    S3dis(s3dis::S3disDataset),
    /// SemanticKITTI: `sequences/NN/{velodyne,labels}`.
    SemanticKitti(semantic_kitti::SemanticKittiDataset),
    /// ModelNet40 (or ModelNet10) meshes, `<class>/{train,test}/*.off`.
    ModelNet40(modelnet40::ModelNet40Dataset),
    /// The user's own labelled point files: `ROOT/train`, `ROOT/val`, `ROOT/test`.
    Folder(folder::FolderDataset),
    /// The user's own shapes for classification: a folder per class under `train/` and `test/`.
    ShapeFolder(shape_folder::ShapeFolderDataset),
    /// Scene flow pairs as preprocessed by HPLFlowNet, `<id>/pc1.npy` and `pc2.npy`.
    SceneFlow(scene_flow::SceneFlowDataset),
    /// Consecutive lidar sweeps of KITTI tracking and SemanticKITTI sequences, with ground-truth
    /// flow from the poses (and tracklets).
    LidarFlow(lidar_flow::LidarFlowDataset),
}

impl DatasetSpec {
    /// The dataset behind the variant.
    pub fn dataset(&self) -> &dyn DatasetConfig {
        match self {
            DatasetSpec::SyntheticRooms(d) => d,
            DatasetSpec::S3dis(d) => d,
            DatasetSpec::SemanticKitti(d) => d,
            DatasetSpec::ModelNet40(d) => d,
            DatasetSpec::Folder(d) => d,
            DatasetSpec::ShapeFolder(d) => d,
            DatasetSpec::SceneFlow(d) => d,
            DatasetSpec::LidarFlow(d) => d,
        }
    }

    /// The dataset behind the variant, to change.
    pub fn dataset_mut(&mut self) -> &mut dyn DatasetConfig {
        match self {
            DatasetSpec::SyntheticRooms(d) => d,
            DatasetSpec::S3dis(d) => d,
            DatasetSpec::SemanticKitti(d) => d,
            DatasetSpec::ModelNet40(d) => d,
            DatasetSpec::Folder(d) => d,
            DatasetSpec::ShapeFolder(d) => d,
            DatasetSpec::SceneFlow(d) => d,
            DatasetSpec::LidarFlow(d) => d,
        }
    }

    /// What the dataset's labels are for.
    pub fn task(&self) -> Task {
        self.dataset().data().task()
    }

    /// The dataset's data as its task's interface.
    pub fn data(&self) -> TaskData<'_> {
        self.dataset().data()
    }

    /// How a segmentation dataset's points become the network's input; `None` for the other
    /// tasks' datasets.
    pub fn recipe(&self) -> Option<PointRecipe> {
        match self.data() {
            TaskData::Segmentation(dataset) => Some(dataset.recipe()),
            TaskData::Classification(_) | TaskData::Flow(_) => None,
        }
    }

    /// How prediction files are coloured (the indoor colours for a dataset that is not
    /// segmented).
    pub fn picture_style(&self) -> PictureStyle {
        match self.data() {
            TaskData::Segmentation(dataset) => dataset.picture_style(),
            TaskData::Classification(_) | TaskData::Flow(_) => PictureStyle::Indoor,
        }
    }

    /// Classes the labels name (0 for flow, and for a shape folder until its folders are read).
    pub fn classes(&self) -> usize {
        match self.data() {
            TaskData::Segmentation(d) => d.class_names().len(),
            TaskData::Classification(d) => d.class_count(),
            TaskData::Flow(_) => 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> DatasetSpec {
        use ron::extensions::Extensions;
        let options = ron::Options::default().with_default_extension(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES);
        options.from_str(text).unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    #[test]
    fn every_dataset_is_written_by_its_name_and_fields_and_knows_its_task() {
        let cases = [
            ("SyntheticRooms(train_rooms: 1, val_rooms: 1, test_rooms: 1, points_per_room: 64, seed: 1)", Task::Segmentation, 13),
            ("S3dis(root: \"a\", test_area_cut: (axis: Y, train_fraction: 0.5))", Task::Segmentation, 13),
            ("SemanticKitti(root: \"a\", class_map: Paper7, crop: PaperCrop)", Task::Segmentation, 7),
            ("ModelNet40(root: \"a\")", Task::Classification, 40),
            ("Folder(root: \"a\", features: [Xyz], classes: [\"x\", \"y\", \"z\"])", Task::Segmentation, 3),
            ("ShapeFolder(root: \"a\")", Task::Classification, 0),
            ("SceneFlow(root: \"a\", test_pairs: 1)", Task::Flow, 0),
            ("LidarFlow(kitti_tracking: \"a\", train: [(source: KittiTracking, sequence: \"0001\", last: 1)], test: [])", Task::Flow, 0),
        ];
        for (text, task, classes) in cases {
            let dataset = parse(text);
            assert_eq!((dataset.task(), dataset.classes()), (task, classes), "{text}");
            // Written back the same way: `Name(field: ...)`, never `Name((...))`.
            let layout = ron::ser::PrettyConfig::new().extensions(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES);
            let written = ron::ser::to_string_pretty(&dataset, layout).unwrap();
            let body = written.lines().skip_while(|l| l.starts_with("#![")).collect::<Vec<_>>().join("\n");
            assert!(!body.contains("((") && body.starts_with(text.split('(').next().unwrap()), "{body}");
            assert_eq!(parse(&body), dataset);
        }
    }

    #[test]
    fn a_misspelt_field_is_refused_with_its_name() {
        use ron::extensions::Extensions;
        let options = ron::Options::default().with_default_extension(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES);
        let error = options.from_str::<DatasetSpec>("S3dis(root: \"a\", test_aera: 5)").unwrap_err().to_string();
        assert!(error.contains("test_aera"), "{error}");
    }
}
