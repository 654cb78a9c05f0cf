//! LAS and LAZ (ASPRS) points through the `las` crate: x, y, z relative to the table's origin
//! (the header's offset, or the points' middle when far from it), intensity, return numbers,
//! classification, and colour when the point format has it. Points are read in batches of at most
//! 4 MiB, so neither the header's point count nor its record length sizes an allocation.

use std::path::Path;

use las::{PointData, PointDataBuilder, Reader};

use super::las_check::check_declared_sizes;
use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};

/// Points decoded per batch, at most.
const BATCH: u64 = 1 << 16;

/// Bytes of point records decoded per batch, at most: the header's record length (up to 64 KiB,
/// unchecked by the `las` crate) must not size a batch of gigabytes.
const BATCH_BYTES: u64 = 4 << 20;

/// Points per batch for `batch`'s record length.
pub(super) fn batch_points(batch: &PointData) -> u64 {
    (BATCH_BYTES / batch.record_len().max(1) as u64).clamp(1, BATCH)
}

/// A `las` crate error as pccn's, naming the file.
pub(super) fn las_error(path: &Path, error: las::Error) -> PccnError {
    match error {
        las::Error::Io(e) => PccnError::io(path, e),
        other => PccnError::format(path, other.to_string()),
    }
}

/// Opens `path` with its reader and an empty batch for its point format.
pub(super) fn open(path: &Path) -> Result<(Reader, PointData)> {
    check_declared_sizes(path)?;
    let reader = Reader::from_path(path).map_err(|e| las_error(path, e))?;
    let batch = PointDataBuilder::new().for_header(reader.header()).build();
    Ok((reader, batch))
}

/// Reads a LAS or LAZ file.
///
/// # Errors
/// Names the file for anything the `las` crate rejects (not LAS, truncated, bad compression).
pub(super) fn read_las(path: &Path) -> Result<PointTable> {
    guarded(path, || read_columns(path))
}

/// Runs `f`, turning a panic inside the `las` or `laz` crate (seen on damaged LAZ data) into
/// an error naming the file.
pub(super) fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|_| Err(PccnError::format(path, "the LAS/LAZ decoder failed on damaged data (it panicked)")))
}

fn read_columns(path: &Path) -> Result<PointTable> {
    let (mut reader, mut batch) = open(path)?;
    let header = reader.header();
    let transforms = *header.transforms();
    let has_colour = header.point_format().has_color;
    let mut raw: [Vec<i32>; 3] = Default::default();
    let mut intensity = Vec::new();
    let mut return_number = Vec::new();
    let mut number_of_returns = Vec::new();
    let mut classification = Vec::new();
    let mut rgb: [Vec<u16>; 3] = Default::default();
    loop {
        let read = reader.fill_points(batch_points(&batch), &mut batch).map_err(|e| las_error(path, e))?;
        if read == 0 {
            break;
        }
        raw[0].extend(batch.x_raw());
        raw[1].extend(batch.y_raw());
        raw[2].extend(batch.z_raw());
        intensity.extend(batch.intensity().map(|v| f32::from(v) / 65535.0));
        return_number.extend(batch.return_number().map(f32::from));
        number_of_returns.extend(batch.number_of_returns().map(f32::from));
        classification.extend(batch.classification().map(f32::from));
        if let Some(colours) = batch.rgb() {
            for (r, g, b) in colours {
                rgb[0].push(r);
                rgb[1].push(g);
                rgb[2].push(b);
            }
        }
    }
    let axes = [transforms.x, transforms.y, transforms.z];
    let mut origin = [0.0; 3];
    let [x, y, z] = [0, 1, 2].map(|axis| {
        let (values, o) = relative_to_origin(&raw[axis], axes[axis]);
        origin[axis] = o;
        values
    });
    let mut columns = vec![
        ("x".to_string(), x),
        ("y".to_string(), y),
        ("z".to_string(), z),
        ("intensity".to_string(), intensity),
        ("return_number".to_string(), return_number),
        ("number_of_returns".to_string(), number_of_returns),
        ("classification".to_string(), classification),
    ];
    if has_colour {
        // Many writers store 8-bit colour in LAS's 16-bit fields.
        let max = rgb.iter().flatten().copied().max().unwrap_or(0);
        let divisor = if max <= 255 { 255.0 } else { 65535.0 };
        for (name, values) in ["red", "green", "blue"].into_iter().zip(rgb) {
            columns.push((name.to_string(), values.into_iter().map(|v| f32::from(v) / divisor).collect()));
        }
    }
    PointTable::from_columns(path.to_path_buf(), PointFormat::Las, origin, columns)
}

/// The largest distance from the origin, in file units, at which f32 still resolves 4 mm.
const NEAR: f64 = 65536.0;

/// Coordinates as f32 relative to an origin, and that origin: the header's offset when the
/// points lie near it, else the offset moved to the middle of the points (writers often leave
/// the offset at zero under georeferenced coordinates). Differences of scaled integers, so
/// nothing cancels.
fn relative_to_origin(raw: &[i32], transform: las::Transform) -> (Vec<f32>, f64) {
    let mut extent = RawExtent::default();
    extent.add(raw.iter().copied(), transform);
    let centre = extent.centre();
    let values = raw.iter().map(|&v| ((i64::from(v) - centre) as f64 * transform.scale) as f32).collect();
    (values, transform.offset + centre as f64 * transform.scale)
}

/// The range of one axis's raw integers, and whether any lies far from the offset.
#[derive(Clone, Copy, Debug)]
struct RawExtent {
    min: i32,
    max: i32,
    far: bool,
}

impl Default for RawExtent {
    fn default() -> Self {
        RawExtent { min: i32::MAX, max: i32::MIN, far: false }
    }
}

impl RawExtent {
    fn add(&mut self, raw: impl IntoIterator<Item = i32>, transform: las::Transform) {
        for v in raw {
            self.min = self.min.min(v);
            self.max = self.max.max(v);
            self.far |= (f64::from(v) * transform.scale).abs() > NEAR;
        }
    }

    /// The raw value the axis is measured from: 0, or the middle when any value is far.
    fn centre(&self) -> i64 {
        if self.far { (i64::from(self.min) + i64::from(self.max)) / 2 } else { 0 }
    }
}

/// What a whole LAS/LAZ file decides for every chunk of it: found by a first pass over its
/// points (the same origin and colour scaling as [`read_las`] gives the file read whole).
#[derive(Clone, Debug)]
pub(super) struct LasScan {
    /// Points in the file.
    pub points: usize,
    /// Raw values each axis is measured from.
    centre: [i64; 3],
    /// What `centre` is in file coordinates.
    pub origin: [f64; 3],
    /// What colours are divided by (255 or 65535), `None` without colour.
    colour_divisor: Option<f32>,
}

/// The first pass of a chunked read: the points counted, each axis's extent, the colours' range.
pub(super) fn scan_las(path: &Path) -> Result<LasScan> {
    guarded(path, || {
        let (mut reader, mut batch) = open(path)?;
        let transforms = *reader.header().transforms();
        let axes = [transforms.x, transforms.y, transforms.z];
        let has_colour = reader.header().point_format().has_color;
        let mut extents = [RawExtent::default(); 3];
        let (mut points, mut colour_max) = (0usize, 0u16);
        loop {
            let read = reader.fill_points(batch_points(&batch), &mut batch).map_err(|e| las_error(path, e))?;
            if read == 0 {
                break;
            }
            points += read as usize;
            extents[0].add(batch.x_raw(), axes[0]);
            extents[1].add(batch.y_raw(), axes[1]);
            extents[2].add(batch.z_raw(), axes[2]);
            if let Some(colours) = batch.rgb() {
                colour_max = colours.fold(colour_max, |m, (r, g, b)| m.max(r).max(g).max(b));
            }
        }
        let centre = extents.map(|e| e.centre());
        let origin = [0, 1, 2].map(|a| axes[a].offset + centre[a] as f64 * axes[a].scale);
        let colour_divisor = has_colour.then_some(if colour_max <= 255 { 255.0 } else { 65535.0 });
        Ok(LasScan { points, centre, origin, colour_divisor })
    })
}

/// The second pass: the file's points in batches, each as a table with [`read_las`]'s columns
/// and `scan`'s origin; `visit(first_row, table)`.
pub(super) fn read_las_chunks(path: &Path, scan: &LasScan, visit: &mut dyn FnMut(usize, PointTable) -> Result<()>) -> Result<()> {
    guarded(path, || {
        let (mut reader, mut batch) = open(path)?;
        let transforms = *reader.header().transforms();
        let axes = [transforms.x, transforms.y, transforms.z];
        let mut first_row = 0usize;
        loop {
            let read = reader.fill_points(batch_points(&batch), &mut batch).map_err(|e| las_error(path, e))? as usize;
            if read == 0 {
                return Ok(());
            }
            let relative = |raw: Vec<i32>, a: usize| -> Vec<f32> {
                raw.into_iter().map(|v| ((i64::from(v) - scan.centre[a]) as f64 * axes[a].scale) as f32).collect()
            };
            let mut columns = vec![
                ("x".to_string(), relative(batch.x_raw().collect(), 0)),
                ("y".to_string(), relative(batch.y_raw().collect(), 1)),
                ("z".to_string(), relative(batch.z_raw().collect(), 2)),
                ("intensity".to_string(), batch.intensity().map(|v| f32::from(v) / 65535.0).collect()),
                ("return_number".to_string(), batch.return_number().map(f32::from).collect()),
                ("number_of_returns".to_string(), batch.number_of_returns().map(f32::from).collect()),
                ("classification".to_string(), batch.classification().map(f32::from).collect()),
            ];
            if let (Some(divisor), Some(colours)) = (scan.colour_divisor, batch.rgb()) {
                let mut rgb: [Vec<f32>; 3] = Default::default();
                for (r, g, b) in colours {
                    rgb[0].push(f32::from(r) / divisor);
                    rgb[1].push(f32::from(g) / divisor);
                    rgb[2].push(f32::from(b) / divisor);
                }
                columns.extend(["red", "green", "blue"].into_iter().map(String::from).zip(rgb));
            }
            let table = PointTable::from_columns(path.to_path_buf(), PointFormat::Las, scan.origin, columns)?;
            visit(first_row, table)?;
            first_row += read;
        }
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_chunks_hold_the_whole_read, shared_sample, temp, write_temp};
    use super::super::{ReadOptions, read_point_file};
    use super::*;

    fn read(path: &Path) -> Result<PointTable> {
        read_point_file(path, &ReadOptions::default())
    }

    #[test]
    fn the_origin_moves_only_for_points_far_from_the_offset() {
        let near = las::Transform { scale: 0.01, offset: 5.0 };
        assert_eq!(relative_to_origin(&[100, -200], near), (vec![1.0, -2.0], 5.0));
        let far = las::Transform { scale: 0.01, offset: 0.0 };
        let (values, origin) = relative_to_origin(&[63_701_224, 63_701_300], far);
        assert!((origin - 637_012.62).abs() < 1e-6, "{origin}");
        assert!((values[0] + 0.38).abs() < 1e-6 && (values[1] - 0.38).abs() < 1e-6, "{values:?}");
    }

    #[test]
    fn las_and_laz_give_the_same_table() {
        let (Some(las), Some(laz)) = (shared_sample("las/simple.las"), shared_sample("las/simple.laz")) else {
            return;
        };
        let a = read(&las).unwrap();
        let b = read(&laz).unwrap();
        assert_eq!(a.len(), 1065);
        assert_eq!(a.format, PointFormat::Las);
        assert_eq!(a.names(), ["x", "y", "z", "intensity", "return_number", "number_of_returns", "classification", "red", "green", "blue"]);
        let (a_columns, b_columns): (Vec<_>, Vec<_>) = a.names().iter().map(|n| (a.column(n).unwrap(), b.column(n).unwrap())).unzip();
        assert_eq!(a_columns, b_columns);
        assert_eq!(a.origin, b.origin);

        let colours = a.colours().unwrap();
        assert!(colours.iter().all(|c| (0.0..=1.0).contains(c)));
        assert!(colours.iter().any(|&c| c > 0.5), "colours are not all dark");
        let classes = a.labels("classification").unwrap();
        assert!(classes.iter().any(|&c| c != classes[0]), "more than one class");
    }

    #[test]
    fn chunks_give_the_whole_tables_rows() {
        for name in ["las/simple.las", "las/simple.laz"] {
            let Some(path) = shared_sample(name) else { return };
            assert_chunks_hold_the_whole_read(&path, &ReadOptions::default());
        }
    }

    #[test]
    fn positions_plus_origin_are_the_file_coordinates() {
        let Some(path) = shared_sample("las/simple.las") else { return };
        let t = read(&path).unwrap();
        let mut reader = Reader::from_path(&path).unwrap();
        let first = reader.read_points(1).unwrap();
        let (x, y, z) = (first.x().next().unwrap(), first.y().next().unwrap(), first.z().next().unwrap());
        let p = t.positions().unwrap();
        for (axis, want) in [x, y, z].into_iter().enumerate() {
            let got = f64::from(p[axis]) + t.origin[axis];
            assert!((got - want).abs() < 1e-3, "axis {axis}: {got} vs {want}");
        }
    }

    #[test]
    fn las_1_4_and_extra_bytes_read() {
        for name in ["las/simple1_4.las", "las/extrabytes.las", "las/vegetation_1_3.las"] {
            let Some(path) = shared_sample(name) else { continue };
            let t = read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!t.is_empty(), "{name}");
            assert_eq!(t.positions().unwrap().len(), 3 * t.len());
            assert!(t.labels("classification").is_ok(), "{name}");
        }
    }

    #[test]
    fn broken_files_name_the_file() {
        let path = write_temp("not.las", b"this is not a LAS file at all, but it is long enough to hold a header");
        let err = read(&path).unwrap_err().to_string();
        assert!(err.contains("not.las"), "{err}");

        let Some(sample) = shared_sample("las/simple.las") else { return };
        let bytes = std::fs::read(sample).unwrap();
        let path = write_temp("cut.las", &bytes[..bytes.len() / 2]);
        let err = read(&path).unwrap_err().to_string();
        assert!(err.contains("cut.las"), "{err}");
    }
    #[test]
    fn damaged_files_are_errors_not_panics() {
        for name in ["las/simple.las", "las/simple.laz"] {
            let Some(sample) = shared_sample(name) else { return };
            let bytes = std::fs::read(&sample).unwrap();
            let path = temp(&format!("damaged_{}", &name[4..]));
            let mut cases: Vec<Vec<u8>> = (0..bytes.len()).step_by(97).map(|cut| bytes[..cut].to_vec()).collect();
            for at in 0..400 {
                for value in [0u8, 1, 0x7f, 0xff] {
                    let mut damaged = bytes.clone();
                    damaged[at] = value;
                    cases.push(damaged);
                }
            }
            for damaged in cases {
                std::fs::write(&path, &damaged).unwrap();
                if let Err(e) = read(&path) {
                    assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}");
                }
            }
        }
    }
}
