//! PLY (ascii, binary little- and big-endian) data: the `vertex` element's scalar properties
//! become columns; other elements, before or after it, and list properties are skipped.
//!
//! No allocation is sized by a count the header declares: binary counts are checked against
//! the bytes that follow, ascii columns grow line by line. `ply_chunks.rs` reads the vertices in
//! chunks.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use super::columns::{RawColumn, into_table};
use super::ply_header::{Element, Encoding, Header, Property, Scalar, read_header};
use super::text_points::next_line;
use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};

/// Reads the scalar properties of a PLY file's `vertex` element.
///
/// # Errors
/// Names the file for a missing `ply` line, an unknown format or type, a header line it cannot
/// read (with its number), no `vertex` element, truncated data (vertices declared and found),
/// and an ascii vertex line with too few or too many values (with its number).
pub(super) fn read_ply(path: &Path) -> Result<PointTable> {
    let file = File::open(path).map_err(|e| PccnError::io(path, e))?;
    let mut reader = BufReader::new(file);
    let header = read_header(path, &mut reader)?;
    let vertex_at = header.elements.iter().position(|e| e.name == "vertex").ok_or_else(|| {
        let names: Vec<&str> = header.elements.iter().map(|e| e.name.as_str()).collect();
        PccnError::format(path, format!("no `vertex` element (the header declares: [{}])", names.join(", ")))
    })?;
    let columns = match header.encoding {
        Encoding::Ascii => read_ascii(path, &header, vertex_at, &mut reader)?,
        Encoding::Binary { big_endian } => {
            let mut body = Vec::new();
            reader.read_to_end(&mut body).map_err(|e| PccnError::io(path, e))?;
            read_binary(path, &header.elements, vertex_at, &body, big_endian)?
        }
    };
    into_table(path, PointFormat::Ply, [0.0; 3], columns)
}

/// Empty columns for the vertex element's scalar properties, and each property's column.
pub(super) fn vertex_columns(vertex: &Element) -> (Vec<RawColumn>, Vec<Option<usize>>) {
    let mut columns = Vec::new();
    let slots = vertex
        .properties
        .iter()
        .map(|p| match p {
            Property::Scalar { name, ty } => {
                columns.push(RawColumn::new(name.clone(), ty.range()));
                Some(columns.len() - 1)
            }
            Property::List { .. } => None,
        })
        .collect();
    (columns, slots)
}

fn truncated(path: &Path, declared: u64, found: u64) -> PccnError {
    let message = format!("truncated: the header declares {declared} vertices but the file holds {found}");
    PccnError::format(path, message)
}

fn read_ascii(path: &Path, header: &Header, vertex_at: usize, reader: &mut impl BufRead) -> Result<Vec<RawColumn>> {
    let (mut columns, _) = vertex_columns(&header.elements[vertex_at]);
    for_each_ascii_vertex(path, header, vertex_at, reader, &mut |values| {
        columns.iter_mut().zip(values).for_each(|(column, &value)| column.push(value));
        Ok(())
    })?;
    Ok(columns)
}

/// Reads an ascii PLY body after its header: skips the elements before the vertices and calls
/// `visit(values)` with each vertex's scalar values, in the order of its scalar properties.
///
/// # Errors
/// Names the file for a body that ends early, and the line of a vertex with too few or too many
/// values or a value that is not a number; or what `visit` returns.
pub(super) fn for_each_ascii_vertex(
    path: &Path,
    header: &Header,
    vertex_at: usize,
    reader: &mut impl BufRead,
    visit: &mut dyn FnMut(&[f64]) -> Result<()>,
) -> Result<()> {
    let mut buf = Vec::new();
    let mut line_no = header.lines;
    let mut next = |line_no: &mut usize| -> Result<Option<String>> {
        let line = next_line(reader, &mut buf).map_err(|e| PccnError::io(path, e))?;
        *line_no += 1;
        Ok(line)
    };
    for element in &header.elements[..vertex_at] {
        let mut seen = 0u64;
        while seen < element.count {
            let Some(line) = next(&mut line_no)? else {
                let message = format!("the file ends in element `{}` after {seen} of its {} lines", element.name, element.count);
                return Err(PccnError::format(path, message));
            };
            seen += u64::from(!line.trim().is_empty());
        }
    }
    let vertex = &header.elements[vertex_at];
    let bad = |line: usize, message: String| PccnError::format(path, format!("line {line}: {message}"));
    let mut values = Vec::new();
    let mut found = 0u64;
    while found < vertex.count {
        let line = next(&mut line_no)?.ok_or_else(|| truncated(path, vertex.count, found))?;
        let mut tokens = line.split_ascii_whitespace().peekable();
        if tokens.peek().is_none() {
            continue;
        }
        values.clear();
        for property in &vertex.properties {
            let (name, token) = match property {
                Property::Scalar { name, .. } | Property::List { name, .. } => (name, tokens.next()),
            };
            let token = token.ok_or_else(|| bad(line_no, format!("vertex {found} has too few values (none for property `{name}`)")))?;
            let value: f64 =
                token.parse().map_err(|_| bad(line_no, format!("property `{name}` of vertex {found} is `{token}`, not a number")))?;
            match property {
                Property::Scalar { .. } => values.push(value),
                Property::List { .. } => {
                    if !(value >= 0.0 && value.fract() == 0.0) {
                        return Err(bad(line_no, format!("list `{name}` has length {value}")));
                    }
                    for _ in 0..value as u64 {
                        tokens.next().ok_or_else(|| bad(line_no, format!("vertex {found} has too few values for list `{name}`")))?;
                    }
                }
            }
        }
        if tokens.next().is_some() {
            let message = format!("vertex {found} has more values than its {} properties", vertex.properties.len());
            return Err(bad(line_no, message));
        }
        visit(&values)?;
        found += 1;
    }
    Ok(())
}

/// Why a binary record could not be walked.
enum Walk {
    End,
    BadCount { list: String, count: f64 },
}

/// Walks one record starting at `pos`, calling `scalar` with each scalar property's index and
/// bytes; returns where the next record starts.
fn walk_record(
    properties: &[Property],
    body: &[u8],
    mut pos: usize,
    big_endian: bool,
    mut scalar: impl FnMut(usize, Scalar, &[u8]),
) -> std::result::Result<usize, Walk> {
    for (index, property) in properties.iter().enumerate() {
        let rest = body.get(pos..).ok_or(Walk::End)?;
        let size = match property {
            Property::Scalar { ty, .. } => {
                if rest.len() < ty.size() {
                    return Err(Walk::End);
                }
                scalar(index, *ty, rest);
                ty.size()
            }
            Property::List { name, count, item } => {
                let n = count.decode(rest, big_endian).ok_or(Walk::End)?;
                if n < 0.0 {
                    return Err(Walk::BadCount { list: name.clone(), count: n });
                }
                (n as usize).checked_mul(item.size()).and_then(|s| s.checked_add(count.size())).ok_or(Walk::End)?
            }
        };
        pos = pos.checked_add(size).filter(|&p| p <= body.len()).ok_or(Walk::End)?;
    }
    Ok(pos)
}

fn read_binary(path: &Path, elements: &[Element], vertex_at: usize, body: &[u8], big_endian: bool) -> Result<Vec<RawColumn>> {
    let mut pos = 0usize;
    for element in &elements[..vertex_at] {
        pos = skip_binary(path, element, body, pos, big_endian)?;
    }
    let body = body.get(pos..).unwrap_or_default();
    let vertex = &elements[vertex_at];
    let (mut columns, slots) = vertex_columns(vertex);
    match vertex.fixed_size() {
        Some(0) => {}
        Some(size) => {
            let need = u128::from(vertex.count) * size as u128;
            if need > body.len() as u128 {
                return Err(truncated(path, vertex.count, (body.len() / size) as u64));
            }
            let n = vertex.count as usize;
            let mut offset = 0;
            for (property, slot) in vertex.properties.iter().zip(&slots) {
                if let (Property::Scalar { ty, .. }, Some(column)) = (property, slot) {
                    let column = &mut columns[*column];
                    column.values.reserve_exact(n);
                    for record in body[..n * size].chunks_exact(size) {
                        let bytes = record.get(offset..).unwrap_or_default();
                        column.push(ty.decode(bytes, big_endian).unwrap_or(f64::NAN));
                    }
                    offset += ty.size();
                }
            }
        }
        None => {
            let mut pos = 0;
            for found in 0..vertex.count {
                let walked = walk_record(&vertex.properties, body, pos, big_endian, |index, ty, bytes| {
                    if let Some(Some(column)) = slots.get(index) {
                        columns[*column].push(ty.decode(bytes, big_endian).unwrap_or(f64::NAN));
                    }
                });
                pos = match walked {
                    Ok(pos) => pos,
                    Err(Walk::End) => return Err(truncated(path, vertex.count, found)),
                    Err(Walk::BadCount { list, count }) => {
                        let message = format!("vertex {found}: list `{list}` has length {count}");
                        return Err(PccnError::format(path, message));
                    }
                };
            }
        }
    }
    Ok(columns)
}

/// Where the records of `element`, starting at `pos`, end.
fn skip_binary(path: &Path, element: &Element, body: &[u8], pos: usize, big_endian: bool) -> Result<usize> {
    let left = body.len().saturating_sub(pos);
    if let Some(size) = element.fixed_size() {
        let need = u128::from(element.count) * size as u128;
        if need > left as u128 {
            let message = format!(
                "truncated: element `{}` declares {} records of {size} bytes ({need} bytes) but {left} bytes follow",
                element.name, element.count
            );
            return Err(PccnError::format(path, message));
        }
        return Ok(pos + need as usize);
    }
    let mut pos = pos;
    for record in 0..element.count {
        pos = match walk_record(&element.properties, body, pos, big_endian, |_, _, _| {}) {
            Ok(pos) => pos,
            Err(Walk::End) => {
                let message = format!("truncated: the file ends in record {record} of {} of element `{}`", element.count, element.name);
                return Err(PccnError::format(path, message));
            }
            Err(Walk::BadCount { list, count }) => {
                let message = format!("element `{}` record {record}: list `{list}` has length {count}", element.name);
                return Err(PccnError::format(path, message));
            }
        };
    }
    Ok(pos)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{shared_sample, write_temp};
    use super::super::{ReadOptions, read_point_file};
    use super::*;

    fn read(path: &Path) -> Result<PointTable> {
        read_point_file(path, &ReadOptions::default())
    }

    fn ply(name: &str, header: &str, body: &[u8]) -> std::path::PathBuf {
        let mut bytes = header.as_bytes().to_vec();
        bytes.extend(body);
        write_temp(name, &bytes)
    }

    #[test]
    fn big_endian_doubles_and_uchar_colour() {
        let header = "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\n\
                      property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
        let mut body = Vec::new();
        for (xyz, rgb) in [([1.5f64, -2.0, 3.25], [255u8, 0, 51]), ([4.0, 5.0, 6.0], [0, 255, 0])] {
            xyz.iter().for_each(|v| body.extend(v.to_be_bytes()));
            body.extend(rgb);
        }
        let t = read(&ply("be.ply", header, &body)).unwrap();
        assert_eq!(t.format, PointFormat::Ply);
        assert_eq!(t.positions().unwrap(), [1.5, -2.0, 3.25, 4.0, 5.0, 6.0]);
        assert_eq!(t.colours().unwrap(), [1.0, 0.0, 0.2, 0.0, 1.0, 0.0]);
    }

    /// Little-endian vertices with properties in an odd order: blue z intensity x red y green label.
    fn odd_vertices() -> (String, Vec<u8>) {
        let header = "element vertex 2\nproperty uchar blue\nproperty float z\nproperty ushort intensity\n\
                      property float32 x\nproperty uint8 red\nproperty float y\nproperty uchar green\nproperty int label\n";
        let mut body = Vec::new();
        for (i, &(x, y, z)) in [(1.0f32, 2.0f32, 3.0f32), (4.0, 5.0, 6.0)].iter().enumerate() {
            body.push(255 * i as u8);
            body.extend(z.to_le_bytes());
            body.extend((65535u16 * i as u16).to_le_bytes());
            body.extend(x.to_le_bytes());
            body.push(0);
            body.extend(y.to_le_bytes());
            body.push(255);
            body.extend((7 + i as i32).to_le_bytes());
        }
        (header.into(), body)
    }

    /// Two faces with `list uchar int` vertex indices and a float after the list.
    fn faces() -> (String, Vec<u8>) {
        let header = "element face 2\nproperty list uchar int vertex_indices\nproperty float quality\n";
        let mut body = Vec::new();
        for (indices, quality) in [(vec![0i32, 1, 0], 0.5f32), (vec![1, 0, 1, 0], 1.5)] {
            body.push(indices.len() as u8);
            indices.iter().for_each(|i| body.extend(i.to_le_bytes()));
            body.extend(quality.to_le_bytes());
        }
        (header.into(), body)
    }

    fn check_odd(t: &PointTable) {
        assert_eq!(t.names(), ["blue", "z", "intensity", "x", "red", "y", "green", "label"]);
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(t.colours().unwrap(), [0.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
        assert_eq!(t.column("intensity").unwrap(), [0.0, 1.0]);
        assert_eq!(t.labels("label").unwrap(), [7, 8]);
    }

    #[test]
    fn odd_property_order_with_faces_after_the_vertices() {
        let ((vertex_header, vertex_body), (face_header, face_body)) = (odd_vertices(), faces());
        let header = format!("ply\nformat binary_little_endian 1.0\n{vertex_header}{face_header}end_header\n");
        let t = read(&ply("after.ply", &header, &[vertex_body, face_body].concat())).unwrap();
        check_odd(&t);
    }

    #[test]
    fn faces_before_the_vertices_are_walked() {
        let ((vertex_header, vertex_body), (face_header, face_body)) = (odd_vertices(), faces());
        let header = format!("ply\nformat binary_little_endian 1.0\n{face_header}{vertex_header}end_header\n");
        let t = read(&ply("before.ply", &header, &[face_body, vertex_body].concat())).unwrap();
        check_odd(&t);
    }

    #[test]
    fn a_list_inside_the_vertex_element_is_skipped() {
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n\
                      property list uint8 float tex\nproperty float y\nproperty float z\nend_header\n";
        let mut body = Vec::new();
        for (x, n) in [(1.0f32, 2u8), (4.0, 0)] {
            body.extend(x.to_le_bytes());
            body.push(n);
            (0..n).for_each(|_| body.extend(9.0f32.to_le_bytes()));
            body.extend((x + 1.0).to_le_bytes());
            body.extend((x + 2.0).to_le_bytes());
        }
        let t = read(&ply("vlist.ply", header, &body)).unwrap();
        assert_eq!(t.names(), ["x", "y", "z"]);
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);

        let err = read(&ply("vlist_cut.ply", header, &body[..body.len() - 2])).unwrap_err().to_string();
        assert!(err.contains("vlist_cut.ply") && err.contains("declares 2") && err.contains("holds 1"), "{err}");
    }

    #[test]
    fn ascii_cloudcompare_names_comments_and_faces_before() {
        let text = "ply\nformat ascii 1.0\ncomment made by hand\nobj_info CloudCompare\n\
                    element face 1\nproperty list uchar int vertex_indices\n\
                    element vertex 2\nproperty float x\nproperty float y\nproperty float z\n\
                    property float scalar_intensity\nproperty float scalar_label\nend_header\n\
                    3 0 1 1\n1 2 3 0.5 4\n\n-1 -2 -3 0.25 0\n";
        let t = read(&write_temp("cc.ply", text.as_bytes())).unwrap();
        assert_eq!(t.names(), ["x", "y", "z", "intensity", "label"]);
        assert_eq!(t.positions().unwrap(), [1.0, 2.0, 3.0, -1.0, -2.0, -3.0]);
        assert_eq!(t.column("intensity").unwrap(), [0.5, 0.25]);
        assert_eq!(t.labels("label").unwrap(), [4, 0]);
    }

    #[test]
    fn crlf_header_before_binary_data() {
        let header = "ply\r\nformat binary_little_endian 1.0\r\ncomment crlf\r\nelement vertex 1\r\n\
                      property float x\r\nproperty float y\r\nproperty float z\r\nend_header\r\n";
        // The data starts with the bytes of `\n\r`, which a reader that eats one line ending too
        // many would swallow.
        let x = f32::from_le_bytes([b'\n', b'\r', 0, 0x3f]);
        let body: Vec<u8> = [x, 13.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let t = read(&ply("crlf.ply", header, &body)).unwrap();
        assert_eq!(t.positions().unwrap(), [x, 13.0, 0.0]);

        let text = "ply\r\nformat ascii 1.0\r\nelement vertex 1\r\nproperty float x\r\nproperty float y\r\n\
                    property float z\r\nend_header\r\n1 2 3\r\n";
        assert_eq!(read(&write_temp("crlf_ascii.ply", text.as_bytes())).unwrap().positions().unwrap(), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn truncated_and_overdeclared_data_are_clean_errors() {
        let header = |n: u64| {
            format!(
                "ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n\
                 property float z\nend_header\n"
            )
        };
        let body = [0u8; 24 + 5];
        let err = read(&ply("cut.ply", &header(3), &body)).unwrap_err().to_string();
        assert!(err.contains("cut.ply") && err.contains("declares 3 vertices") && err.contains("holds 2"), "{err}");

        let err = read(&ply("huge.ply", &header(4_000_000_000), &body)).unwrap_err().to_string();
        assert!(err.contains("huge.ply") && err.contains("declares 4000000000"), "{err}");

        let faces = "ply\nformat binary_little_endian 1.0\nelement face 4000000000\n\
                     property list uchar int vertex_indices\nelement vertex 1\nproperty float x\nend_header\n";
        let err = read(&ply("huge_faces.ply", faces, &[3, 0, 0, 0, 0])).unwrap_err().to_string();
        assert!(err.contains("huge_faces.ply") && err.contains("element `face`"), "{err}");

        let text = "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n\
                    property float z\nend_header\n1 2 3\n4 5 6\n";
        let err = read(&write_temp("huge_ascii.ply", text.as_bytes())).unwrap_err().to_string();
        assert!(err.contains("huge_ascii.ply") && err.contains("declares 4000000000") && err.contains("holds 2"), "{err}");
    }

    #[test]
    fn ascii_lines_with_wrong_value_counts_name_the_line() {
        let head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        for (body, want) in [("1 2 3\n4 5\n", "line 9"), ("1 2 3 4\n4 5 6\n", "line 8"), ("1 2 3\n4 x 6\n", "line 9")] {
            let err = read(&write_temp("short.ply", format!("{head}{body}").as_bytes())).unwrap_err().to_string();
            assert!(err.contains("short.ply") && err.contains(want), "{body:?}: {err}");
        }
    }

    #[test]
    fn every_shared_sample_reads_or_names_itself() {
        let Some(dir) = shared_sample("ply") else { return };
        let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        files.extend(std::fs::read_dir(dir.join("emptyIO")).unwrap().map(|e| e.unwrap().path()));
        let mut read_ok = 0;
        for path in files.iter().filter(|p| p.extension().is_some_and(|e| e == "ply")) {
            match read(path) {
                Ok(t) => {
                    assert_eq!(t.positions().unwrap().len(), 3 * t.len(), "{}", path.display());
                    read_ok += 1;
                }
                Err(e) => assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}"),
            }
        }
        assert!(read_ok >= 8, "{read_ok} samples read");

        let bunny = read(&dir.join("bunny.ply")).unwrap();
        assert_eq!((bunny.len(), bunny.names()), (8171, vec!["x", "y", "z", "confidence", "intensity"]));
        assert_eq!(read(&dir.join("cube_blender_uv_meshlab.ply")).unwrap().len(), 24);
        assert_eq!(read(&dir.join("emptyIO/ply_empty_bin.ply")).unwrap().len(), 0);
        assert_eq!(read(&dir.join("emptyIO/ply_points_bin.ply")).unwrap().len(), 8);
    }

    #[test]
    fn shared_binary_and_ascii_points_agree() {
        let Some(dir) = shared_sample("ply") else { return };
        let binary = read(&dir.join("points_bin.ply")).unwrap().positions().unwrap();
        for name in ["points_ascii.ply", "points_ascii_with_lists.ply"] {
            let ascii = read(&dir.join(name)).unwrap().positions().unwrap();
            assert_eq!(ascii.len(), 15, "{name}");
            assert!(binary.iter().zip(&ascii).all(|(a, b)| (a - b).abs() < 1e-6), "{name}: {binary:?} vs {ascii:?}");
        }
        let (a, b) = (dir.join("emptyIO/ply_points_ascii.ply"), dir.join("emptyIO/ply_points_bin.ply"));
        let (a, b) = (read(&a).unwrap().positions().unwrap(), read(&b).unwrap().positions().unwrap());
        assert!(a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-6), "{a:?} vs {b:?}");
    }

    #[test]
    fn damaged_files_are_errors_not_panics() {
        let ((vertex_header, vertex_body), (face_header, face_body)) = (odd_vertices(), faces());
        let binary =
            [format!("ply\nformat binary_big_endian 1.0\n{face_header}{vertex_header}end_header\n").into_bytes(), face_body, vertex_body]
                .concat();
        let ascii = b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int v\nelement vertex 2\n\
                      property float x\nproperty list char uchar l\nproperty float y\nend_header\n3 0 1 1\n1 2 1 2 3\n-1 0 -2\n";
        for (name, bytes) in [("damaged_bin.ply", binary), ("damaged_ascii.ply", ascii.to_vec())] {
            let mut cases: Vec<Vec<u8>> = (0..bytes.len()).map(|cut| bytes[..cut].to_vec()).collect();
            for at in 0..bytes.len() {
                for value in [0u8, b' ', b'\n', b'9', b'-', 0x80, 0xff] {
                    let mut damaged = bytes.clone();
                    damaged[at] = value;
                    cases.push(damaged);
                }
            }
            let path = write_temp(name, &bytes);
            assert_eq!(read(&path).unwrap().len(), 2, "{name} reads undamaged");
            for damaged in cases {
                std::fs::write(&path, &damaged).unwrap();
                if let Err(e) = read(&path) {
                    assert!(e.to_string().contains(name), "{e}");
                }
            }
        }
    }
}
