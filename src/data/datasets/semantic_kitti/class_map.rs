//! The class maps that turn SemanticKITTI's raw ids into training classes: the benchmark's 19
//! classes or the paper's 7.

use serde::{Deserialize, Serialize};

use crate::data::segmentation_batch::IGNORE_LABEL;

/// The class maps shipped for driving scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum DrivingClassMap {
    /// The 19 classes of the SemanticKITTI benchmark, with its ignore label.
    #[default]
    SemanticKitti19,
    /// The paper's 7 classes: vehicle, bicyclist, pedestrian, motorcycle, animal, background, road.
    Paper7,
}

impl DrivingClassMap {
    /// The raw-id map.
    pub fn class_map(self) -> ClassMap {
        match self {
            DrivingClassMap::SemanticKitti19 => ClassMap::semantic_kitti_19(),
            DrivingClassMap::Paper7 => ClassMap::paper_7(),
        }
    }
}

/// A map from raw SemanticKITTI ids to training classes.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassMap {
    /// Class names, in label order.
    pub names: Vec<&'static str>,
    /// `(raw id, class)`; raw ids not listed map to [`IGNORE_LABEL`].
    pub entries: Vec<(u16, u32)>,
}

impl ClassMap {
    /// The class of a raw id, or [`IGNORE_LABEL`].
    pub fn class_of(&self, raw: u16) -> u32 {
        self.entries.iter().find(|(r, _)| *r == raw).map_or(IGNORE_LABEL, |&(_, c)| c)
    }

    /// Classes of a scan's raw ids.
    pub fn apply(&self, raw: &[u16]) -> Vec<u32> {
        let mut table = vec![IGNORE_LABEL; 1 << 16];
        for &(r, c) in &self.entries {
            table[r as usize] = c;
        }
        raw.iter().map(|&r| table[r as usize]).collect()
    }

    /// The 19 classes of the SemanticKITTI single-scan benchmark (its `learning_map`, moving
    /// classes merged into their static ones); unlabeled (0), outlier (1), other-structure (52)
    /// and other-object (99) are ignored.
    pub fn semantic_kitti_19() -> Self {
        let names = vec![
            "car",
            "bicycle",
            "motorcycle",
            "truck",
            "other-vehicle",
            "person",
            "bicyclist",
            "motorcyclist",
            "road",
            "parking",
            "sidewalk",
            "other-ground",
            "building",
            "fence",
            "vegetation",
            "trunk",
            "terrain",
            "pole",
            "traffic-sign",
        ];
        let entries = vec![
            (10, 0),
            (11, 1),
            (13, 4),
            (15, 2),
            (16, 4),
            (18, 3),
            (20, 4),
            (30, 5),
            (31, 6),
            (32, 7),
            (40, 8),
            (44, 9),
            (48, 10),
            (49, 11),
            (50, 12),
            (51, 13),
            (60, 8),
            (70, 14),
            (71, 15),
            (72, 16),
            (80, 17),
            (81, 18),
            (252, 0),
            (253, 6),
            (254, 5),
            (255, 7),
            (256, 4),
            (257, 4),
            (258, 3),
            (259, 4),
        ];
        ClassMap { names, entries }
    }

    /// The paper's 7 driving classes on SemanticKITTI ids: vehicle (cars, trucks, buses,
    /// trains, other vehicles, moving or not), bicyclist (bicycles and their riders), pedestrian,
    /// motorcycle (motorcycles and their riders), animal (SemanticKITTI has no such class, so
    /// it stays empty), background (everything else that is labelled), road (road, lane
    /// markings, parking). Unlabeled (0) and outliers (1) are ignored.
    pub fn paper_7() -> Self {
        let names = vec!["vehicle", "bicyclist", "pedestrian", "motorcycle", "animal", "background", "road"];
        let (vehicle, bicyclist, pedestrian, motorcycle, background, road) = (0, 1, 2, 3, 5, 6);
        let mut entries = vec![
            (10, vehicle),
            (13, vehicle),
            (16, vehicle),
            (18, vehicle),
            (20, vehicle),
            (252, vehicle),
            (256, vehicle),
            (257, vehicle),
            (258, vehicle),
            (259, vehicle),
            (11, bicyclist),
            (31, bicyclist),
            (253, bicyclist),
            (30, pedestrian),
            (254, pedestrian),
            (15, motorcycle),
            (32, motorcycle),
            (255, motorcycle),
            (40, road),
            (44, road),
            (60, road),
        ];
        for raw in [48, 49, 50, 51, 52, 70, 71, 72, 80, 81, 99] {
            entries.push((raw, background));
        }
        ClassMap { names, entries }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_maps_cover_their_classes_once() {
        for map in [ClassMap::semantic_kitti_19(), ClassMap::paper_7()] {
            let mut raws: Vec<u16> = map.entries.iter().map(|e| e.0).collect();
            raws.sort();
            raws.dedup();
            assert_eq!(raws.len(), map.entries.len(), "a raw id listed twice");
            assert!(map.entries.iter().all(|&(_, c)| (c as usize) < map.names.len()));
            assert_eq!(map.class_of(0), IGNORE_LABEL);
        }
        assert_eq!(ClassMap::semantic_kitti_19().apply(&[10, 252, 60, 99]), vec![0, 0, 8, IGNORE_LABEL]);
        assert_eq!(ClassMap::paper_7().apply(&[31, 15, 40, 70]), vec![1, 3, 6, 5]);
    }
}
