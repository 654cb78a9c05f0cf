//! NumPy `.npy` (format 1.0 and 2.0): little-endian float32, float64 and int64 arrays in C order.

use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::atomic::write_atomically;
use crate::error::{PccnError, Result};

/// The element data of an array read from a `.npy` file.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    /// `<f4`
    F32(Vec<f32>),
    /// `<f8`
    F64(Vec<f64>),
    /// `<i8`
    I64(Vec<i64>),
}

/// An array read from a `.npy` file.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// The shape, outermost axis first.
    pub shape: Vec<usize>,
    /// The elements in C order.
    pub data: NpyData,
}

impl NpyArray {
    /// The elements as f32 (float64 is rounded, int64 converted).
    pub fn to_f32(&self) -> Vec<f32> {
        match &self.data {
            NpyData::F32(v) => v.clone(),
            NpyData::F64(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::I64(v) => v.iter().map(|&x| x as f32).collect(),
        }
    }
}

/// Writes a float32 array of `shape` (C order).
pub fn write_npy_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<()> {
    check_len(path, shape, data.len())?;
    let mut bytes = header("<f4", shape);
    bytes.extend(data.iter().flat_map(|v| v.to_le_bytes()));
    write_atomically(path, &bytes)
}

/// Writes an int64 array of `shape` (C order).
pub fn write_npy_i64(path: &Path, shape: &[usize], data: &[i64]) -> Result<()> {
    check_len(path, shape, data.len())?;
    let mut bytes = header("<i8", shape);
    bytes.extend(data.iter().flat_map(|v| v.to_le_bytes()));
    write_atomically(path, &bytes)
}

fn check_len(path: &Path, shape: &[usize], len: usize) -> Result<()> {
    let expected: usize = shape.iter().product();
    if expected != len {
        return Err(PccnError::format(path, format!("shape {shape:?} needs {expected} elements, got {len}")));
    }
    Ok(())
}

/// Magic, version 1.0 and the header dict padded so the data starts on a 64-byte boundary.
fn header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend((dict.len() as u16).to_le_bytes());
    bytes.extend(dict.as_bytes());
    bytes
}

/// The element type of a `.npy` array pccn reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NpyDtype {
    /// `<f4`
    F32,
    /// `<f8`
    F64,
    /// `<i8`
    I64,
}

impl NpyDtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            NpyDtype::F32 => 4,
            NpyDtype::F64 | NpyDtype::I64 => 8,
        }
    }

    /// The element in `bytes` (exactly [`NpyDtype::size`] of them) as f32: float64 rounded,
    /// int64 converted.
    pub fn to_f32(self, bytes: &[u8]) -> f32 {
        match self {
            NpyDtype::F32 => f32::from_le_bytes(bytes.try_into().unwrap_or_default()),
            NpyDtype::F64 => f64::from_le_bytes(bytes.try_into().unwrap_or_default()) as f32,
            NpyDtype::I64 => i64::from_le_bytes(bytes.try_into().unwrap_or_default()) as f32,
        }
    }
}

/// Where a `.npy` file's array lies: its shape, element type and first data byte.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyLayout {
    /// The shape, outermost axis first.
    pub shape: Vec<usize>,
    /// The element type.
    pub dtype: NpyDtype,
    /// The byte offset of the first element.
    pub data_start: u64,
}

/// Reads a `.npy` file's header only, checking that the file holds exactly the data its shape
/// needs.
///
/// # Errors
/// As [`read_npy`].
pub fn read_npy_layout(path: &Path) -> Result<NpyLayout> {
    let mut file = std::fs::File::open(path).map_err(|e| PccnError::io(path, e))?;
    let length = file.metadata().map_err(|e| PccnError::io(path, e))?.len();
    let bad = |message: String| PccnError::format(path, message);
    let mut lead = [0u8; 12];
    let lead_len = (length.min(12)) as usize;
    file.read_exact(&mut lead[..lead_len]).map_err(|e| PccnError::io(path, e))?;
    if lead_len < 10 || &lead[..6] != b"\x93NUMPY" {
        return Err(bad("not a .npy file (missing the \\x93NUMPY magic)".into()));
    }
    let (header_len, header_start) = match lead[6] {
        1 => (u64::from(u16::from_le_bytes([lead[8], lead[9]])), 10u64),
        2 | 3 if lead_len >= 12 => (u64::from(u32::from_le_bytes([lead[8], lead[9], lead[10], lead[11]])), 12),
        v => return Err(bad(format!("unsupported .npy format version {v}"))),
    };
    let data_start = header_start + header_len;
    if length < data_start {
        return Err(bad("header runs past the end of the file".into()));
    }
    // Sized by the file's length, checked above, not by the count alone.
    let mut dict = vec![0u8; header_len as usize];
    file.seek(SeekFrom::Start(header_start)).and_then(|_| file.read_exact(&mut dict)).map_err(|e| PccnError::io(path, e))?;
    let dict = std::str::from_utf8(&dict).map_err(|_| bad("header is not text".into()))?;
    let descr = dict_value(dict, "descr").ok_or_else(|| bad(format!("header has no 'descr': {dict}")))?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let fortran = dict_value(dict, "fortran_order").ok_or_else(|| bad("header has no 'fortran_order'".into()))?;
    if fortran.trim() != "False" {
        return Err(bad("Fortran-ordered arrays are not supported; save with np.ascontiguousarray".into()));
    }
    let shape = parse_shape(dict).ok_or_else(|| bad(format!("cannot read the shape in header {dict}")))?;
    let dtype = match descr {
        "<f4" | "f4" => NpyDtype::F32,
        "<f8" | "f8" => NpyDtype::F64,
        "<i8" | "i8" => NpyDtype::I64,
        other => {
            return Err(bad(format!(
                "dtype '{other}' is not supported (expected little-endian float32 '<f4', float64 '<f8' or int64 '<i8')"
            )));
        }
    };
    // Checked: a shape whose size wraps around must not match a short file.
    let needed = shape.iter().try_fold(dtype.size() as u64, |n: u64, &d| n.checked_mul(d as u64));
    let held = length - data_start;
    if needed != Some(held) {
        let needed = needed.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string());
        return Err(bad(format!("shape {shape:?} needs {needed} bytes of data but the file holds {held}")));
    }
    Ok(NpyLayout { shape, dtype, data_start })
}

/// Reads a little-endian float32, float64 or int64 array in C order.
///
/// # Errors
/// Names the file for a missing file, a bad magic or header, Fortran order, another dtype
/// (big-endian, integers other than int64, objects), or a data size that disagrees with the shape
/// (computed without overflow).
pub fn read_npy(path: &Path) -> Result<NpyArray> {
    let layout = read_npy_layout(path)?;
    let mut file = std::fs::File::open(path).map_err(|e| PccnError::io(path, e))?;
    let mut payload = Vec::new();
    file.seek(SeekFrom::Start(layout.data_start)).and_then(|_| file.read_to_end(&mut payload)).map_err(|e| PccnError::io(path, e))?;
    let data = match layout.dtype {
        NpyDtype::F32 => NpyData::F32(payload.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()),
        NpyDtype::F64 => NpyData::F64(payload.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()),
        NpyDtype::I64 => NpyData::I64(payload.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap())).collect()),
    };
    Ok(NpyArray { shape: layout.shape, data })
}

/// The raw text of `key`'s value in the header dict, up to the next top-level comma.
fn dict_value<'a>(dict: &'a str, key: &str) -> Option<&'a str> {
    let start = dict.find(&format!("'{key}'"))? + key.len() + 2;
    let rest = dict[start..].trim_start().strip_prefix(':')?.trim_start();
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim())
}

fn parse_shape(dict: &str) -> Option<Vec<usize>> {
    let start = dict.find("'shape'")?;
    let open = start + dict[start..].find('(')?;
    let close = open + dict[open..].find(')')?;
    dict[open + 1..close].split(',').map(str::trim).filter(|s| !s.is_empty()).map(|s| s.parse().ok()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("pccn-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn f32_and_i64_round_trip() {
        let path = temp("a.npy");
        write_npy_f32(&path, &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.5]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!((bytes.len() - 24) % 64, 0, "data is 64-byte aligned");
        let a = read_npy(&path).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, NpyData::F32(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.5]));

        write_npy_i64(&path, &[3], &[7, -1, 9]).unwrap();
        assert_eq!(read_npy(&path).unwrap(), NpyArray { shape: vec![3], data: NpyData::I64(vec![7, -1, 9]) });
    }

    #[test]
    fn wrong_dtype_and_short_data_name_the_file() {
        let path = temp("b.npy");
        let mut bytes = header(">f4", &[2]);
        bytes.extend([0u8; 8]);
        std::fs::write(&path, &bytes).unwrap();
        let err = read_npy(&path).unwrap_err().to_string();
        assert!(err.contains("b.npy") && err.contains("'>f4'"), "{err}");

        let mut bytes = header("<f4", &[4]);
        bytes.extend([0u8; 8]);
        std::fs::write(&path, &bytes).unwrap();
        let err = read_npy(&path).unwrap_err().to_string();
        assert!(err.contains("needs 16 bytes") && err.contains("holds 8"), "{err}");

        // 2^62 x 4 elements of 4 bytes: a size that wraps to 0 must not pass an empty file.
        std::fs::write(&path, header("<f4", &[1 << 62, 4])).unwrap();
        let err = read_npy(&path).unwrap_err().to_string();
        assert!(err.contains("more than 2^64") && err.contains("holds 0"), "{err}");
    }
}
