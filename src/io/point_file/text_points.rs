//! Delimited text points (`.xyz .txt .csv .pts`): one point a line, values separated by
//! whitespace or commas, an optional first line of column names, `#` and `//` comments,
//! blank lines, and Leica `.pts` point-count lines. Read line by line, never whole
//! (`text_chunks.rs` reads them in chunks of rows).

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use super::columns::{Range, RawColumn, default_names, into_table};
use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};

/// The next line without its `\n` or `\r\n` (bytes that are not UTF-8 replaced), or None at
/// the end. `buf` is reused between calls.
pub(super) fn next_line(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<Option<String>> {
    buf.clear();
    if reader.read_until(b'\n', buf)? == 0 {
        return Ok(None);
    }
    while matches!(buf.last(), Some(b'\n' | b'\r')) {
        buf.pop();
    }
    Ok(Some(String::from_utf8_lossy(buf).into_owned()))
}

/// The values of a line: split on commas when it has one (each value trimmed, quotes
/// dropped), else on ASCII whitespace (spaces, tabs).
fn split_values(text: &str) -> Vec<&str> {
    if text.contains(',') { text.split(',').map(|t| t.trim().trim_matches('"')).collect() } else { text.split_ascii_whitespace().collect() }
}

fn is_count_line(values: &[&str]) -> bool {
    values.len() == 1 && values[0].parse::<u64>().is_ok()
}

/// What the first data row fixed: the column names (so the width) and its line.
struct Layout {
    names: Vec<String>,
    first_line: usize,
}

/// Reads a text point file; `names` (from `--columns`) replaces a header line if there is one.
///
/// # Errors
/// Names the file, and the line, for a value that is not a number, a row whose number of
/// values differs from the first row's, or names whose count differs from the rows' width;
/// names the file for a column count with no default names.
pub(super) fn read_text(path: &Path, names: Option<&[String]>) -> Result<PointTable> {
    let mut columns: Vec<RawColumn> = Vec::new();
    let names = for_each_row(path, names, &mut |names, line, values| {
        if columns.is_empty() {
            columns = names.iter().map(|name| RawColumn::new(name.clone(), Range::Free)).collect();
        }
        for (column, text) in columns.iter_mut().zip(values) {
            column.push(parse_value(path, line, text)?);
        }
        Ok(())
    })?;
    if columns.is_empty() {
        columns = names.into_iter().map(|name| RawColumn::new(name, Range::Free)).collect();
    }
    into_table(path, PointFormat::Text, [0.0; 3], columns)
}

/// What [`for_each_row`] calls for a row: `(column_names, line, values)`.
pub(super) type RowVisitor<'a> = dyn FnMut(&[String], usize, &[&str]) -> Result<()> + 'a;

/// Calls `visit(column_names, line, values)` for every data row of the file in order, every
/// row as wide as the names; returns the names (also for a file without rows: `names`, the
/// header's, or x y z).
///
/// # Errors
/// As [`read_text`], except the values' parsing, which is the visitor's; or what it returns.
pub(super) fn for_each_row(path: &Path, names: Option<&[String]>, visit: &mut RowVisitor) -> Result<Vec<String>> {
    let file = File::open(path).map_err(|e| PccnError::io(path, e))?;
    let mut reader = BufReader::new(file);
    let is_pts = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("pts"));
    let bad = |line: usize, message: String| PccnError::format(path, format!("line {line}: {message}"));
    let mut buf = Vec::new();
    let mut line_no = 0usize;
    let mut header: Option<(usize, Vec<String>)> = None;
    let mut first_content = true;
    let mut pending_count: Option<(usize, String)> = None;
    let mut layout: Option<Layout> = None;
    while let Some(line) = next_line(&mut reader, &mut buf).map_err(|e| PccnError::io(path, e))? {
        line_no += 1;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') || text.starts_with("//") {
            continue;
        }
        let values = split_values(text);
        if std::mem::take(&mut first_content) {
            if values.iter().any(|v| v.parse::<f32>().is_err()) {
                header = Some((line_no, values.iter().map(|v| v.to_string()).collect()));
                continue;
            }
            if is_count_line(&values) {
                pending_count = Some((line_no, values[0].to_string()));
                continue;
            }
        }
        // A count line followed by rows of fewer than 3 values was a row of its own.
        if let Some((count_line, count)) = pending_count.take()
            && values.len() < 3
        {
            let layout = layout.get_or_insert(start_layout(path, names, header.as_ref(), count_line, 1)?);
            visit(&layout.names, count_line, &[count.as_str()])?;
        }
        if let Some(layout) = &layout {
            let width = layout.names.len();
            if values.len() != width {
                if is_pts && width >= 3 && is_count_line(&values) {
                    continue;
                }
                let message = format!("{} values, but line {} has {width}", values.len(), layout.first_line);
                return Err(bad(line_no, message));
            }
        }
        let layout = match &mut layout {
            Some(layout) => layout,
            empty => empty.insert(start_layout(path, names, header.as_ref(), line_no, values.len())?),
        };
        visit(&layout.names, line_no, &values)?;
    }
    Ok(match (layout, names, header) {
        (Some(layout), _, _) => layout.names,
        (None, Some(names), _) => names.to_vec(),
        (None, None, Some((_, header))) => header,
        (None, None, None) => ["x", "y", "z"].map(String::from).to_vec(),
    })
}

/// The layout the first data row (on `line`, `width` values wide) fixes: the names given, the
/// header's, or the defaults for its width.
fn start_layout(path: &Path, names: Option<&[String]>, header: Option<&(usize, Vec<String>)>, line: usize, width: usize) -> Result<Layout> {
    let bad = |message: String| PccnError::format(path, format!("line {line}: {message}"));
    let names = match (names, header) {
        (Some(names), _) => {
            if names.len() != width {
                return Err(bad(format!("{width} values, but {} column names were given", names.len())));
            }
            names.to_vec()
        }
        (None, Some((header_line, header))) => {
            if header.len() != width {
                return Err(bad(format!("{width} values, but the header on line {header_line} names {}", header.len())));
            }
            header.clone()
        }
        (None, None) => default_names(path, width).map_err(|e| match e {
            PccnError::Format { path, message } => PccnError::format(path, format!("line {line}: {message}")),
            other => other,
        })?,
    };
    Ok(Layout { names, first_line: line })
}

/// The value `text` on `line` as a number, or an error naming the file and line.
pub(super) fn parse_value(path: &Path, line: usize, text: &str) -> Result<f64> {
    text.parse::<f64>().map_err(|_| PccnError::format(path, format!("line {line}: `{text}` is not a number")))
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{shared_sample, write_temp};
    use super::super::{ReadOptions, read_point_file};
    use super::*;

    fn read(name: &str, text: &str) -> Result<PointTable> {
        read_point_file(&write_temp(name, text.as_bytes()), &ReadOptions::default())
    }

    #[test]
    fn header_and_commas() {
        let t = read("h.csv", "X, Y, Z, R, G, B, scalar_Label\r\n1, 2, 3, 255, 0, 51, 4\r\n\r\n4,5,6,0,255,0,1\r\n").unwrap();
        assert_eq!(t.format, PointFormat::Text);
        assert_eq!(t.names(), ["x", "y", "z", "red", "green", "blue", "label"]);
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(t.colours().unwrap(), [1.0, 0.0, 0.2, 0.0, 1.0, 0.0]);
        assert_eq!(t.labels("label").unwrap(), [4, 1]);
    }

    #[test]
    fn no_header_comments_and_defaults_by_count() {
        let t = read("n.xyz", "# a comment\n// another\n1 2 3 0.5\n\n  4\t5 6 0.25  \n").unwrap();
        assert_eq!(t.names(), ["x", "y", "z", "intensity"]);
        assert_eq!(t.column("intensity").unwrap(), [0.5, 0.25]);
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);

        let t = read("c.txt", "1 2 3 0.5 1 0\n").unwrap();
        assert_eq!(t.colours().unwrap(), [0.5, 1.0, 0.0], "colours already in 0..=1 are kept");

        let err = read("five.txt", "1 2 3 4 5\n").unwrap_err().to_string();
        assert!(err.contains("five.txt") && err.contains("line 1: 5 columns") && err.contains("--columns"), "{err}");

        let path = write_temp("named.txt", b"1 2 3 4 5\n");
        let columns = Some(["x", "y", "z", "reflectance", "class"].map(String::from).to_vec());
        let t = read_point_file(&path, &ReadOptions { columns, format: None }).unwrap();
        assert_eq!(t.names(), ["x", "y", "z", "intensity", "class"]);
    }

    #[test]
    fn a_bad_row_names_its_line() {
        let err = read("bad.txt", "x y z\n1 2 3\n# note\n4 5\n").unwrap_err().to_string();
        assert!(err.contains("bad.txt") && err.contains("line 4") && err.contains("line 2 has 3"), "{err}");
        let err = read("nan.txt", "1 2 3\n4 five 6\n").unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("`five`"), "{err}");
        let err = read("hdr.txt", "x y\n1 2 3\n").unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("header on line 1 names 2"), "{err}");
    }

    #[test]
    fn pts_count_lines_are_skipped() {
        let t = read("scan.pts", "2\n1 2 3 10 255 0 0\n4 5 6 20 0 255 0\n1\n7 8 9 30 0 0 255\n");
        let err = t.unwrap_err().to_string();
        assert!(err.contains("7 columns"), "Leica's x y z intensity r g b needs names: {err}");

        let path = write_temp("scan2.pts", b"2\n1 2 3\n4 5 6\n1\n7 8 9\n");
        let t = read_point_file(&path, &ReadOptions::default()).unwrap();
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);

        let err = read("count.xyz", "2\n1 2 3\n4 5 6\n1\n7 8 9\n").unwrap_err().to_string();
        assert!(err.contains("line 4"), "only .pts files have count lines after the first: {err}");
        assert_eq!(read("empty.pts", "0\n").unwrap().len(), 0);
        assert_eq!(read("empty.xyz", "").unwrap().names(), ["x", "y", "z"]);
    }

    #[test]
    fn s3dis_annotation_sample_reads() {
        let Some(dir) = shared_sample("s3dis/Area_1/hallway_1/Annotations") else { return };
        let Some(file) = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "txt"))
        else {
            return;
        };
        let t = read_point_file(&file, &ReadOptions::default()).unwrap();
        assert_eq!(t.names(), ["x", "y", "z", "red", "green", "blue"]);
        assert!(t.colours().unwrap().iter().all(|c| (0.0..=1.0).contains(c)));
    }

    #[test]
    fn damaged_files_are_errors_not_panics() {
        let bytes = b"x,y,z,r,g,b\r\n# c\r\n1,2,3,255,0,0\r\n4,5,6,0,255,0\r\n".to_vec();
        let path = write_temp("damaged.csv", &bytes);
        assert_eq!(read_point_file(&path, &ReadOptions::default()).unwrap().len(), 2);
        for at in 0..bytes.len() {
            for value in [b',', b' ', b'\n', b'#', b'9', b'x', 0xff] {
                let mut damaged = bytes.clone();
                damaged[at] = value;
                std::fs::write(&path, &damaged).unwrap();
                if let Err(e) = read_point_file(&path, &ReadOptions::default()) {
                    assert!(e.to_string().contains("damaged.csv"), "{e}");
                }
            }
        }
    }
}
