//! Text point files read in chunks of rows: a first pass parses every row (so a bad row is
//! found before any work) and finds what the whole file decides (the shift of far coordinates,
//! from the first row; the scaling of colours, from their largest value), so each chunk of the
//! second pass holds the values of the file read whole.

use std::path::Path;

use super::columns::{Range, RawColumn, colour_divisor, coordinate_shift, free_colour_max, into_table_with};
use super::text_points::{for_each_row, parse_value};
use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};

/// Rows per chunk.
const CHUNK_ROWS: usize = 1 << 16;

/// What a first pass over a text file found.
#[derive(Clone, Debug)]
pub(super) struct TextScan {
    /// The column names given (`--columns`), which the second pass is read with again.
    given_names: Option<Vec<String>>,
    /// The columns' names.
    names: Vec<String>,
    /// Rows in the file.
    pub points: usize,
    /// Per column, what its values are kept relative to.
    shifts: Vec<f64>,
    /// What colour values are divided by.
    colour_divisor: f32,
}

impl TextScan {
    /// Added to every chunk's x, y, z to get the file's coordinates.
    pub fn origin(&self) -> [f64; 3] {
        let mut origin = [0.0; 3];
        for (name, shift) in self.names.iter().zip(&self.shifts) {
            if let Some(axis) = ["x", "y", "z"].iter().position(|a| name.trim().eq_ignore_ascii_case(a)) {
                origin[axis] += shift;
            }
        }
        origin
    }
}

/// The first pass over the text file `path`, whose columns `names` names (else its header or
/// its width).
///
/// # Errors
/// As [`super::read_point_file`] for a text file: the file named, and the line of a bad row.
pub(super) fn scan_text(path: &Path, names: Option<&[String]>) -> Result<TextScan> {
    let mut shifts: Option<Vec<f64>> = None;
    let mut max = 0.0f32;
    let mut points = 0;
    let names_read = chunked_rows(path, names, &mut shifts, &mut |_, chunk| {
        max = max.max(free_colour_max(&chunk));
        points += chunk.first().map_or(0, |c| c.values.len());
        Ok(())
    })?;
    let shifts = shifts.unwrap_or_else(|| vec![0.0; names_read.len()]);
    let given_names = names.map(<[String]>::to_vec);
    Ok(TextScan { given_names, names: names_read, points, shifts, colour_divisor: colour_divisor(max) })
}

/// The second pass: the rows in chunks, each as a table with the whole read's columns and
/// scaling; `visit(first_row, table)`.
///
/// # Errors
/// The file named when it cannot be read or differs from its first pass, or what `visit`
/// returns.
pub(super) fn read_text_chunks(path: &Path, scan: &TextScan, visit: &mut dyn FnMut(usize, PointTable) -> Result<()>) -> Result<()> {
    let mut shifts = Some(scan.shifts.clone());
    let mut rows = 0;
    let names = chunked_rows(path, scan.given_names.as_deref(), &mut shifts, &mut |first, chunk| {
        rows = first + chunk.first().map_or(0, |c| c.values.len());
        if rows > scan.points {
            return Err(PccnError::format(path, format!("holds more than the {} points first read", scan.points)));
        }
        visit(first, into_table_with(path, PointFormat::Text, [0.0; 3], chunk, Some(scan.colour_divisor))?)
    })?;
    if rows != scan.points || names != scan.names {
        return Err(PccnError::format(path, format!("changed while it was read: {rows} points, {} when first read", scan.points)));
    }
    Ok(())
}

/// Parses the file's rows into chunks of [`CHUNK_ROWS`] raw columns, every value kept relative
/// to its column's shift (`shifts`; when `None`, fixed by the first row, as the whole read
/// does); `visit(first_row, chunk)`. Returns the column names.
fn chunked_rows(
    path: &Path,
    names: Option<&[String]>,
    shifts: &mut Option<Vec<f64>>,
    visit: &mut dyn FnMut(usize, Vec<RawColumn>) -> Result<()>,
) -> Result<Vec<String>> {
    let mut chunk: Vec<RawColumn> = Vec::new();
    let mut first_row = 0;
    let mut values = Vec::new();
    let names = for_each_row(path, names, &mut |names, line, texts| {
        values.clear();
        for text in texts {
            values.push(parse_value(path, line, text)?);
        }
        let shifts = shifts.get_or_insert_with(|| names.iter().zip(&values).map(|(name, &v)| coordinate_shift(name, v)).collect());
        if shifts.len() != names.len() {
            return Err(PccnError::format(path, format!("line {line}: {} values, {} columns when first read", names.len(), shifts.len())));
        }
        if chunk.is_empty() {
            chunk = names
                .iter()
                .zip(shifts.iter())
                .map(|(name, &shift)| RawColumn { name: name.clone(), values: Vec::with_capacity(CHUNK_ROWS), range: Range::Free, shift })
                .collect();
        }
        for ((column, &value), &shift) in chunk.iter_mut().zip(&values).zip(shifts.iter()) {
            column.values.push((value - shift) as f32);
        }
        if chunk[0].values.len() == CHUNK_ROWS {
            let full = std::mem::take(&mut chunk);
            visit(first_row, full)?;
            first_row += CHUNK_ROWS;
        }
        Ok(())
    })?;
    if !chunk.is_empty() {
        visit(first_row, chunk)?;
    }
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_chunks_hold_the_whole_read, write_temp};
    use super::super::{PointChunks, ReadOptions, read_point_file};

    #[test]
    fn a_text_file_comes_in_chunks_with_the_whole_reads_values() {
        // Far coordinates, 8-bit colours that only pass 1.0 late in the file, a comment line.
        let mut text = String::from("# survey\nX Y Z R G B\n");
        for i in 0..150_000 {
            let colour = if i == 140_000 { 200.0 } else { (i % 100) as f32 / 100.0 };
            text += &format!("{:.3} {:.3} {} {colour} 0 0.5\n", 637_000.5 + i as f64 * 0.01, 4_850_000.25 - i as f64 * 0.02, i % 13);
        }
        let path = write_temp("chunks_far.txt", text.as_bytes());
        assert_chunks_hold_the_whole_read(&path, &ReadOptions::default());
        let whole = read_point_file(&path, &ReadOptions::default()).unwrap();
        assert!(whole.origin[0] > 600_000.0 && whole.colours().unwrap().iter().all(|c| (0.0..=1.0).contains(c)));

        let path = write_temp("chunks_named.csv", b"1,2,3,4\n5,6,7,8\n");
        let columns = Some(["x", "y", "z", "class"].map(String::from).to_vec());
        assert_chunks_hold_the_whole_read(&path, &ReadOptions { columns, format: None });
        assert_chunks_hold_the_whole_read(&write_temp("chunks_empty.xyz", b"# nothing\n"), &ReadOptions::default());
    }

    #[test]
    fn a_bad_row_is_found_before_any_chunk() {
        let mut text: String = (0..100_000).map(|i| format!("{i} 0 0\n")).collect();
        text += "1 2\n";
        let path = write_temp("chunks_bad.xyz", text.as_bytes());
        let error = PointChunks::open(&path, &ReadOptions::default()).err().expect("a short row").to_string();
        assert!(error.contains("chunks_bad.xyz") && error.contains("line 100001"), "{error}");
    }

    #[test]
    fn a_file_changed_between_the_passes_is_an_error() {
        let path = write_temp("chunks_changed.xyz", b"1 2 3\n4 5 6\n");
        let chunks = PointChunks::open(&path, &ReadOptions::default()).unwrap();
        std::fs::write(&path, b"1 2 3\n4 5 6\n7 8 9\n").unwrap();
        let error = chunks.for_each_chunk(|_, _| Ok(())).unwrap_err().to_string();
        assert!(error.contains("chunks_changed.xyz") && error.contains("first read"), "{error}");
    }
}
