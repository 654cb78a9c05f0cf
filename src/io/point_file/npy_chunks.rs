//! `.npy` `[n, c]` point arrays read in chunks of rows: the header gives the rows' place and
//! size, a first pass (only for an array with colours) finds the colours' largest value, which
//! decides their scaling as in the whole read, and each chunk holds the values of the file read
//! whole.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;

use super::columns::{Range, RawColumn, colour_divisor, default_names, free_colour_max, has_free_colour, into_table_with};
use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};
use crate::io::{NpyLayout, read_npy_layout};

/// Rows decoded per chunk.
const CHUNK_ROWS: usize = 1 << 16;

/// What a first pass over a `.npy` point array found.
#[derive(Clone, Debug)]
pub(super) struct NpyScan {
    layout: NpyLayout,
    names: Vec<String>,
    /// Rows in the array.
    pub points: usize,
    /// What colour values are divided by.
    colour_divisor: f32,
}

/// The first pass over the `[n, c]` array in `path`, whose c columns `names` names (default by
/// c, as the whole read).
///
/// # Errors
/// As [`super::read_point_file`] for a `.npy` file, the file named.
pub(super) fn scan_npy(path: &Path, names: Option<&[String]>) -> Result<NpyScan> {
    let layout = read_npy_layout(path)?;
    let [points, width] = layout.shape[..] else {
        return Err(PccnError::format(path, format!("shape {:?} is not a 2-D [points, columns] array", layout.shape)));
    };
    let names = match names {
        Some(names) if names.len() != width => {
            return Err(PccnError::format(path, format!("{} column names given for an array of {width} columns", names.len())));
        }
        Some(names) => names.to_vec(),
        None => default_names(path, width)?,
    };
    let template: Vec<RawColumn> = names.iter().map(|name| RawColumn::new(name.clone(), Range::Free)).collect();
    let mut scan = NpyScan { layout, names, points, colour_divisor: 1.0 };
    // Only colours need the whole file's values: without them the rows are not read here.
    if has_free_colour(&template) {
        let file = File::open(path).map_err(|e| PccnError::io(path, e))?;
        let mut max = 0.0f32;
        for first in (0..points).step_by(CHUNK_ROWS) {
            max = max.max(free_colour_max(&scan.decode(&file, path, first)?));
        }
        scan.colour_divisor = colour_divisor(max);
    }
    Ok(scan)
}

impl NpyScan {
    /// The chunk of rows from `first` as raw columns.
    fn decode(&self, file: &File, path: &Path, first: usize) -> Result<Vec<RawColumn>> {
        let rows = CHUNK_ROWS.min(self.points - first);
        let element = self.layout.dtype.size();
        let row_bytes = element * self.names.len();
        let mut bytes = vec![0u8; rows * row_bytes];
        let at = self.layout.data_start + (first * row_bytes) as u64;
        file.read_exact_at(&mut bytes, at).map_err(|e| PccnError::io(path, e))?;
        Ok(self
            .names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let values =
                    bytes.chunks_exact(row_bytes).map(|row| self.layout.dtype.to_f32(&row[j * element..(j + 1) * element])).collect();
                RawColumn { name: name.clone(), values, range: Range::Free, shift: 0.0 }
            })
            .collect())
    }
}

/// The second pass: the rows in chunks, each as a table with the whole read's columns and
/// scaling; `visit(first_row, table)`.
///
/// # Errors
/// The file named when it cannot be read again (a file cut short since the first pass), or
/// what `visit` returns.
pub(super) fn read_npy_chunks(path: &Path, scan: &NpyScan, visit: &mut dyn FnMut(usize, PointTable) -> Result<()>) -> Result<()> {
    let file = File::open(path).map_err(|e| PccnError::io(path, e))?;
    for first in (0..scan.points).step_by(CHUNK_ROWS) {
        let raw = scan.decode(&file, path, first)?;
        visit(first, into_table_with(path, PointFormat::Npy, [0.0; 3], raw, Some(scan.colour_divisor))?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_chunks_hold_the_whole_read, temp};
    use super::super::{PointChunks, ReadOptions};
    use super::*;
    use crate::io::{write_npy_f32, write_npy_i64};

    #[test]
    fn an_npy_array_comes_in_chunks_with_the_whole_reads_values() {
        // Six columns: x y z red green blue, the colours passing 1.0 only in the last chunk.
        let n = 150_000;
        let values: Vec<f32> = (0..n)
            .flat_map(|i| {
                let red = if i == n - 3 { 250.0 } else { (i % 100) as f32 / 100.0 };
                [i as f32 * 0.01, (i % 7) as f32, 0.5, red, 0.0, 1.0]
            })
            .collect();
        let path = temp("chunks_six.npy");
        write_npy_f32(&path, &[n, 6], &values).unwrap();
        let int_path = temp("chunks_int.npy");
        write_npy_i64(&int_path, &[3, 4], &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]).unwrap();
        let named = ReadOptions { columns: Some(["x", "y", "z", "class"].map(String::from).to_vec()), format: None };
        let whole = assert_chunks_hold_the_whole_read(&path, &ReadOptions::default());
        assert_eq!((whole.len(), whole.format), (n, PointFormat::Npy));
        assert!(whole.colours().unwrap().iter().all(|c| (0.0..=1.0).contains(c)), "colours scaled as one file");
        assert_eq!(assert_chunks_hold_the_whole_read(&int_path, &named).names(), ["x", "y", "z", "class"]);
    }

    #[test]
    fn wrong_shapes_and_names_are_errors_naming_the_file() {
        let path = temp("chunks_flat.npy");
        write_npy_f32(&path, &[6], &[0.0; 6]).unwrap();
        let error = PointChunks::open(&path, &ReadOptions::default()).err().expect("1-D").to_string();
        assert!(error.contains("chunks_flat.npy") && error.contains("2-D"), "{error}");
        write_npy_f32(&path, &[2, 5], &[0.0; 10]).unwrap();
        let error = PointChunks::open(&path, &ReadOptions::default()).err().expect("5 columns").to_string();
        assert!(error.contains("chunks_flat.npy") && error.contains("--columns"), "{error}");
    }

    #[test]
    fn a_file_cut_short_after_the_first_pass_is_an_error() {
        let path = temp("chunks_cut.npy");
        write_npy_f32(&path, &[4, 3], &[1.0; 12]).unwrap();
        let chunks = PointChunks::open(&path, &ReadOptions::default()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 8]).unwrap();
        let error = chunks.for_each_chunk(|_, _| Ok(())).unwrap_err().to_string();
        assert!(error.contains("chunks_cut.npy"), "{error}");
    }
}
