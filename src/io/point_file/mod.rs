//! User point files (PLY, LAS/LAZ, text, `.npy`, KITTI `.bin`) read into named float columns,
//! and labelled clouds written back (PLY with a class column, LAS/LAZ with new classifications).
//!
//! Every reader renames its columns to the canonical names (`x y z`, `red green blue` in
//! 0..=1, `intensity`, CloudCompare's `scalar_` prefix dropped; see `columns.rs`), so callers ask
//! for `"red"` whatever the file called it.

mod class_output;
mod columns;
mod las_check;
mod las_points;
mod npy_chunks;
mod npy_points;
mod ply_chunks;
mod ply_header;
mod ply_reader;
mod point_chunks;
#[cfg(test)]
mod test_support;
mod text_chunks;
mod text_points;

use std::path::{Path, PathBuf};

use crate::error::{PccnError, Result};

pub use class_output::{ClassPlyWriter, write_class_ply, write_las_classes};
pub use point_chunks::PointChunks;

/// The point-file formats pccn reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PointFormat {
    /// Stanford PLY: ascii, binary little- or big-endian; the `vertex` element is read.
    Ply,
    /// ASPRS LAS, or LAZ (compressed LAS).
    Las,
    /// Delimited text: `.xyz`, `.txt`, `.csv`, `.pts`.
    Text,
    /// A NumPy `[n, c]` array.
    Npy,
    /// A KITTI velodyne scan: float32 x, y, z, intensity.
    KittiBin,
}

impl PointFormat {
    /// From the extension: ply; las, laz; xyz, txt, csv, pts; npy; bin. None for others.
    pub fn from_path(path: &Path) -> Option<PointFormat> {
        let extension = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match extension.as_str() {
            "ply" => PointFormat::Ply,
            "las" | "laz" => PointFormat::Las,
            "xyz" | "txt" | "csv" | "pts" => PointFormat::Text,
            "npy" => PointFormat::Npy,
            "bin" => PointFormat::KittiBin,
            _ => return None,
        })
    }
}

/// How to read a file.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Force the format (default: from the extension).
    pub format: Option<PointFormat>,
    /// Names of the columns of a `.npy` `[n, c]` array or of a text file, e.g.
    /// `["x","y","z","red","green","blue"]` (for text they replace a header line if there is one).
    /// Default by column count: x y z (3), x y z intensity (4), x y z red green blue (6);
    /// other counts are an error asking for `--columns`.
    pub columns: Option<Vec<String>>,
}

/// A point file read into named float columns. one value per point each.
#[derive(Clone, Debug, PartialEq)]
pub struct PointTable {
    /// The file read (for error messages).
    pub path: PathBuf,
    /// The format it was read as.
    pub format: PointFormat,
    /// Added to x, y, z to get the file's coordinates: for LAS the header's offset, or the
    /// middle of the points when they lie far from it (georeferenced coordinates do not fit
    /// f32 at cm precision); zero for the other formats.
    pub origin: [f64; 3],
    columns: Vec<(String, Vec<f32>)>,
}

impl PointTable {
    /// Builds a table (used by tests and by the folder dataset); errors if the lengths differ
    /// or a name is used twice.
    pub fn from_columns(path: PathBuf, format: PointFormat, origin: [f64; 3], columns: Vec<(String, Vec<f32>)>) -> Result<PointTable> {
        if let Some((first, values)) = columns.first()
            && let Some((name, other)) = columns.iter().find(|(_, v)| v.len() != values.len())
        {
            let message = format!("column `{name}` has {} values but `{first}` has {}", other.len(), values.len());
            return Err(PccnError::format(path, message));
        }
        for (i, (name, _)) in columns.iter().enumerate() {
            if columns[..i].iter().any(|(earlier, _)| earlier == name) {
                return Err(PccnError::format(path, format!("two columns are named `{name}`")));
            }
        }
        Ok(PointTable { path, format, origin, columns })
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, |(_, values)| values.len())
    }

    /// True when the table holds no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column names, in file order.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|(name, _)| name.as_str()).collect()
    }

    /// The values of column `name`, or None when the file has no such column.
    pub fn column(&self, name: &str) -> Option<&[f32]> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, values)| values.as_slice())
    }

    /// True when the table has column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.column(name).is_some()
    }

    /// Interleaved `[n, 3]` x, y, z; error naming the file if any of x, y, z is missing.
    pub fn positions(&self) -> Result<Vec<f32>> {
        let [x, y, z] = ["x", "y", "z"].map(|name| self.required(name));
        Ok(interleave(x?, y?, z?))
    }

    /// Interleaved `[n, 3]` red, green, blue in 0..=1, or None when the file has no colour.
    pub fn colours(&self) -> Option<Vec<f32>> {
        Some(interleave(self.column("red")?, self.column("green")?, self.column("blue")?))
    }

    /// Column `name` as non-negative integer labels.
    ///
    /// # Errors
    /// Names the file and the column when the column is missing, or when a value is a
    /// fraction, negative, NaN or beyond u32 (with the row of the first such value).
    pub fn labels(&self, name: &str) -> Result<Vec<u32>> {
        self.labels_from(name, 0)
    }

    /// [`PointTable::labels`] for a chunk of a file whose first row is the file's row
    /// `first_row` (errors name the file's row).
    ///
    /// # Errors
    /// As [`PointTable::labels`].
    pub fn labels_from(&self, name: &str, first_row: usize) -> Result<Vec<u32>> {
        let values = self.required(name)?;
        values
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let row = first_row + i;
                if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && f64::from(v) <= f64::from(u32::MAX) {
                    Ok(v as u32)
                } else {
                    let message = format!("column `{name}` row {row}: {v} is not a non-negative integer label");
                    Err(PccnError::format(&self.path, message))
                }
            })
            .collect()
    }

    /// The table of rows `range` only.
    pub fn rows(&self, range: std::ops::Range<usize>) -> PointTable {
        let columns = self.columns.iter().map(|(name, values)| (name.clone(), values[range.clone()].to_vec())).collect();
        PointTable { path: self.path.clone(), format: self.format, origin: self.origin, columns }
    }

    fn required(&self, name: &str) -> Result<&[f32]> {
        self.column(name).ok_or_else(|| {
            let message = format!("no column `{name}` (the file has: {})", self.names().join(", "));
            PccnError::format(&self.path, message)
        })
    }
}

fn interleave(a: &[f32], b: &[f32], c: &[f32]) -> Vec<f32> {
    a.iter().zip(b).zip(c).flat_map(|((&a, &b), &c)| [a, b, c]).collect()
}

/// Reads any supported file, in the format `options` forces or its extension names.
///
/// # Errors
/// Names the file for an unknown extension, and for anything its reader rejects.
pub fn read_point_file(path: &Path, options: &ReadOptions) -> Result<PointTable> {
    let format = options.format.or_else(|| PointFormat::from_path(path)).ok_or_else(|| {
        PccnError::format(path, "unknown point-file extension (expected .ply, .las, .laz, .xyz, .txt, .csv, .pts, .npy or .bin)")
    })?;
    match format {
        PointFormat::Ply => ply_reader::read_ply(path),
        PointFormat::Las => las_points::read_las(path),
        PointFormat::Text => text_points::read_text(path, options.columns.as_deref()),
        PointFormat::Npy => npy_points::read_npy_points(path, options.columns.as_deref()),
        PointFormat::KittiBin => npy_points::read_kitti_bin(path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn georeferenced_coordinates_keep_their_millimetres() {
        // UTM-sized values: f32 alone would round them to a quarter or half metre.
        let points = [[637_012.243_f64, 4_850_123.917, 203.456], [637_013.001, 4_850_124.002, 204.0]];
        let text: String = points.iter().map(|p| format!("{:.3} {:.3} {:.3}\n", p[0], p[1], p[2])).collect();
        let mut ply =
            "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
                .to_string()
                .into_bytes();
        for p in &points {
            for v in p {
                ply.extend(v.to_be_bytes());
            }
        }
        for path in [super::test_support::write_temp("utm.xyz", text.as_bytes()), super::test_support::write_temp("utm.ply", &ply)] {
            let table = read_point_file(&path, &ReadOptions::default()).unwrap();
            assert_eq!(table.origin[2], 0.0, "z is near zero and stays as read");
            let positions = table.positions().unwrap();
            for (i, p) in points.iter().enumerate() {
                for a in 0..3 {
                    let got = f64::from(positions[i * 3 + a]) + table.origin[a];
                    assert!((got - p[a]).abs() < 1e-3, "{}: point {i} axis {a}: {got} vs {}", path.display(), p[a]);
                }
            }
        }
    }

    fn table(columns: Vec<(&str, Vec<f32>)>) -> Result<PointTable> {
        let columns = columns.into_iter().map(|(n, v)| (n.to_string(), v)).collect();
        PointTable::from_columns(PathBuf::from("t.ply"), PointFormat::Ply, [0.0; 3], columns)
    }

    #[test]
    fn formats_from_extensions() {
        let cases = [
            ("a.PLY", Some(PointFormat::Ply)),
            ("a.laz", Some(PointFormat::Las)),
            ("dir/a.las", Some(PointFormat::Las)),
            ("a.pts", Some(PointFormat::Text)),
            ("a.csv", Some(PointFormat::Text)),
            ("a.npy", Some(PointFormat::Npy)),
            ("000.bin", Some(PointFormat::KittiBin)),
            ("a.off", None),
            ("noext", None),
        ];
        for (name, format) in cases {
            assert_eq!(PointFormat::from_path(Path::new(name)), format, "{name}");
        }
        let err = read_point_file(Path::new("a.off"), &ReadOptions::default()).unwrap_err().to_string();
        assert!(err.contains("a.off") && err.contains("extension"), "{err}");
    }

    #[test]
    fn table_accessors() {
        let t = table(vec![("x", vec![1.0, 4.0]), ("y", vec![2.0, 5.0]), ("z", vec![3.0, 6.0]), ("label", vec![0.0, 7.0])]).unwrap();
        assert_eq!((t.len(), t.is_empty()), (2, false));
        assert_eq!(t.names(), ["x", "y", "z", "label"]);
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(t.colours(), None);
        assert_eq!(t.labels("label").unwrap(), [0, 7]);
        assert!(t.has("z") && !t.has("red"));
    }

    #[test]
    fn table_errors_name_the_file_and_column() {
        let err = table(vec![("x", vec![1.0]), ("y", vec![])]).unwrap_err().to_string();
        assert!(err.contains("t.ply") && err.contains("`y` has 0"), "{err}");
        let err = table(vec![("x", vec![1.0]), ("x", vec![2.0])]).unwrap_err().to_string();
        assert!(err.contains("named `x`"), "{err}");

        let t = table(vec![("x", vec![1.0]), ("y", vec![1.0]), ("c", vec![2.0])]).unwrap();
        let err = t.positions().unwrap_err().to_string();
        assert!(err.contains("t.ply") && err.contains("`z`"), "{err}");
        let err = t.labels("label").unwrap_err().to_string();
        assert!(err.contains("`label`"), "{err}");
    }

    #[test]
    fn labels_reject_fractions_negatives_and_nan() {
        for (bad, shown) in [(1.5, "1.5"), (-1.0, "-1"), (f32::NAN, "NaN")] {
            let t = table(vec![("class", vec![0.0, 2.0, bad])]).unwrap();
            let err = t.labels("class").unwrap_err().to_string();
            assert!(err.contains("t.ply") && err.contains("`class` row 2") && err.contains(shown), "{err}");
        }
    }
}
