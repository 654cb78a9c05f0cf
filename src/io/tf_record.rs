//! TensorFlow's record framing, what TensorBoard's event files are made of: per record a
//! little-endian `u64` length, the masked CRC-32C of those 8 bytes, the data, and the masked
//! CRC-32C of the data.

/// The masked CRC-32C TensorFlow stores: the checksum rotated right by 15 bits plus a constant,
/// so that a checksum of data holding checksums is not itself trivial.
pub fn masked_crc32c(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One record holding `data`, framed.
pub fn encode_record(data: &[u8]) -> Vec<u8> {
    let length = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&length);
    out.extend_from_slice(&masked_crc32c(&length).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    out
}

/// The whole records at the start of a file's bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordPrefix {
    /// Each record's data, and the byte offset just past it.
    pub records: Vec<(Vec<u8>, usize)>,
    /// Why reading stopped before the end, if it did: a torn last record (a killed writer) or a
    /// checksum that does not match.
    pub stopped: Option<String>,
}

/// Reads records from `bytes` until the end or the first one that is torn or damaged. A
/// record's declared length is trusted only once the bytes it claims are there.
pub fn read_records(bytes: &[u8]) -> RecordPrefix {
    let mut records = Vec::new();
    let mut at = 0;
    let stopped = loop {
        if at == bytes.len() {
            break None;
        }
        let Some(header) = bytes.get(at..at + 12) else {
            break Some(format!("a torn record header at byte {at}"));
        };
        let (length_bytes, length_crc) = header.split_at(8);
        if masked_crc32c(length_bytes) != u32::from_le_bytes(length_crc.try_into().expect("4 bytes")) {
            break Some(format!("the length checksum of the record at byte {at} does not match"));
        }
        let length = u64::from_le_bytes(length_bytes.try_into().expect("8 bytes"));
        let start = at + 12;
        let left = (bytes.len() - start) as u64;
        if length.saturating_add(4) > left {
            break Some(format!("a torn record at byte {at}: it claims {length} bytes, {left} remain"));
        }
        let end = start + length as usize;
        let data = &bytes[start..end];
        if masked_crc32c(data) != u32::from_le_bytes(bytes[end..end + 4].try_into().expect("4 bytes")) {
            break Some(format!("the data checksum of the record at byte {at} does not match"));
        }
        at = end + 4;
        records.push((data.to_vec(), at));
    };
    RecordPrefix { records, stopped }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_masked_checksum_is_tensorflows() {
        // CRC-32C("123456789") = 0xE3069283 (the standard check value), masked as TensorFlow does.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(masked_crc32c(b"123456789"), 0xE306_9283u32.rotate_right(15).wrapping_add(0xa282_ead8));
    }

    #[test]
    fn records_read_back_and_a_torn_or_damaged_tail_is_cut() {
        let mut bytes = encode_record(b"first");
        bytes.extend(encode_record(b""));
        bytes.extend(encode_record(&[7; 300]));
        let whole = read_records(&bytes);
        assert_eq!(whole.stopped, None);
        let data: Vec<&[u8]> = whole.records.iter().map(|(d, _)| d.as_slice()).collect();
        assert_eq!(data, vec![&b"first"[..], &b""[..], &[7u8; 300][..]]);
        assert_eq!(whole.records.last().unwrap().1, bytes.len());
        for cut in [bytes.len() - 1, bytes.len() - 200, whole.records[1].1 + 5] {
            let torn = read_records(&bytes[..cut]);
            assert_eq!(torn.records.len(), 2, "cut at {cut}");
            assert!(torn.stopped.unwrap().contains("torn"));
        }
        let mut damaged = bytes.clone();
        damaged[whole.records[0].1 + 2] ^= 1;
        let read = read_records(&damaged);
        assert_eq!(read.records.len(), 1);
        assert!(read.stopped.unwrap().contains("checksum"));
    }

    #[test]
    fn a_huge_declared_length_is_not_believed() {
        let length = u64::MAX.to_le_bytes();
        let mut bytes = length.to_vec();
        bytes.extend(masked_crc32c(&length).to_le_bytes());
        bytes.extend([0; 8]);
        let read = read_records(&bytes);
        assert!(read.records.is_empty() && read.stopped.unwrap().contains("claims"));
    }
}
