//! The PLY header: format line, elements with their counts, scalar and list properties;
//! `comment` and `obj_info` lines skipped, CRLF line endings accepted.

use std::io::BufRead;
use std::path::Path;

use super::columns::Range;
use super::text_points::next_line;
use crate::error::{PccnError, Result};

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    pub(super) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// 8- and 16-bit integer colours and intensities are scaled by the type's maximum.
    pub(super) fn range(self) -> Range {
        match self {
            Scalar::I8 => Range::Max(127.0),
            Scalar::U8 => Range::Max(255.0),
            Scalar::I16 => Range::Max(32767.0),
            Scalar::U16 => Range::Max(65535.0),
            _ => Range::Free,
        }
    }

    /// The value at the start of `bytes`, or None when they are too few.
    pub(super) fn decode(self, bytes: &[u8], big_endian: bool) -> Option<f64> {
        fn take<const N: usize>(bytes: &[u8], big_endian: bool) -> Option<[u8; N]> {
            let mut array: [u8; N] = bytes.get(..N)?.try_into().ok()?;
            if big_endian {
                array.reverse();
            }
            Some(array)
        }
        Some(match self {
            Scalar::I8 => f64::from(i8::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::U8 => f64::from(u8::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::I16 => f64::from(i16::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::U16 => f64::from(u16::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::I32 => f64::from(i32::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::U32 => f64::from(u32::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::F32 => f64::from(f32::from_le_bytes(take(bytes, big_endian)?)),
            Scalar::F64 => f64::from_le_bytes(take(bytes, big_endian)?),
        })
    }
}

#[derive(Clone, Debug, PartialEq)]
/// A property of an element: one value, or a list of values after its length.
pub(super) enum Property {
    /// One value.
    Scalar { name: String, ty: Scalar },
    /// A length of type `count`, then that many `item`s.
    List { name: String, count: Scalar, item: Scalar },
}

#[derive(Clone, Debug, PartialEq)]
/// An element: its name, declared record count and properties in order.
pub(super) struct Element {
    pub name: String,
    pub count: u64,
    pub properties: Vec<Property>,
}

impl Element {
    /// The record size when the element has no list property.
    pub(super) fn fixed_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p {
                Property::Scalar { ty, .. } => Some(ty.size()),
                Property::List { .. } => None,
            })
            .sum()
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
/// How the data after the header is stored.
pub(super) enum Encoding {
    Ascii,
    Binary { big_endian: bool },
}

/// A parsed header.
pub(super) struct Header {
    pub encoding: Encoding,
    pub elements: Vec<Element>,
    /// The number of header lines, so ascii data lines are numbered from the file's start.
    pub lines: usize,
}

/// Reads the header up to and including its `end_header` line.
pub(super) fn read_header(path: &Path, reader: &mut impl BufRead) -> Result<Header> {
    let bad = |line: usize, message: String| PccnError::format(path, format!("line {line}: {message}"));
    let mut buf = Vec::new();
    let mut lines = 0;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(line) = next_line(reader, &mut buf).map_err(|e| PccnError::io(path, e))? else {
            return Err(match lines {
                0 => PccnError::format(path, "empty file, not a PLY"),
                _ => bad(lines, "the header ends without an `end_header` line".into()),
            });
        };
        lines += 1;
        let words: Vec<&str> = line.split_whitespace().collect();
        if lines == 1 {
            if words != ["ply"] {
                return Err(PccnError::format(path, "not a PLY file (its first line is not `ply`)"));
            }
            continue;
        }
        let property = |elements: &mut Vec<Element>, property: Property| match elements.last_mut() {
            Some(element) => {
                element.properties.push(property);
                Ok(())
            }
            None => Err(bad(lines, "a property before any element".into())),
        };
        let scalar = |name: &str| {
            Scalar::parse(name).ok_or_else(|| {
                bad(
                    lines,
                    format!(
                        "unknown property type `{name}` (expected char, uchar, short, ushort, int, uint, float, double or int8 .. float64)"
                    ),
                )
            })
        };
        match words.as_slice() {
            [] | ["comment" | "obj_info", ..] => {}
            ["format", kind, ..] => {
                encoding = Some(match *kind {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Binary { big_endian: false },
                    "binary_big_endian" => Encoding::Binary { big_endian: true },
                    other => {
                        let message = format!("unknown format `{other}` (expected ascii, binary_little_endian or binary_big_endian)");
                        return Err(bad(lines, message));
                    }
                })
            }
            ["element", name, count] => {
                let count = count.parse().map_err(|_| bad(lines, format!("element `{name}` has count `{count}`")))?;
                elements.push(Element { name: name.to_string(), count, properties: Vec::new() });
            }
            ["property", "list", count, item, name] => {
                let (count, item) = (scalar(count)?, scalar(item)?);
                if matches!(count, Scalar::F32 | Scalar::F64) {
                    return Err(bad(lines, format!("list `{name}` has a floating-point count type")));
                }
                property(&mut elements, Property::List { name: name.to_string(), count, item })?;
            }
            ["property", ty, name] => {
                let ty = scalar(ty)?;
                property(&mut elements, Property::Scalar { name: name.to_string(), ty })?;
            }
            ["end_header"] => break,
            _ => return Err(bad(lines, format!("cannot read header line `{}`", line.trim()))),
        }
    }
    let encoding = encoding.ok_or_else(|| PccnError::format(path, "the header has no `format` line"))?;
    Ok(Header { encoding, elements, lines })
}

#[cfg(test)]
mod tests {
    use super::super::test_support::write_temp;
    use super::super::{ReadOptions, read_point_file};

    #[test]
    fn bad_headers_name_the_file() {
        for (name, text, want) in [
            ("nply.ply", "plx\nformat ascii 1.0\nend_header\n", "not a PLY"),
            ("fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", "line 2: unknown format"),
            (
                "type.ply",
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n",
                "line 4: unknown property type `float128`",
            ),
            ("noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n", "end_header"),
            ("novertex.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no `vertex` element"),
            ("empty.ply", "", "empty file"),
        ] {
            let err = read_point_file(&write_temp(name, text.as_bytes()), &ReadOptions::default()).unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(want), "{name}: {err}");
        }
    }
}
