//! A binary cache of parsed S3DIS rooms, so the text is parsed once. One file per room,
//! invalidated when any annotation file of the room changes (name, size or modification time).
//!
//! File layout (little-endian): magic `PCCNS3D1`, the source fingerprint (u64), the point count
//! (u64), then positions `[n, 3]` f32, colours `[n, 3]` f32 and labels `[n]` u32.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};

use super::room_file::{S3disRoom, read_s3dis_room, room_name};
use crate::error::{PccnError, Result};
use crate::io::write_atomically;

const MAGIC: &[u8; 8] = b"PCCNS3D1";

/// Where a room came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Read from a valid cache file.
    Hit,
    /// Parsed from the text (no cache yet, or the source changed) and cached.
    Parsed,
}

/// Reads `room` (a folder holding `Annotations/`) from `cache_dir` when the cache is current,
/// else parses it and writes the cache. The cache file is `cache_dir/<Area_N>/<room>.bin`.
/// Rooms with skipped lines are cached too; the skipped count is not (it is reported when parsing).
pub fn read_s3dis_room_cached(room: &Path, cache_dir: &Path, skip_bad_lines: bool) -> Result<(S3disRoom, CacheOutcome)> {
    let fingerprint = source_fingerprint(room)?;
    let name = room_name(room);
    let cache_file = cache_dir.join(format!("{name}.bin"));
    if let Some(room) = read_cache(&cache_file, fingerprint, &name)? {
        return Ok((room, CacheOutcome::Hit));
    }
    let parsed = read_s3dis_room(room, skip_bad_lines)?;
    if let Some(parent) = cache_file.parent() {
        std::fs::create_dir_all(parent).map_err(|e| PccnError::io(parent, e))?;
    }
    write_atomically(&cache_file, &encode(&parsed, fingerprint))?;
    Ok((parsed, CacheOutcome::Parsed))
}

/// A hash of the names, sizes and modification times of the room's annotation files.
pub(crate) fn source_fingerprint(room: &Path) -> Result<u64> {
    let annotations = room.join("Annotations");
    let mut entries: Vec<(String, u64, Option<std::time::SystemTime>)> = Vec::new();
    for entry in std::fs::read_dir(&annotations).map_err(|e| PccnError::io(&annotations, e))? {
        let entry = entry.map_err(|e| PccnError::io(&annotations, e))?;
        let meta = entry.metadata().map_err(|e| PccnError::io(entry.path(), e))?;
        entries.push((entry.file_name().to_string_lossy().into_owned(), meta.len(), meta.modified().ok()));
    }
    entries.sort();
    let mut hasher = DefaultHasher::new();
    entries.hash(&mut hasher);
    Ok(hasher.finish())
}

fn encode(room: &S3disRoom, fingerprint: u64) -> Vec<u8> {
    let n = room.labels.len();
    let mut bytes = Vec::with_capacity(24 + n * 28);
    bytes.extend(MAGIC);
    bytes.extend(fingerprint.to_le_bytes());
    bytes.extend((n as u64).to_le_bytes());
    bytes.extend(room.positions.iter().flat_map(|v| v.to_le_bytes()));
    bytes.extend(room.colours.iter().flat_map(|v| v.to_le_bytes()));
    bytes.extend(room.labels.iter().flat_map(|v| v.to_le_bytes()));
    bytes
}

/// The cached room, or `None` when there is no cache or it is stale. A cache file that is
/// current but damaged is an error naming it (delete it to re-parse).
fn read_cache(path: &PathBuf, fingerprint: u64, name: &str) -> Result<Option<S3disRoom>> {
    let Ok(bytes) = std::fs::read(path) else { return Ok(None) };
    if bytes.len() < 24 || &bytes[..8] != MAGIC {
        return Err(PccnError::format(path, "not a pccn S3DIS cache file (delete it to re-parse the room)"));
    }
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
    if word(8) != fingerprint {
        return Ok(None);
    }
    let n = word(16) as usize;
    // Checked: a count whose size wraps around must not match the file's length.
    if n.checked_mul(28).and_then(|b| b.checked_add(24)) != Some(bytes.len()) {
        return Err(PccnError::format(path, format!("truncated cache file: {} bytes for {n} points (delete it to re-parse)", bytes.len())));
    }
    let floats = |from: usize, count: usize| -> Vec<f32> {
        bytes[from..from + count * 4].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
    };
    let positions = floats(24, n * 3);
    let colours = floats(24 + n * 12, n * 3);
    let labels = bytes[24 + n * 24..].chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
    Ok(Some(S3disRoom { name: name.to_string(), positions, colours, labels, skipped: vec![] }))
}
