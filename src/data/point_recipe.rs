//! What a segmentation network reads per point, and how raw points become it: the one place
//! that turns positions, colours and intensities into input features, for training (S3DIS
//! rooms, lidar scans, folder datasets) and for `pccn-predict` on a user's file alike.

use serde::{Deserialize, Serialize};

use super::segmentation_batch::SegmentationCloud;
use crate::config::CropBox;
use crate::error::{PccnError, Result};
use crate::io::PointTable;

/// One input feature of a point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PointFeature {
    /// The position (3 values), measured from the recipe's [`XyzOrigin`].
    Xyz,
    /// Colour, red green blue in 0..=1 (3 values).
    Rgb,
    /// Return intensity (1 value; KITTI's are 0..=1).
    Intensity,
}

impl PointFeature {
    /// Values this feature adds per point.
    pub fn width(self) -> usize {
        match self {
            PointFeature::Xyz | PointFeature::Rgb => 3,
            PointFeature::Intensity => 1,
        }
    }

    /// Its name in messages, and the file fields it is read from.
    fn describe(self) -> (&'static str, &'static str) {
        match self {
            PointFeature::Xyz => ("xyz", "x/y/z"),
            PointFeature::Rgb => ("rgb", "red/green/blue (or r/g/b)"),
            PointFeature::Intensity => ("intensity", "intensity (or scalar_intensity, reflectance, remission)"),
        }
    }
}

/// Where the xyz features are measured from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum XyzOrigin {
    /// The coordinates as read (a lidar's sensor frame).
    AsRead,
    /// The centre of the cloud's floor: `x - cx, y - cy, z - z_min` over its bounding box
    /// (S3DIS rooms).
    #[default]
    FloorCentre,
}

/// The per-point input of a segmentation network, and the points it is trained on.
#[derive(Clone, Debug, PartialEq)]
pub struct PointRecipe {
    /// The features, in the order the network reads them.
    pub features: Vec<PointFeature>,
    /// The origin of [`PointFeature::Xyz`].
    pub xyz_origin: XyzOrigin,
    /// Only the points inside this box are used (and labelled).
    pub crop: Option<CropBox>,
}

/// Raw per-point values: `[n, 3]` positions (moved into the cloud when nothing is cropped)
/// and the optional attributes.
pub struct RawPoints<'a> {
    /// `[n, 3]`
    pub positions: Vec<f32>,
    /// `[n, 3]` in 0..=1
    pub colours: Option<&'a [f32]>,
    /// `[n]`
    pub intensity: Option<&'a [f32]>,
}

impl PointRecipe {
    /// S3DIS rooms (and the generated ones): `x - cx, y - cy, z - z_min, r, g, b`.
    pub fn indoor() -> Self {
        PointRecipe { features: vec![PointFeature::Xyz, PointFeature::Rgb], xyz_origin: XyzOrigin::FloorCentre, crop: None }
    }

    /// Lidar scans: `x, y, z, intensity` in the sensor frame, inside `crop`.
    pub fn lidar(crop: Option<CropBox>) -> Self {
        PointRecipe { features: vec![PointFeature::Xyz, PointFeature::Intensity], xyz_origin: XyzOrigin::AsRead, crop }
    }

    /// Input values per point.
    pub fn feature_dim(&self) -> usize {
        self.features.iter().map(|f| f.width()).sum()
    }

    /// `xyz + rgb`.
    pub fn describe(&self) -> String {
        self.features.iter().map(|f| f.describe().0).collect::<Vec<_>>().join(" + ")
    }

    /// The rows kept by the crop (all when there is none).
    pub fn kept_rows(&self, positions: &[f32]) -> Option<Vec<usize>> {
        let crop = self.crop?;
        Some(positions.chunks_exact(3).enumerate().filter(|(_, p)| crop.contains(p)).map(|(i, _)| i).collect())
    }

    /// The network's input for `points` (after the crop), and the input rows it holds (`None`:
    /// every row). `labels` are per input point.
    ///
    /// # Panics
    /// When a feature the recipe needs is `None`: [`PointRecipe::from_table`] checks first.
    pub fn cloud(&self, name: &str, points: RawPoints, labels: Vec<u32>) -> (SegmentationCloud, Option<Vec<usize>>) {
        let kept = self.kept_rows(&points.positions);
        let (positions, labels) = match &kept {
            None => (points.positions, labels),
            Some(rows) => (
                rows.iter().flat_map(|&i| points.positions[i * 3..i * 3 + 3].iter().copied()).collect(),
                rows.iter().map(|&i| labels[i]).collect(),
            ),
        };
        let input_row = |r: usize| kept.as_ref().map_or(r, |rows| rows[r]);
        let origin = match self.xyz_origin {
            XyzOrigin::AsRead => [0.0; 3],
            XyzOrigin::FloorCentre => floor_centre(&positions),
        };
        let dim = self.feature_dim();
        let n = positions.len() / 3;
        let mut features = Vec::with_capacity(n * dim);
        for r in 0..n {
            let i = input_row(r);
            for feature in &self.features {
                match feature {
                    PointFeature::Xyz => features.extend((0..3).map(|a| positions[r * 3 + a] - origin[a])),
                    PointFeature::Rgb => features.extend_from_slice(&points.colours.expect("checked colours")[i * 3..i * 3 + 3]),
                    PointFeature::Intensity => features.push(points.intensity.expect("checked intensity")[i]),
                }
            }
        }
        let cloud = SegmentationCloud {
            name: name.to_string(),
            positions,
            features,
            feature_dim: dim,
            xyz_feature_origin: self.features.first().filter(|f| **f == PointFeature::Xyz).map(|_| origin),
            labels,
        };
        (cloud, kept)
    }

    /// The network's input for a point file, and the rows of the file it holds (`None`: every
    /// row). `labels`: per row, or `None` for an unlabelled file.
    ///
    /// # Errors
    /// A feature the network reads that the file lacks, naming both ("trained on xyz + rgb;
    /// scan.ply has no red/green/blue"); a NaN or infinite value the network would read,
    /// naming the point.
    pub fn from_table(&self, table: &PointTable, labels: Option<Vec<u32>>) -> Result<(SegmentationCloud, Option<Vec<usize>>)> {
        let positions = table.positions()?;
        self.check_fields(table)?;
        let colours = table.colours();
        let intensity = table.column("intensity");
        let labels = labels.unwrap_or_else(|| vec![0; table.len()]);
        let points = RawPoints { positions, colours: colours.as_deref(), intensity };
        let name = table.path.file_stem().map_or_else(|| "cloud".to_string(), |s| s.to_string_lossy().into_owned());
        let (cloud, kept) = self.cloud(&name, points, labels);
        if let Some(what) = cloud.first_non_finite() {
            let rows = if kept.is_some() { " (counting the points inside the crop)" } else { "" };
            return Err(PccnError::format(&table.path, format!("{what}{rows}; {}", super::finite_values::FINITE_ONLY)));
        }
        Ok((cloud, kept))
    }

    /// Checks that `table` has every field the recipe reads.
    ///
    /// # Errors
    /// Names the file, what the network was trained on, the missing field and the file's fields.
    pub fn check_fields(&self, table: &PointTable) -> Result<()> {
        for feature in &self.features {
            let present = match feature {
                PointFeature::Xyz => true,
                PointFeature::Rgb => table.has("red") && table.has("green") && table.has("blue"),
                PointFeature::Intensity => table.has("intensity"),
            };
            if !present {
                return Err(PccnError::format(
                    &table.path,
                    format!(
                        "the network was trained on {}; this file has no {} (its fields: {})",
                        self.describe(),
                        feature.describe().1,
                        table.names().join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// `(cx, cy, z_min)` of the bounding box of `[n, 3]` positions.
fn floor_centre(positions: &[f32]) -> [f32; 3] {
    let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in positions.chunks_exact(3) {
        for a in 0..3 {
            min[a] = min[a].min(p[a]);
            max[a] = max[a].max(p[a]);
        }
    }
    if positions.is_empty() {
        return [0.0; 3];
    }
    [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0, min[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::PointFormat;

    fn table(columns: Vec<(&str, Vec<f32>)>) -> PointTable {
        let columns = columns.into_iter().map(|(n, v)| (n.to_string(), v)).collect();
        PointTable::from_columns("scan.ply".into(), PointFormat::Ply, [0.0; 3], columns).unwrap()
    }

    #[test]
    fn indoor_features_are_measured_from_the_floor_centre() {
        let t = table(vec![
            ("x", vec![0.0, 2.0]),
            ("y", vec![1.0, 3.0]),
            ("z", vec![0.5, 1.5]),
            ("red", vec![1.0, 0.0]),
            ("green", vec![0.5, 0.0]),
            ("blue", vec![0.0, 0.25]),
        ]);
        let (cloud, kept) = PointRecipe::indoor().from_table(&t, None).unwrap();
        assert_eq!(kept, None);
        assert_eq!(cloud.feature_dim, 6);
        assert_eq!(cloud.features, vec![-1.0, -1.0, 0.0, 1.0, 0.5, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.25]);
        assert_eq!(cloud.xyz_feature_origin, Some([1.0, 2.0, 0.5]));
        assert_eq!(cloud.name, "scan");
    }

    #[test]
    fn lidar_features_are_cropped_and_keep_the_sensor_frame() {
        let crop = CropBox::Box { x: (-1.0, 1.0), y: (-1.0, 1.0), z: (-1.0, 1.0) };
        let t = table(vec![("x", vec![0.5, 5.0, -0.5]), ("y", vec![0.0; 3]), ("z", vec![0.0; 3]), ("intensity", vec![0.1, 0.2, 0.3])]);
        let (cloud, kept) = PointRecipe::lidar(Some(crop)).from_table(&t, Some(vec![4, 5, 6])).unwrap();
        assert_eq!(kept, Some(vec![0, 2]));
        assert_eq!(cloud.features, vec![0.5, 0.0, 0.0, 0.1, -0.5, 0.0, 0.0, 0.3]);
        assert_eq!(cloud.labels, vec![4, 6]);
    }

    #[test]
    fn a_missing_feature_names_the_network_input_and_the_file() {
        let t = table(vec![("x", vec![0.0]), ("y", vec![0.0]), ("z", vec![0.0]), ("label", vec![1.0])]);
        let error = PointRecipe::indoor().from_table(&t, None).unwrap_err().to_string();
        assert!(error.contains("scan.ply") && error.contains("trained on xyz + rgb") && error.contains("no red/green/blue"), "{error}");
        assert!(error.contains("x, y, z, label"), "{error}");
        let error = PointRecipe::lidar(None).from_table(&t, None).unwrap_err().to_string();
        assert!(error.contains("trained on xyz + intensity") && error.contains("no intensity"), "{error}");
    }
}
