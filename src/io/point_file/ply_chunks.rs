//! PLY files read in chunks of vertices: ascii files, and binary files whose vertex records have
//! a fixed size (no list property in them or in the elements before them). A first pass finds
//! what the whole file decides (the shift of far coordinates, from the first vertex; the scaling
//! of float colours, from their largest value), so each chunk holds the values of the file read
//! whole. Other binary PLY files are read whole ([`super::PointChunks`] falls back).

use std::fs::File;
use std::io::{BufReader, Seek};
use std::os::unix::fs::FileExt;
use std::path::Path;

use super::columns::{RawColumn, colour_divisor, coordinate_shift, free_colour_max, has_free_colour, into_table_with};
use super::ply_header::{Element, Encoding, Header, Property, read_header};
use super::ply_reader::{for_each_ascii_vertex, vertex_columns};
use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};

/// Vertex records decoded per chunk.
const CHUNK_RECORDS: usize = 1 << 16;

/// What a first pass over a PLY file found.
#[derive(Clone, Debug)]
pub(super) struct PlyScan {
    body: Body,
    /// Vertices in the file.
    pub points: usize,
    vertex: Element,
    /// Per scalar property, what its values are kept relative to.
    shifts: Vec<f64>,
    /// What free-range colour values are divided by.
    free_colour_divisor: f32,
}

/// Where the vertices lie.
#[derive(Clone, Copy, Debug)]
enum Body {
    /// Fixed-size records from byte `start`, `size` bytes each.
    Binary { start: u64, size: usize, big_endian: bool },
    /// Lines after the header (and the elements before the vertices).
    Ascii,
}

/// The first pass, or `None` when the file is not one this reader streams (no vertex element,
/// binary list properties, too short for its header's counts: the whole read gives the error).
///
/// # Errors
/// The file cannot be opened or read, or its header is malformed (naming the file); for an
/// ascii file, any error of the whole read (a bad vertex line named).
pub(super) fn scan_ply(path: &Path) -> Result<Option<PlyScan>> {
    let file = File::open(path).map_err(|e| PccnError::io(path, e))?;
    let length = file.metadata().map_err(|e| PccnError::io(path, e))?.len();
    let mut reader = BufReader::new(file);
    let header = read_header(path, &mut reader)?;
    let Some(vertex_at) = header.elements.iter().position(|e| e.name == "vertex") else { return Ok(None) };
    if !header.elements[vertex_at].properties.iter().any(|p| matches!(p, Property::Scalar { .. })) {
        return Ok(None);
    }
    let big_endian = match header.encoding {
        Encoding::Binary { big_endian } => big_endian,
        Encoding::Ascii => return scan_ascii(path, &header, vertex_at, &mut reader).map(Some),
    };
    let mut start = reader.stream_position().map_err(|e| PccnError::io(path, e))?;
    for element in &header.elements[..vertex_at] {
        let Some(size) = element.fixed_size() else { return Ok(None) };
        let Some(next) = (size as u64).checked_mul(element.count).and_then(|b| b.checked_add(start)) else { return Ok(None) };
        start = next;
    }
    let vertex = header.elements[vertex_at].clone();
    let size = match vertex.fixed_size() {
        Some(size) if size > 0 => size,
        _ => return Ok(None),
    };
    let fits = (size as u64).checked_mul(vertex.count).and_then(|b| b.checked_add(start)).is_some_and(|end| end <= length);
    let (Ok(points), true) = (usize::try_from(vertex.count), fits) else { return Ok(None) };
    let body = Body::Binary { start, size, big_endian };
    let mut scan = PlyScan { body, points, vertex, shifts: vec![], free_colour_divisor: 1.0 };
    // The first vertex fixes the shifts (as the whole read's first value does); the colours'
    // largest value, their scaling: only float colours need that pass over the records.
    let file = reader.into_inner();
    if points == 0 {
        return Ok(Some(scan));
    }
    let first = scan.decode(&file, path, 0..1, None)?;
    scan.shifts = first.iter().map(|c| c.shift).collect();
    if has_free_colour(&first) {
        let mut max = 0.0f32;
        for begin in (0..points).step_by(CHUNK_RECORDS) {
            max = max.max(free_colour_max(&scan.decode(&file, path, begin..(begin + CHUNK_RECORDS).min(points), Some(&scan.shifts))?));
        }
        scan.free_colour_divisor = colour_divisor(max);
    }
    Ok(Some(scan))
}

impl PlyScan {
    /// Added to every chunk's x, y, z to get the file's coordinates.
    pub fn origin(&self) -> [f64; 3] {
        let mut origin = [0.0; 3];
        let names = self.vertex.properties.iter().filter_map(|p| match p {
            Property::Scalar { name, .. } => Some(name),
            Property::List { .. } => None,
        });
        for (name, shift) in names.zip(&self.shifts) {
            if let Some(axis) = ["x", "y", "z"].iter().position(|a| name.trim().eq_ignore_ascii_case(a)) {
                origin[axis] += shift;
            }
        }
        origin
    }

    /// The records `rows` decoded into the vertex's scalar columns, kept relative to `shifts`
    /// (`None`: each column's first value decides, as in the whole read).
    fn decode(&self, file: &File, path: &Path, rows: std::ops::Range<usize>, shifts: Option<&[f64]>) -> Result<Vec<RawColumn>> {
        let Body::Binary { start, size, big_endian } = self.body else {
            return Err(PccnError::format(path, "ascii vertices are read in order, not by offset"));
        };
        let mut bytes = vec![0u8; rows.len() * size];
        file.read_exact_at(&mut bytes, start + (rows.start * size) as u64).map_err(|e| PccnError::io(path, e))?;
        let mut columns = Vec::new();
        let mut offset = 0;
        for property in &self.vertex.properties {
            let Property::Scalar { name, ty } = property else { continue };
            let mut column = RawColumn::new(name.clone(), ty.range());
            let shift = shifts.map(|s| s[columns.len()]);
            column.values.reserve_exact(rows.len());
            for record in bytes.chunks_exact(size) {
                let value = ty.decode(record.get(offset..).unwrap_or_default(), big_endian).unwrap_or(f64::NAN);
                match shift {
                    Some(shift) => column.values.push((value - shift) as f32),
                    None => column.push(value),
                }
            }
            if let Some(shift) = shift {
                column.shift = shift;
            }
            offset += ty.size();
            columns.push(column);
        }
        Ok(columns)
    }
}

/// The second pass: the vertices in chunks, each as a table with the whole read's columns and
/// scaling; `visit(first_row, table)`.
pub(super) fn read_ply_chunks(path: &Path, scan: &PlyScan, visit: &mut dyn FnMut(usize, PointTable) -> Result<()>) -> Result<()> {
    let into_table = |raw| into_table_with(path, PointFormat::Ply, [0.0; 3], raw, Some(scan.free_colour_divisor));
    let file = File::open(path).map_err(|e| PccnError::io(path, e))?;
    if let Body::Ascii = scan.body {
        let mut reader = BufReader::new(file);
        let header = read_header(path, &mut reader)?;
        let vertex_at = header.elements.iter().position(|e| e.name == "vertex");
        let Some(vertex_at) = vertex_at.filter(|&at| header.elements[at] == scan.vertex) else {
            return Err(PccnError::format(path, "changed while it was read: the vertex element is not the one first read"));
        };
        let mut shifts = Some(scan.shifts.clone());
        return ascii_chunks(path, &header, vertex_at, &mut reader, &mut shifts, &mut |first, raw| visit(first, into_table(raw)?));
    }
    for begin in (0..scan.points).step_by(CHUNK_RECORDS) {
        let raw = scan.decode(&file, path, begin..(begin + CHUNK_RECORDS).min(scan.points), Some(&scan.shifts))?;
        visit(begin, into_table(raw)?)?;
    }
    Ok(())
}

/// The first pass over an ascii PLY file whose header `reader` has just read.
fn scan_ascii(path: &Path, header: &Header, vertex_at: usize, reader: &mut BufReader<File>) -> Result<PlyScan> {
    let vertex = header.elements[vertex_at].clone();
    let (mut max, mut points) = (0.0f32, 0usize);
    let mut shifts = None;
    ascii_chunks(path, header, vertex_at, reader, &mut shifts, &mut |_, raw| {
        max = max.max(free_colour_max(&raw));
        points += raw.first().map_or(0, |c| c.values.len());
        Ok(())
    })?;
    let shifts = shifts.unwrap_or_else(|| vec![0.0; vertex_columns(&vertex).0.len()]);
    Ok(PlyScan { body: Body::Ascii, points, vertex, shifts, free_colour_divisor: colour_divisor(max) })
}

/// Parses an ascii body into chunks of [`CHUNK_RECORDS`] vertices as raw columns, every value
/// kept relative to its column's shift (`shifts`; when `None`, fixed by the first vertex, as
/// the whole read does); `visit(first_row, chunk)`.
fn ascii_chunks(
    path: &Path,
    header: &Header,
    vertex_at: usize,
    reader: &mut BufReader<File>,
    shifts: &mut Option<Vec<f64>>,
    visit: &mut dyn FnMut(usize, Vec<RawColumn>) -> Result<()>,
) -> Result<()> {
    let (template, _) = vertex_columns(&header.elements[vertex_at]);
    let mut chunk: Vec<RawColumn> = Vec::new();
    let mut first_row = 0;
    for_each_ascii_vertex(path, header, vertex_at, reader, &mut |values| {
        let shifts = shifts.get_or_insert_with(|| template.iter().zip(values).map(|(c, &v)| coordinate_shift(&c.name, v)).collect());
        if chunk.is_empty() {
            chunk = template
                .iter()
                .zip(shifts.iter())
                .map(|(c, &shift)| RawColumn { values: Vec::with_capacity(CHUNK_RECORDS), shift, ..c.clone() })
                .collect();
        }
        for ((column, &value), &shift) in chunk.iter_mut().zip(values).zip(shifts.iter()) {
            column.values.push((value - shift) as f32);
        }
        if chunk[0].values.len() == CHUNK_RECORDS {
            visit(first_row, std::mem::take(&mut chunk))?;
            first_row += CHUNK_RECORDS;
        }
        Ok(())
    })?;
    if !chunk.is_empty() {
        visit(first_row, chunk)?;
    }
    Ok(())
}
