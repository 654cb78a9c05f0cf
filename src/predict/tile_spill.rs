//! A large cloud's points on disk, tile after tile: written in one pass over the file (each
//! tile's points gathered in a small buffer and written at the tile's place), read back one
//! tile at a time. The file is hidden beside the predictions and removed when dropped.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use crate::error::{PccnError, Result};

/// Bytes a tile gathers before they are written.
const BUFFER_BYTES: usize = 16 << 10;

/// The points of one tile as read back.
pub struct SpilledPoints {
    /// `[m, values]`: x, y, z, then the attributes (colour, intensity).
    pub values: Vec<f32>,
    /// The file row of each point, `[m]`.
    pub rows: Vec<u32>,
    /// The grid cell of each point, `[m]`.
    pub cells: Vec<u32>,
}

/// The spill file of one cloud.
pub struct TileSpill {
    path: PathBuf,
    file: File,
    /// f32 values per point (3 + attributes).
    values: usize,
    /// Record index where each tile starts, and one past the last.
    starts: Vec<u64>,
    /// Records written per tile.
    written: Vec<u64>,
    buffers: Vec<Vec<u8>>,
}

impl TileSpill {
    /// A new spill file in `dir` for tiles of `counts` points, `values` floats per point.
    ///
    /// # Errors
    /// The file cannot be created (naming it).
    pub fn create(dir: &Path, stem: &str, counts: &[u64], values: usize) -> Result<TileSpill> {
        let path = dir.join(format!(".{stem}.tiles.{}.tmp", std::process::id()));
        let file = File::options().read(true).write(true).create(true).truncate(true).open(&path).map_err(|e| PccnError::io(&path, e))?;
        let mut starts = Vec::with_capacity(counts.len() + 1);
        starts.push(0u64);
        for &c in counts {
            starts.push(starts.last().unwrap() + c);
        }
        Ok(TileSpill { path, file, values, starts, written: vec![0; counts.len()], buffers: vec![Vec::new(); counts.len()] })
    }

    fn record_bytes(&self) -> usize {
        4 * self.values + 8
    }

    /// Adds a point to `tile`: its `values` (x, y, z and attributes), file row and cell.
    ///
    /// # Errors
    /// The tile already holds the points it was made for (a file that changed while it was
    /// read), or a write fails.
    pub fn push(&mut self, tile: usize, values: &[f32], row: u32, cell: u32) -> Result<()> {
        debug_assert_eq!(values.len(), self.values);
        let pending = self.buffers[tile].len() / self.record_bytes();
        if self.starts[tile] + self.written[tile] + pending as u64 >= self.starts[tile + 1] {
            return Err(PccnError::format(&self.path, "more points fell in a tile than were counted: did the input change while read?"));
        }
        let buffer = &mut self.buffers[tile];
        for v in values {
            buffer.extend(v.to_le_bytes());
        }
        buffer.extend(row.to_le_bytes());
        buffer.extend(cell.to_le_bytes());
        if buffer.len() >= BUFFER_BYTES {
            self.flush(tile)?;
        }
        Ok(())
    }

    fn flush(&mut self, tile: usize) -> Result<()> {
        let record = self.record_bytes() as u64;
        let buffer = std::mem::take(&mut self.buffers[tile]);
        let at = (self.starts[tile] + self.written[tile]) * record;
        self.file.write_all_at(&buffer, at).map_err(|e| PccnError::io(&self.path, e))?;
        self.written[tile] += buffer.len() as u64 / record;
        Ok(())
    }

    /// Writes what every tile still holds; then every tile must be complete.
    ///
    /// # Errors
    /// A write fails, or a tile got fewer points than counted.
    pub fn finish_writing(&mut self) -> Result<()> {
        for tile in 0..self.buffers.len() {
            self.flush(tile)?;
            self.buffers[tile] = Vec::new();
            if self.starts[tile] + self.written[tile] != self.starts[tile + 1] {
                return Err(PccnError::format(
                    &self.path,
                    "fewer points fell in a tile than were counted: did the input change while read?",
                ));
            }
        }
        Ok(())
    }

    /// The points of `tile`.
    ///
    /// # Errors
    /// A read fails (naming the spill file).
    pub fn read(&self, tile: usize) -> Result<SpilledPoints> {
        let record = self.record_bytes();
        let count = (self.starts[tile + 1] - self.starts[tile]) as usize;
        let mut bytes = vec![0u8; count * record];
        self.file.read_exact_at(&mut bytes, self.starts[tile] * record as u64).map_err(|e| PccnError::io(&self.path, e))?;
        let mut points = SpilledPoints {
            values: Vec::with_capacity(count * self.values),
            rows: Vec::with_capacity(count),
            cells: Vec::with_capacity(count),
        };
        let word = |b: &[u8]| [b[0], b[1], b[2], b[3]];
        for r in bytes.chunks_exact(record) {
            points.values.extend(r[..4 * self.values].chunks_exact(4).map(|b| f32::from_le_bytes(word(b))));
            points.rows.push(u32::from_le_bytes(word(&r[4 * self.values..])));
            points.cells.push(u32::from_le_bytes(word(&r[4 * self.values + 4..])));
        }
        Ok(points)
    }
}

impl Drop for TileSpill {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_come_back_by_tile_and_the_file_goes() {
        let dir = std::env::temp_dir();
        let mut spill = TileSpill::create(&dir, "spill-test", &[3000, 0, 2], 4).unwrap();
        for i in 0..3000u32 {
            spill.push(0, &[i as f32, 1.0, 2.0, 0.5], i, i % 7).unwrap();
            if i % 1500 == 0 {
                spill.push(2, &[-(i as f32), 0.0, 0.0, 0.0], 100_000 + i, 9).unwrap();
            }
        }
        assert!(spill.push(2, &[0.0; 4], 0, 0).is_err(), "a third point in a tile of two");
        spill.finish_writing().unwrap();
        let first = spill.read(0).unwrap();
        assert_eq!(first.rows.len(), 3000);
        assert_eq!((first.values[4 * 2999], first.rows[2999], first.cells[2999]), (2999.0, 2999, 2999 % 7));
        assert!(spill.read(1).unwrap().rows.is_empty());
        assert_eq!(spill.read(2).unwrap().rows, [100_000, 101_500]);
        let path = spill.path.clone();
        assert!(path.exists());
        drop(spill);
        assert!(!path.exists());
    }
}
