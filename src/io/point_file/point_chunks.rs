//! A point file read in chunks of rows, for clouds larger than memory: LAS and LAZ, PLY (ascii,
//! and binary with fixed-size vertex records), text and `.npy` are decoded chunk by chunk after
//! a first pass that finds what the whole file decides (the points' origin and the colours'
//! range), so each chunk holds the same values as the file read whole. The other files (binary
//! PLY with lists in its records, KITTI `.bin` scans) are read whole once and handed out in
//! chunks.

use std::path::{Path, PathBuf};

use super::las_points::{LasScan, read_las_chunks, scan_las};
use super::npy_chunks::{NpyScan, read_npy_chunks, scan_npy};
use super::ply_chunks::{PlyScan, read_ply_chunks, scan_ply};
use super::text_chunks::{TextScan, read_text_chunks, scan_text};
use super::{PointFormat, PointTable, ReadOptions, read_point_file};
use crate::error::{PccnError, Result};

/// Rows per chunk of a file read whole.
const WHOLE_CHUNK_ROWS: usize = 1 << 16;

/// A point file opened for reading in chunks, as many times as wanted.
pub struct PointChunks {
    path: PathBuf,
    source: ChunkSource,
}

enum ChunkSource {
    /// LAS/LAZ: decoded again on every pass.
    Las(LasScan),
    /// PLY, ascii or of fixed-size binary vertex records: read again on every pass.
    Ply(PlyScan),
    /// Text: parsed again on every pass.
    Text(TextScan),
    /// A `.npy` array: read again on every pass.
    Npy(NpyScan),
    /// Any other format, held whole.
    Whole(PointTable),
}

impl PointChunks {
    /// Opens `path` (a first pass over a LAS/LAZ, PLY, text or `.npy` file; the whole read of
    /// a binary PLY with lists in its records and of a KITTI scan).
    ///
    /// # Errors
    /// As [`read_point_file`]: the file named for anything its reader rejects.
    pub fn open(path: &Path, options: &ReadOptions) -> Result<PointChunks> {
        let format = options.format.or_else(|| PointFormat::from_path(path));
        let source = match format {
            Some(PointFormat::Las) => ChunkSource::Las(scan_las(path)?),
            Some(PointFormat::Ply) => match scan_ply(path)? {
                Some(scan) => ChunkSource::Ply(scan),
                None => ChunkSource::Whole(read_point_file(path, options)?),
            },
            Some(PointFormat::Text) => ChunkSource::Text(scan_text(path, options.columns.as_deref())?),
            Some(PointFormat::Npy) => ChunkSource::Npy(scan_npy(path, options.columns.as_deref())?),
            _ => ChunkSource::Whole(read_point_file(path, options)?),
        };
        Ok(PointChunks { path: path.to_path_buf(), source })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Points in the file.
    pub fn len(&self) -> usize {
        match &self.source {
            ChunkSource::Las(scan) => scan.points,
            ChunkSource::Ply(scan) => scan.points,
            ChunkSource::Text(scan) => scan.points,
            ChunkSource::Npy(scan) => scan.points,
            ChunkSource::Whole(table) => table.len(),
        }
    }

    /// True for a file without points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The format the file is read as.
    pub fn format(&self) -> PointFormat {
        match &self.source {
            ChunkSource::Las(_) => PointFormat::Las,
            ChunkSource::Ply(_) => PointFormat::Ply,
            ChunkSource::Text(_) => PointFormat::Text,
            ChunkSource::Npy(_) => PointFormat::Npy,
            ChunkSource::Whole(table) => table.format,
        }
    }

    /// True when the file is decoded chunk by chunk (never held whole).
    pub fn streams(&self) -> bool {
        !matches!(self.source, ChunkSource::Whole(_))
    }

    /// Added to every chunk's x, y, z to get the file's coordinates ([`PointTable::origin`]).
    pub fn origin(&self) -> [f64; 3] {
        match &self.source {
            ChunkSource::Las(scan) => scan.origin,
            ChunkSource::Ply(scan) => scan.origin(),
            ChunkSource::Text(scan) => scan.origin(),
            ChunkSource::Npy(_) => [0.0; 3],
            ChunkSource::Whole(table) => table.origin,
        }
    }

    /// Calls `visit(first_row, chunk)` for the file's rows in order, in chunks of a few tens of
    /// thousands, every chunk with the same columns and origin.
    ///
    /// # Errors
    /// The file named when it cannot be read again or differs from its first pass (a file
    /// changed while it is read), or what `visit` returns.
    pub fn for_each_chunk(&self, mut visit: impl FnMut(usize, PointTable) -> Result<()>) -> Result<()> {
        match &self.source {
            ChunkSource::Las(scan) => {
                let mut rows = 0;
                read_las_chunks(&self.path, scan, &mut |first, chunk| {
                    rows = first + chunk.len();
                    if rows > scan.points {
                        return Err(PccnError::format(&self.path, format!("holds more than the {} points first read", scan.points)));
                    }
                    visit(first, chunk)
                })?;
                if rows != scan.points {
                    return Err(PccnError::format(&self.path, format!("holds {rows} points, {} when first read", scan.points)));
                }
                Ok(())
            }
            ChunkSource::Ply(scan) => read_ply_chunks(&self.path, scan, &mut visit),
            ChunkSource::Text(scan) => read_text_chunks(&self.path, scan, &mut visit),
            ChunkSource::Npy(scan) => read_npy_chunks(&self.path, scan, &mut visit),
            ChunkSource::Whole(table) => {
                for first in (0..table.len()).step_by(WHOLE_CHUNK_ROWS) {
                    visit(first, table.rows(first..(first + WHOLE_CHUNK_ROWS).min(table.len())))?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_chunks_hold_the_whole_read, write_temp};
    use super::*;

    /// A binary PLY of `n` vertices (double x y z far from zero, float colours in 0..=255, a
    /// uchar label) and a face element after them.
    fn binary_ply(n: usize, big_endian: bool) -> Vec<u8> {
        let format = if big_endian { "binary_big_endian" } else { "binary_little_endian" };
        let mut bytes = format!(
            "ply\nformat {format} 1.0\nelement vertex {n}\nproperty double x\nproperty double y\nproperty double z\n\
             property float red\nproperty float green\nproperty float blue\nproperty uchar label\n\
             element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        )
        .into_bytes();
        let put64 = |bytes: &mut Vec<u8>, v: f64| bytes.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
        let put32 = |bytes: &mut Vec<u8>, v: f32| bytes.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
        for i in 0..n {
            put64(&mut bytes, 637_000.5 + i as f64 * 0.01);
            put64(&mut bytes, 4_850_000.25 - i as f64 * 0.02);
            put64(&mut bytes, 200.0 + (i % 13) as f64);
            for c in 0..3 {
                put32(&mut bytes, ((i * 7 + c * 50) % 256) as f32);
            }
            bytes.push((i % 5) as u8);
        }
        bytes.extend([3u8]);
        for v in [0i32, 1, 2] {
            bytes.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
        }
        bytes
    }

    #[test]
    fn a_binary_ply_comes_in_chunks_with_the_whole_reads_values() {
        for big_endian in [false, true] {
            let path = write_temp(if big_endian { "chunks_be.ply" } else { "chunks_le.ply" }, &binary_ply(70_000, big_endian));
            let whole = assert_chunks_hold_the_whole_read(&path, &ReadOptions::default());
            assert_eq!(whole.len(), 70_000);
            assert!(whole.colours().unwrap().iter().all(|c| (0.0..=1.0).contains(c)), "float colours scaled as one file");
        }
    }

    #[test]
    fn damaged_binary_plys_are_errors_not_panics() {
        let bytes = binary_ply(40, false);
        let path = write_temp("chunks_damaged.ply", &bytes);
        let mut cases: Vec<Vec<u8>> = (0..bytes.len()).step_by(23).map(|cut| bytes[..cut].to_vec()).collect();
        for at in (0..bytes.len()).step_by(3) {
            for value in [0u8, b'9', 0xff] {
                let mut damaged = bytes.clone();
                damaged[at] = value;
                cases.push(damaged);
            }
        }
        for damaged in cases {
            std::fs::write(&path, &damaged).unwrap();
            let read = PointChunks::open(&path, &ReadOptions::default()).and_then(|chunks| chunks.for_each_chunk(|_, _| Ok(())));
            if let Err(e) = read {
                assert!(e.to_string().contains("chunks_damaged.ply"), "{e}");
            }
        }
    }

    #[test]
    fn a_short_binary_ply_is_read_whole_with_its_errors() {
        let mut bytes = binary_ply(10, false);
        bytes.truncate(bytes.len() - 60);
        let path = write_temp("chunks_short.ply", &bytes);
        let error = PointChunks::open(&path, &ReadOptions::default()).err().expect("truncated").to_string();
        assert!(error.contains("chunks_short.ply") && error.contains("truncated"), "{error}");
    }

    /// An ascii PLY of `n` vertices (far x y, uchar colours, a list in each vertex) after a
    /// face element.
    fn ascii_ply(n: usize) -> String {
        let mut text = format!(
            "ply\nformat ascii 1.0\ncomment by hand\nelement face 2\nproperty list uchar int vertex_indices\n\
             element vertex {n}\nproperty double x\nproperty double y\nproperty float z\nproperty uchar red\n\
             property uchar green\nproperty uchar blue\nproperty list uchar int extra\nend_header\n3 0 1 2\n3 1 2 0\n"
        );
        for i in 0..n {
            let (x, y) = (637_000.5 + i as f64 * 0.01, 4_850_000.25 - i as f64 * 0.02);
            text += &format!("{x:.3} {y:.3} {} {} {} {} 2 7 8\n", i % 13, i % 256, (i * 7) % 256, 40);
        }
        text
    }

    #[test]
    fn an_ascii_ply_comes_in_chunks_with_the_whole_reads_values() {
        let path = write_temp("chunks_ascii.ply", ascii_ply(150_000).as_bytes());
        let whole = assert_chunks_hold_the_whole_read(&path, &ReadOptions::default());
        assert_eq!((whole.len(), whole.names()), (150_000, vec!["x", "y", "z", "red", "green", "blue"]));
        assert!(whole.origin[0] > 600_000.0 && whole.colours().unwrap().iter().all(|c| (0.0..=1.0).contains(c)));
    }

    #[test]
    fn damaged_ascii_plys_are_errors_before_any_chunk() {
        let bytes = ascii_ply(30).into_bytes();
        let path = write_temp("chunks_ascii_damaged.ply", &bytes);
        for at in (0..bytes.len()).step_by(5) {
            for value in [b' ', b'\n', b'x', b'9'] {
                let mut damaged = bytes.clone();
                damaged[at] = value;
                std::fs::write(&path, &damaged).unwrap();
                let whole = read_point_file(&path, &ReadOptions::default());
                // Whatever the whole read rejects, the chunks reject too, naming the file.
                let chunked = PointChunks::open(&path, &ReadOptions::default()).and_then(|c| c.for_each_chunk(|_, _| Ok(())));
                assert_eq!(chunked.is_ok(), whole.is_ok(), "{chunked:?} vs {whole:?}");
                if let Err(e) = chunked {
                    assert!(e.to_string().contains("chunks_ascii_damaged.ply"), "{e}");
                }
            }
        }
    }

    #[test]
    fn a_file_read_whole_comes_in_chunks_of_its_rows() {
        // A KITTI scan: x y z intensity, float32.
        let bytes: Vec<u8> = (0..70_000).flat_map(|i| [i as f32, (i % 7) as f32, 0.5, 0.25]).flat_map(f32::to_le_bytes).collect();
        let path = write_temp("chunks.bin", &bytes);
        let chunks = PointChunks::open(&path, &ReadOptions::default()).unwrap();
        assert_eq!((chunks.len(), chunks.streams(), chunks.format()), (70_000, false, PointFormat::KittiBin));
        let mut seen = 0;
        chunks
            .for_each_chunk(|first, chunk| {
                assert_eq!(first, seen);
                assert_eq!(chunk.column("x").unwrap()[0], first as f32);
                seen += chunk.len();
                Ok(())
            })
            .unwrap();
        assert_eq!(seen, 70_000);
    }
}
