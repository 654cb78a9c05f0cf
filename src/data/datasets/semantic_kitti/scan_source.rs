//! One SemanticKITTI scan and its labels as a cloud of the dataset: `x, y, z, intensity` in the
//! sensor frame, inside the crop, raw ids mapped to classes.

use std::path::PathBuf;

use super::class_map::DrivingClassMap;
use super::scan_file::read_scan;
use crate::config::CropBox;
use crate::data::cloud_index::file_fingerprint;
use crate::data::cloud_source::CloudSource;
use crate::data::point_recipe::{PointRecipe, RawPoints};
use crate::data::segmentation_batch::SegmentationCloud;
use crate::data::segmentation_splits::absolute;
use crate::error::Result;

/// Features per point of a lidar scan: `x, y, z, intensity` in the sensor frame.
pub const SCAN_FEATURES: usize = 4;

/// A SemanticKITTI scan and its labels.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarScanSource {
    /// `velodyne/NNNNNN.bin`
    pub velodyne: PathBuf,
    /// `labels/NNNNNN.label`
    pub label: PathBuf,
    /// Raw ids to classes.
    pub class_map: DrivingClassMap,
    /// Points kept.
    pub crop: Option<CropBox>,
}

impl CloudSource for LidarScanSource {
    fn read_points(&self) -> Result<SegmentationCloud> {
        let scan = read_scan(&self.velodyne, Some(&self.label))?;
        let labels = self.class_map.class_map().apply(scan.semantic.as_deref().unwrap_or(&[]));
        Ok(scan_cloud(&scan.points, labels, self.crop))
    }

    fn file(&self, _name: &str) -> PathBuf {
        self.velodyne.clone()
    }

    fn empty_reason(&self) -> &'static str {
        "holds no point (inside the crop)"
    }

    fn index_key(&self, _name: &str) -> String {
        absolute(&self.velodyne).display().to_string()
    }

    /// The scan's two files, the class map and the crop.
    fn fingerprint(&self) -> Result<u64> {
        file_fingerprint(&[&self.velodyne, &self.label], &format!("semantic-kitti {:?} {:?}", self.class_map, self.crop))
    }
}

/// A lidar scan (`[n, 4]` x, y, z, intensity) as the network sees it, inside `crop`.
fn scan_cloud(scan: &[f32], labels: Vec<u32>, crop: Option<CropBox>) -> SegmentationCloud {
    let positions: Vec<f32> = scan.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let intensity: Vec<f32> = scan.chunks_exact(4).map(|p| p[3]).collect();
    let points = RawPoints { positions, colours: None, intensity: Some(&intensity) };
    let (cloud, _) = PointRecipe::lidar(crop).cloud("", points, labels);
    debug_assert_eq!(cloud.feature_dim, SCAN_FEATURES);
    cloud
}
