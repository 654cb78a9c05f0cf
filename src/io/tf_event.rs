//! TensorBoard's `Event` message, the scalar part of it, in protocol-buffer wire format:
//! `wall_time` (field 1, double), `step` (2, int64), `file_version` (3, string) and `summary`
//! (5), whose `value`s (1) each hold a `tag` (1, string) and a `simple_value` (2, float). Other
//! fields are skipped when read.

/// One event: the file's version line, or scalars at a step.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Seconds since the Unix epoch.
    pub wall_time: f64,
    /// The training step.
    pub step: i64,
    /// `brain.Event:2` in a file's first event; `None` in the others.
    pub file_version: Option<String>,
    /// `(tag, value)` scalars.
    pub scalars: Vec<(String, f32)>,
}

/// The version line TensorBoard expects first in an event file.
pub const FILE_VERSION: &str = "brain.Event:2";

impl Event {
    /// The message's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.push(0x09); // field 1, 64-bit
        out.extend_from_slice(&self.wall_time.to_le_bytes());
        out.push(0x10); // field 2, varint
        varint(self.step as u64, &mut out);
        if let Some(version) = &self.file_version {
            length_delimited(0x1a, version.as_bytes(), &mut out);
        }
        if !self.scalars.is_empty() {
            let mut summary = Vec::new();
            for (tag, value) in &self.scalars {
                let mut entry = Vec::new();
                length_delimited(0x0a, tag.as_bytes(), &mut entry);
                entry.push(0x15); // field 2, 32-bit
                entry.extend_from_slice(&value.to_le_bytes());
                length_delimited(0x0a, &entry, &mut summary);
            }
            length_delimited(0x2a, &summary, &mut out);
        }
        out
    }

    /// Reads a message [`Event::encode`] (or TensorFlow) wrote; summaries other than simple
    /// scalars are skipped.
    ///
    /// # Errors
    /// Bytes that are not a well-formed message, saying where.
    pub fn decode(bytes: &[u8]) -> Result<Event, String> {
        let mut event = Event { wall_time: 0.0, step: 0, file_version: None, scalars: vec![] };
        for field in Fields::new(bytes) {
            match field? {
                (1, Value::Fixed64(bits)) => event.wall_time = f64::from_bits(bits),
                (2, Value::Varint(step)) => event.step = step as i64,
                (3, Value::Bytes(text)) => event.file_version = Some(String::from_utf8_lossy(text).into_owned()),
                (5, Value::Bytes(summary)) => {
                    for value in Fields::new(summary) {
                        if let (1, Value::Bytes(entry)) = value? {
                            let (mut tag, mut simple) = (None, None);
                            for part in Fields::new(entry) {
                                match part? {
                                    (1, Value::Bytes(text)) => tag = Some(String::from_utf8_lossy(text).into_owned()),
                                    (2, Value::Fixed32(bits)) => simple = Some(f32::from_bits(bits)),
                                    _other => {}
                                }
                            }
                            if let (Some(tag), Some(value)) = (tag, simple) {
                                event.scalars.push((tag, value));
                            }
                        }
                    }
                }
                _other => {}
            }
        }
        Ok(event)
    }
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn length_delimited(key: u8, data: &[u8], out: &mut Vec<u8>) {
    out.push(key);
    varint(data.len() as u64, out);
    out.extend_from_slice(data);
}

/// A field's value by wire type.
enum Value<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32(u32),
}

/// The `(field number, value)`s of a message, in order.
struct Fields<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Fields { bytes, at: 0 }
    }

    fn read_varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *self.bytes.get(self.at).ok_or_else(|| format!("a varint runs past the end at byte {}", self.at))?;
            self.at += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte < 0x80 {
                return Ok(v);
            }
        }
        Err(format!("a varint longer than 10 bytes at byte {}", self.at))
    }

    fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
        let left = (self.bytes.len() - self.at) as u64;
        if n > left {
            return Err(format!("a field claims {n} bytes at byte {}, {left} remain", self.at));
        }
        let slice = &self.bytes[self.at..self.at + n as usize];
        self.at += n as usize;
        Ok(slice)
    }
}

impl<'a> Iterator for Fields<'a> {
    type Item = Result<(u64, Value<'a>), String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.at >= self.bytes.len() {
            return None;
        }
        let field = (|| {
            let key = self.read_varint()?;
            let value = match key & 7 {
                0 => Value::Varint(self.read_varint()?),
                1 => Value::Fixed64(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes"))),
                2 => {
                    let n = self.read_varint()?;
                    Value::Bytes(self.take(n)?)
                }
                5 => Value::Fixed32(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes"))),
                wire => return Err(format!("wire type {wire} (of field {}) is not read here", key >> 3)),
            };
            Ok((key >> 3, value))
        })();
        if field.is_err() {
            self.at = self.bytes.len();
        }
        Some(field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_read_back_as_written() {
        let version = Event { wall_time: 1.5e9, step: 0, file_version: Some(FILE_VERSION.into()), scalars: vec![] };
        let scalars = Event {
            wall_time: 1_766_300_000.25,
            step: 300_000,
            file_version: None,
            scalars: vec![("train/loss".into(), 0.125), ("validation/iou/chair".into(), -3.5e-7)],
        };
        for event in [version, scalars] {
            assert_eq!(Event::decode(&event.encode()).unwrap(), event);
        }
    }

    #[test]
    fn the_bytes_are_protobufs() {
        // The bytes protobuf writes for Event(wall_time: 1.0, step: 3, summary: [("a", 2.0)]).
        let event = Event { wall_time: 1.0, step: 3, file_version: None, scalars: vec![("a".into(), 2.0)] };
        let expected = [
            0x09, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f, // wall_time
            0x10, 0x03, // step
            0x2a, 0x0a, 0x0a, 0x08, 0x0a, 0x01, b'a', 0x15, 0, 0, 0, 0x40, // summary.value[0]
        ];
        assert_eq!(event.encode(), expected);
    }

    #[test]
    fn malformed_bytes_are_an_error_not_a_panic() {
        let bytes = Event { wall_time: 1.0, step: 3, file_version: None, scalars: vec![("loss".into(), 2.0)] }.encode();
        for cut in 1..bytes.len() {
            let _ = Event::decode(&bytes[..cut]);
        }
        assert!(Event::decode(&[0x2a, 0xff, 0xff, 0xff, 0xff, 0x0f]).unwrap_err().contains("claims"));
    }
}
