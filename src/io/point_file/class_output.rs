//! Labelled clouds written back: a PLY with class colours and a `class` column, and a copy of a
//! LAS/LAZ file with new classifications. Both write beside the target, then rename.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::las_points::{batch_points, guarded, las_error, open};
use crate::error::{PccnError, Result};

/// Writes a labelled cloud as binary little-endian PLY: x y z as double when `origin` is
/// non-zero (x + origin), else float; red green blue uchar, `colours[c]` for a point of class
/// c; `class` as uchar when every class is below 256, else int.
///
/// # Errors
/// Names the file when `positions` are not 3 per class, a class has no colour or does not
/// fit an int, or the write fails.
pub fn write_class_ply(path: &Path, positions: &[f32], origin: [f64; 3], classes: &[u32], colours: &[[u8; 3]]) -> Result<()> {
    let max = classes.iter().copied().max().unwrap_or(0);
    let mut writer = ClassPlyWriter::create(path, classes.len(), origin, max, colours)?;
    writer.write(positions, classes)?;
    writer.finish()
}

/// A class PLY ([`write_class_ply`]'s layout) written chunk by chunk, for clouds that are not
/// held whole: the header names the points to come, the file is written beside itself and
/// renamed by [`ClassPlyWriter::finish`] once all of them are in (removed if it is dropped
/// before).
pub struct ClassPlyWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
    points: usize,
    written: usize,
    origin: [f64; 3],
    wide: bool,
    colours: Vec<[u8; 3]>,
}

impl ClassPlyWriter {
    /// Starts `path` for `points` points of classes up to `max_class`.
    ///
    /// # Errors
    /// Names the file when `max_class` does not fit a PLY int or the file cannot be created.
    pub fn create(path: &Path, points: usize, origin: [f64; 3], max_class: u32, colours: &[[u8; 3]]) -> Result<ClassPlyWriter> {
        if max_class > i32::MAX as u32 {
            return Err(PccnError::format(path, format!("class {max_class} does not fit a PLY int")));
        }
        let wide = max_class >= 256;
        let coordinate = if origin != [0.0; 3] { "double" } else { "float" };
        let class_type = if wide { "int" } else { "uchar" };
        let header = format!(
            "ply\nformat binary_little_endian 1.0\ncomment written by pccn\nelement vertex {points}\n\
             property {coordinate} x\nproperty {coordinate} y\nproperty {coordinate} z\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\nproperty {class_type} class\nend_header\n"
        );
        let tmp = temporary_beside(path)?;
        let file = File::create(&tmp).map_err(|e| PccnError::io(path, e))?;
        let mut writer = ClassPlyWriter {
            path: path.to_path_buf(),
            tmp,
            out: Some(BufWriter::with_capacity(1 << 20, file)),
            points,
            written: 0,
            origin,
            wide,
            colours: colours.to_vec(),
        };
        writer.put(header.as_bytes())?;
        Ok(writer)
    }

    fn put(&mut self, bytes: &[u8]) -> Result<()> {
        use std::io::Write;
        let out = self.out.as_mut().expect("open until finished");
        out.write_all(bytes).map_err(|e| PccnError::io(&self.path, e))
    }

    /// Appends points: `[m, 3]` positions and their `m` classes.
    ///
    /// # Errors
    /// Names the file when `positions` are not 3 per class, a class has no colour or is wider
    /// than `create` was told, more points come than it was told, or the write fails.
    pub fn write<C: Copy + Into<u32>>(&mut self, positions: &[f32], classes: &[C]) -> Result<()> {
        let m = classes.len();
        if positions.len() != 3 * m {
            return Err(PccnError::format(&self.path, format!("{} coordinates for {m} classes", positions.len())));
        }
        if self.written + m > self.points {
            return Err(PccnError::format(&self.path, format!("more than the {} points its header names", self.points)));
        }
        let double = self.origin != [0.0; 3];
        let record = if double { 24 } else { 12 } + 3 + if self.wide { 4 } else { 1 };
        let mut bytes = Vec::with_capacity(m * record);
        for (i, (p, &class)) in positions.chunks_exact(3).zip(classes).enumerate() {
            let class: u32 = class.into();
            let Some(colour) = self.colours.get(class as usize) else {
                let message = format!("point {} has class {class} but {} class colours were given", self.written + i, self.colours.len());
                return Err(PccnError::format(&self.path, message));
            };
            if !self.wide && class >= 256 {
                return Err(PccnError::format(&self.path, format!("point {}'s class {class} is wider than a uchar", self.written + i)));
            }
            for (&v, o) in p.iter().zip(self.origin) {
                if double {
                    bytes.extend((f64::from(v) + o).to_le_bytes());
                } else {
                    bytes.extend(v.to_le_bytes());
                }
            }
            bytes.extend(colour);
            if self.wide {
                bytes.extend((class as i32).to_le_bytes());
            } else {
                bytes.push(class as u8);
            }
        }
        self.put(&bytes)?;
        self.written += m;
        Ok(())
    }

    /// Flushes, syncs and renames the file into place.
    ///
    /// # Errors
    /// Names the file when fewer points were written than its header names, or a write fails.
    pub fn finish(mut self) -> Result<()> {
        if self.written != self.points {
            return Err(PccnError::format(&self.path, format!("{} points written, its header names {}", self.written, self.points)));
        }
        let out = self.out.take().expect("open until finished");
        let file = out.into_inner().map_err(|e| PccnError::io(&self.path, e.into_error()))?;
        file.sync_all().map_err(|e| PccnError::io(&self.path, e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| PccnError::io(&self.path, e))
    }
}

impl Drop for ClassPlyWriter {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Copies the LAS/LAZ file `source` to `dest` (LAZ when `dest` ends in `.laz`, else LAS) with
/// point i's classification set to `classes[i]`; every other field is copied byte for byte.
///
/// # Errors
/// Names the files when the counts differ, a class does not fit the point format's
/// classification (8 bits in LAS 1.4 formats 6 and up, else 5 bits: 0..=31), or a read or
/// write fails. `dest` is written beside itself and renamed, so it is never left half-written.
pub fn write_las_classes<C: Copy + Into<u32>>(source: &Path, dest: &Path, classes: &[C]) -> Result<()> {
    let (mut reader, mut batch) = guarded(source, || open(source))?;
    let header = reader.header().clone();
    let format = *header.point_format();
    let declared = header.number_of_points();
    if declared != classes.len() as u64 {
        let message = format!("{} has {declared} points but {} classes were given", source.display(), classes.len());
        return Err(PccnError::format(dest, message));
    }
    let (limit, bits) = if format.is_extended { (255, 8) } else { (31, 5) };
    if let Some((i, c)) = classes.iter().map(|&c| c.into()).enumerate().find(|&(_, c)| c > limit) {
        let message = format!(
            "point {i}'s class {c} does not fit the {bits}-bit classification (0..={limit}) of {}'s point format",
            source.display()
        );
        return Err(PccnError::format(dest, message));
    }
    let mut builder = las::Builder::from(header);
    builder.point_format.is_compressed = dest.extension().is_some_and(|e| e.eq_ignore_ascii_case("laz"));
    builder.vlrs.retain(|vlr| !las::laz::is_laszip_vlr(vlr));
    let header = builder.into_header().map_err(|e| las_error(dest, e))?;

    let tmp = temporary_beside(dest)?;
    let result = guarded(source, || {
        let file = File::create(&tmp).map_err(|e| PccnError::io(dest, e))?;
        let mut writer = las::Writer::new(BufWriter::new(file), header).map_err(|e| las_error(dest, e))?;
        let mut done = 0usize;
        loop {
            let read = reader.fill_points(batch_points(&batch), &mut batch).map_err(|e| las_error(source, e))? as usize;
            if read == 0 {
                break;
            }
            let batch_classes = classes
                .get(done..done + read)
                .ok_or_else(|| PccnError::format(source, format!("holds more points than its header's {declared}")))?;
            let record_len = batch.record_len();
            let class_byte = if format.is_extended { 16 } else { 15 };
            for (record, &class) in batch.resize_for(read).chunks_exact_mut(record_len).zip(batch_classes) {
                let class: u32 = class.into();
                if let Some(byte) = record.get_mut(class_byte) {
                    // Legacy formats keep the synthetic, key-point and withheld bits above the class.
                    *byte = if format.is_extended { class as u8 } else { (*byte & 0b1110_0000) | class as u8 };
                }
            }
            writer.write_points(&batch).map_err(|e| las_error(dest, e))?;
            done += read;
        }
        if done != classes.len() {
            return Err(PccnError::format(source, format!("holds {done} points, its header says {declared}")));
        }
        let file = writer.into_inner().map_err(|e| las_error(dest, e))?;
        let file = file.into_inner().map_err(|e| PccnError::io(dest, e.into_error()))?;
        file.sync_all().map_err(|e| PccnError::io(dest, e))?;
        std::fs::rename(&tmp, dest).map_err(|e| PccnError::io(dest, e))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A hidden temporary path in `dest`'s folder.
fn temporary_beside(dest: &Path) -> Result<PathBuf> {
    let name = dest.file_name().ok_or_else(|| PccnError::format(dest, "not a file path"))?;
    let dir = dest.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Ok(dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id())))
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{shared_sample, temp};
    use super::super::{PointTable, ReadOptions, read_point_file};
    use super::*;

    fn read(path: &Path) -> PointTable {
        read_point_file(path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
    }

    const PALETTE: [[u8; 3]; 3] = [[255, 0, 0], [0, 255, 0], [0, 0, 51]];

    #[test]
    fn class_ply_round_trip() {
        let path = temp("classes.ply");
        let positions = [1.0, 2.0, 3.0, -4.5, 5.0, 6.25, 0.0, 0.0, 0.0];
        write_class_ply(&path, &positions, [0.0; 3], &[2, 0, 1], &PALETTE).unwrap();
        let t = read(&path);
        assert_eq!(t.names(), ["x", "y", "z", "red", "green", "blue", "class"]);
        assert_eq!(t.positions().unwrap(), positions);
        assert_eq!(t.colours().unwrap(), [0.0, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(t.labels("class").unwrap(), [2, 0, 1]);
        assert!(std::fs::read(&path).unwrap().windows(11).any(|w| w == b"uchar class"));
    }

    #[test]
    fn class_ply_with_origin_and_wide_classes() {
        let path = temp("wide.ply");
        let palette = vec![[7u8, 8, 9]; 300];
        write_class_ply(&path, &[0.25, -0.5, 1.0], [500_000.0, 4_000_000.0, 100.0], &[299], &palette).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.windows(15).any(|w| w == b"property double"), "coordinates as double");
        assert!(bytes.windows(9).any(|w| w == b"int class"), "class as int");
        let t = read(&path);
        // Read back relative to a shifted origin, nothing lost.
        let back: Vec<f64> = t.positions().unwrap().iter().zip(t.origin).map(|(&p, o)| f64::from(p) + o).collect();
        assert_eq!(back, [500_000.25, 4_000_000.0 - 0.5, 101.0]);
        assert_eq!(t.labels("class").unwrap(), [299]);
    }

    #[test]
    fn class_ply_errors_name_the_file() {
        let path = temp("bad_classes.ply");
        let err = write_class_ply(&path, &[0.0; 6], [0.0; 3], &[0], &PALETTE).unwrap_err().to_string();
        assert!(err.contains("bad_classes.ply") && err.contains("6 coordinates for 1 classes"), "{err}");
        let err = write_class_ply(&path, &[0.0; 3], [0.0; 3], &[3], &PALETTE).unwrap_err().to_string();
        assert!(err.contains("class 3") && err.contains("3 class colours"), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn las_classes_into_las_and_laz() {
        let Some(source) = shared_sample("las/simple.las") else { return };
        let before = read(&source);
        let classes: Vec<u32> = (0..before.len() as u32).map(|i| i % 32).collect();
        for name in ["reclassified.las", "reclassified.laz"] {
            let dest = temp(name);
            write_las_classes(&source, &dest, &classes).unwrap();
            let after = read(&dest);
            assert_eq!(after.labels("classification").unwrap(), classes, "{name}");
            assert_eq!(after.names(), before.names(), "{name}");
            for column in ["x", "y", "z", "intensity", "return_number", "red", "green", "blue"] {
                assert_eq!(after.column(column), before.column(column), "{name}: {column}");
            }
            assert_eq!(after.origin, before.origin);
        }
        let (las, laz) = (std::fs::read(temp("reclassified.las")).unwrap(), std::fs::read(temp("reclassified.laz")).unwrap());
        // Byte 104 of a LAS header is the point format; LAZ sets its top bit.
        assert_eq!((las[104], laz[104]), (3, 0x83), "point format 3, compressed in the .laz");
        assert!(laz.len() < las.len() * 3 / 4, "{} vs {} bytes", laz.len(), las.len());

        // LAZ back to LAS.
        let dest = temp("from_laz.las");
        write_las_classes(&temp("reclassified.laz"), &dest, &vec![1u32; classes.len()]).unwrap();
        assert!(read(&dest).labels("classification").unwrap().iter().all(|&c| c == 1));
    }

    #[test]
    fn las_classes_must_match_and_fit() {
        let Some(source) = shared_sample("las/simple.las") else { return };
        let dest = temp("refused.las");
        let err = write_las_classes(&source, &dest, &[1u32, 2]).unwrap_err().to_string();
        assert!(err.contains("refused.las") && err.contains("1065 points but 2 classes"), "{err}");
        let mut classes = vec![0u32; 1065];
        classes[7] = 32;
        let err = write_las_classes(&source, &dest, &classes).unwrap_err().to_string();
        assert!(err.contains("point 7's class 32") && err.contains("5-bit"), "{err}");
        assert!(!dest.exists());

        let Some(source) = shared_sample("las/simple1_4.las") else { return };
        let n = read(&source).len();
        let dest = temp("wide_classes.las");
        write_las_classes(&source, &dest, &vec![200u32; n]).unwrap();
        assert!(read(&dest).labels("classification").unwrap().iter().all(|&c| c == 200));
        let err = write_las_classes(&source, &dest, &vec![256u32; n]).unwrap_err().to_string();
        assert!(err.contains("8-bit"), "{err}");
    }
}
