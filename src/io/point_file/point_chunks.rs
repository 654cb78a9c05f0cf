//! A point file read in chunks of rows, for clouds larger than memory: LAS and LAZ are decoded
//! batch by batch after a first pass that finds what the whole file decides (the points' origin
//! and the colours' range), so each chunk holds the same values as the file read whole. The
//! other formats are read whole once and handed out in chunks.

use std::path::{Path, PathBuf};

use super::las_points::{LasScan, read_las_chunks, scan_las};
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
    /// Any other format, held whole.
    Whole(PointTable),
}

impl PointChunks {
    /// Opens `path` (a first pass over a LAS/LAZ file; the whole read of any other).
    ///
    /// # Errors
    /// As [`read_point_file`]: the file named for anything its reader rejects.
    pub fn open(path: &Path, options: &ReadOptions) -> Result<PointChunks> {
        let format = options.format.or_else(|| PointFormat::from_path(path));
        let source = match format {
            Some(PointFormat::Las) => ChunkSource::Las(scan_las(path)?),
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
            ChunkSource::Whole(table) => table.len(),
        }
    }

    /// True for a file without points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True when the file is decoded chunk by chunk (never held whole).
    pub fn streams(&self) -> bool {
        matches!(self.source, ChunkSource::Las(_))
    }

    /// Added to every chunk's x, y, z to get the file's coordinates ([`PointTable::origin`]).
    pub fn origin(&self) -> [f64; 3] {
        match &self.source {
            ChunkSource::Las(scan) => scan.origin,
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
    use super::super::test_support::write_temp;
    use super::*;

    #[test]
    fn a_file_read_whole_comes_in_chunks_of_its_rows() {
        let text: String = (0..70_000).map(|i| format!("{i} {} 0.5\n", i % 7)).collect();
        let path = write_temp("chunks.xyz", text.as_bytes());
        let chunks = PointChunks::open(&path, &ReadOptions::default()).unwrap();
        assert_eq!((chunks.len(), chunks.streams()), (70_000, false));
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
