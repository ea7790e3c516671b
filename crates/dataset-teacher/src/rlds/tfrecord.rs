//! TFRecord framing: `u64` length, masked CRC32C of the length, payload, masked CRC32C of the
//! payload (all little-endian).

use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The constant TFRecord adds to a rotated CRC32C.
const MASK_DELTA: u32 = 0xa282_ead8;

/// A CRC32C (Castagnoli) masked as TFRecord stores it: rotated right by 15, plus `0xa282ead8`.
pub fn masked_crc32c(bytes: &[u8]) -> u32 {
    crc32c::crc32c(bytes).rotate_right(15).wrapping_add(MASK_DELTA)
}

/// Why a record could not be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The shard could not be opened or read.
    #[error("{path}: {cause}")]
    Io {
        /// The shard.
        path: PathBuf,
        /// The cause.
        cause: io::Error,
    },
    /// The record is damaged: a CRC mismatch or a truncated frame.
    #[error("{path}: record {index} (byte {offset}): {problem}")]
    Corrupt {
        /// The shard.
        path: PathBuf,
        /// 0-based record index in the shard.
        index: usize,
        /// Byte offset of the record's frame.
        offset: u64,
        /// What is wrong.
        problem: String,
    },
}

/// Where one record lies in a shard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordLocation {
    /// 0-based record index in the shard.
    pub index: usize,
    /// Byte offset of the frame (its length field).
    pub offset: u64,
}

/// Reads the records of one shard in order. A record whose data fails its CRC is reported and
/// skipped (its length was verified, so the next record is found); a bad length or a truncated
/// frame ends the shard, since the records after it can no longer be found.
pub struct RecordReader<R> {
    reader: R,
    path: PathBuf,
    next: RecordLocation,
    done: bool,
    skipped_data: bool,
}

impl RecordReader<io::BufReader<std::fs::File>> {
    /// Opens a shard file.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let file =
            std::fs::File::open(path).map_err(|source| RecordError::Io { path: path.to_owned(), cause: source })?;
        Ok(Self::new(io::BufReader::new(file), path))
    }
}

impl<R: Read> RecordReader<R> {
    /// Reads from `reader`, naming it `path` in errors.
    pub fn new(reader: R, path: &Path) -> Self {
        Self {
            reader,
            path: path.to_owned(),
            next: RecordLocation { index: 0, offset: 0 },
            done: false,
            skipped_data: false,
        }
    }

    fn corrupt(&self, problem: impl Into<String>) -> RecordError {
        RecordError::Corrupt {
            path: self.path.clone(),
            index: self.next.index,
            offset: self.next.offset,
            problem: problem.into(),
        }
    }

    fn read_frame(&mut self) -> Result<Option<Vec<u8>>, RecordError> {
        let mut header = [0u8; 12];
        let got = read_full(&mut self.reader, &mut header).map_err(|e| self.io(e))?;
        if got == 0 {
            return Ok(None);
        }
        if got < header.len() {
            return Err(self.corrupt(format!("truncated header ({got} of 12 bytes)")));
        }
        let (length_bytes, length_crc) = header.split_at(8);
        if masked_crc32c(length_bytes) != u32::from_le_bytes(length_crc.try_into().expect("4 bytes")) {
            return Err(self.corrupt("length CRC mismatch"));
        }
        let length = u64::from_le_bytes(length_bytes.try_into().expect("8 bytes"));
        let length = usize::try_from(length).map_err(|_| self.corrupt(format!("length {length} too large")))?;
        let mut data = Vec::new();
        let got = (&mut self.reader).take(length as u64 + 4).read_to_end(&mut data).map_err(|e| self.io(e))?;
        if got < length + 4 {
            return Err(self.corrupt(format!("truncated data ({got} of {} bytes)", length + 4)));
        }
        let data_crc = u32::from_le_bytes(data[length..].try_into().expect("4 bytes"));
        data.truncate(length);
        if masked_crc32c(&data) != data_crc {
            let error = self.corrupt("data CRC mismatch");
            self.advance(length);
            self.skipped_data = true;
            return Err(error);
        }
        Ok(Some(data))
    }

    fn advance(&mut self, length: usize) {
        self.next = RecordLocation { index: self.next.index + 1, offset: self.next.offset + 16 + length as u64 };
    }

    fn io(&self, source: io::Error) -> RecordError {
        RecordError::Io { path: self.path.clone(), cause: source }
    }
}

impl<R: Read> Iterator for RecordReader<R> {
    type Item = Result<(RecordLocation, Vec<u8>), RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.read_frame() {
            Ok(Some(data)) => {
                let location = self.next;
                self.advance(data.len());
                Some(Ok((location, data)))
            }
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = !std::mem::take(&mut self.skipped_data);
                Some(Err(e))
            }
        }
    }
}

/// Reads the one record at `location` of the shard at `path`.
pub fn read_record_at(path: &Path, location: RecordLocation) -> Result<Vec<u8>, RecordError> {
    let mut file =
        std::fs::File::open(path).map_err(|source| RecordError::Io { path: path.to_owned(), cause: source })?;
    file.seek(SeekFrom::Start(location.offset))
        .map_err(|source| RecordError::Io { path: path.to_owned(), cause: source })?;
    let mut reader = RecordReader::new(io::BufReader::new(file), path);
    reader.next = location;
    match reader.next() {
        Some(Ok((_, data))) => Ok(data),
        Some(Err(e)) => Err(e),
        None => Err(reader.corrupt("no record at this offset")),
    }
}

/// Writes one framed record.
pub fn write_record(out: &mut impl Write, data: &[u8]) -> io::Result<()> {
    let length = (data.len() as u64).to_le_bytes();
    out.write_all(&length)?;
    out.write_all(&masked_crc32c(&length).to_le_bytes())?;
    out.write_all(data)?;
    out.write_all(&masked_crc32c(data).to_le_bytes())
}

/// Reads until `buf` is full or the input ends; returns the bytes read.
fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match reader.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_crc_matches_tensorflow_for_empty_and_known_strings() {
        // crc32c("") = 0, masked = 0xa282ead8; crc32c("123456789") = 0xe3069283 (the check value).
        assert_eq!(masked_crc32c(b""), 0xa282_ead8);
        assert_eq!(masked_crc32c(b"123456789"), 0xe306_9283u32.rotate_right(15).wrapping_add(0xa282_ead8));
    }

    #[test]
    fn frames_round_trip_and_corruption_names_the_record() {
        let mut out = Vec::new();
        for payload in [&b"first"[..], b"second", b"third"] {
            write_record(&mut out, payload).unwrap();
        }
        let records: Vec<_> = RecordReader::new(&out[..], Path::new("a.tfrecord")).map(Result::unwrap).collect();
        assert_eq!(records.len(), 3);
        assert_eq!(records[1].1, b"second");
        assert_eq!(records[1].0, RecordLocation { index: 1, offset: 21 });
        assert_eq!(records[2].0.offset, 21 + 22);

        let mut damaged = out.clone();
        damaged[21 + 12] ^= 0xff; // a byte of "second": skipped, "third" still read
        let results: Vec<_> = RecordReader::new(&damaged[..], Path::new("a.tfrecord")).collect();
        assert_eq!(results.len(), 3);
        let message = results[1].as_ref().unwrap_err().to_string();
        assert_eq!(message, "a.tfrecord: record 1 (byte 21): data CRC mismatch");
        assert_eq!(results[2].as_ref().unwrap().1, b"third");

        out[21] ^= 0xff; // the length of "second": the rest of the shard is lost
        let results: Vec<_> = RecordReader::new(&out[..], Path::new("a.tfrecord")).collect();
        assert_eq!(results.len(), 2);
        assert_eq!(results[1].as_ref().unwrap_err().to_string(), "a.tfrecord: record 1 (byte 21): length CRC mismatch");
    }
}
