//! Test helpers: files written to a temporary folder, and the shared real-file samples.

use std::path::{Path, PathBuf};

use super::{PointChunks, PointTable, ReadOptions, read_point_file};

/// A path named `name` in this test process's temporary folder.
pub(super) fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pccn-point-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Writes `bytes` to a temporary file named `name` and returns its path.
pub(super) fn write_temp(name: &str, bytes: &[u8]) -> PathBuf {
    let path = temp(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// The shared sample `relative` (under `shared/data/`), or None with a notice when absent.
pub(super) fn shared_sample(relative: &str) -> Option<PathBuf> {
    let path = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/")).join(relative);
    if path.exists() {
        Some(path)
    } else {
        // Written to the stderr handle, which the test harness does not capture, so that the
        // run shows the skip even when the test passes.
        use std::io::Write;
        let test = std::thread::current().name().unwrap_or("a test").to_string();
        let _ = writeln!(
            std::io::stderr(),
            "NOTICE ({test}): sample {} is absent; skipped the part of this test that reads it",
            path.display()
        );
        None
    }
}

/// Reads `path` whole and in chunks, checks that it streams and that every chunk holds the whole
/// read's rows, with its column names and origin; returns the whole read.
pub(super) fn assert_chunks_hold_the_whole_read(path: &Path, options: &ReadOptions) -> PointTable {
    let whole = read_point_file(path, options).unwrap();
    let chunks = PointChunks::open(path, options).unwrap();
    assert!(chunks.streams(), "{} streams", path.display());
    assert_eq!((chunks.len(), chunks.origin(), chunks.format()), (whole.len(), whole.origin, whole.format));
    let mut rows = 0;
    chunks
        .for_each_chunk(|first, chunk| {
            assert_eq!((first, chunk.names(), chunk.origin), (rows, whole.names(), whole.origin));
            for name in whole.names() {
                assert_eq!(chunk.column(name).unwrap(), &whole.column(name).unwrap()[first..first + chunk.len()], "{name}");
            }
            rows += chunk.len();
            Ok(())
        })
        .unwrap();
    assert_eq!(rows, whole.len());
    whole
}
