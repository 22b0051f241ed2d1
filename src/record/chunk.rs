//! MCAP framing, read from a file one record at a time: record heads, chunk headers, chunk
//! decompression and CRC checks. Every length is checked against the file (a record that runs
//! past the end is a truncation) or against its container (damage, with the byte offset), so a
//! damaged file can neither make the reader allocate without bound nor loop.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{ChunkHeader, MessageHeader, op};

use super::error::{Corruption, RecordError};

pub(crate) const MAGIC: &[u8] = mcap::MAGIC;
/// Opcode and length in front of every record.
pub(crate) const HEAD_LEN: u64 = 9;
/// Largest record body (and uncompressed chunk) the reader accepts. polypack's chunks are about
/// 1 MiB; a checkpoint of a million particles is ~100 MiB. A length past this is damage.
pub(crate) const MAX_RECORD: u64 = 4 << 30;
/// Longest chunk compression name accepted ("zstd", "lz4", "").
const MAX_COMPRESSION_NAME: u64 = 64;
/// Channel id, sequence, log time, publish time.
const MESSAGE_HEADER_LEN: usize = 2 + 4 + 8 + 8;

/// One record's opcode and where it is.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Head {
    pub offset: u64,
    pub opcode: u8,
    /// Body length (the record is `HEAD_LEN + len` bytes).
    pub len: u64,
}

impl Head {
    pub fn end(&self) -> u64 {
        self.offset + HEAD_LEN + self.len
    }
}

pub(crate) enum Step {
    Record(Head),
    /// The record starting here runs past the end of the file.
    Incomplete {
        offset: u64,
    },
    /// The file ends exactly here, between records.
    End,
}

/// Reads the records of a file in order. Only the bodies asked for are read; the others are
/// skipped with a seek.
pub(crate) struct RecordReader {
    path: PathBuf,
    file: BufReader<File>,
    /// Position of the file cursor.
    pos: u64,
    len: u64,
    /// End of the current record: where the next head starts.
    next: u64,
    body: Vec<u8>,
}

impl RecordReader {
    /// Opens `path` positioned at `start` (8: just after the magic). `len` is the length the
    /// reader treats as the file's end.
    pub fn open(path: &Path, start: u64, len: u64) -> Result<Self, RecordError> {
        let file = File::open(path).map_err(|error| RecordError::Open {
            path: path.to_owned(),
            error,
        })?;
        let mut reader = RecordReader {
            path: path.to_owned(),
            file: BufReader::with_capacity(1 << 16, file),
            pos: 0,
            len,
            next: start,
            body: Vec::new(),
        };
        reader.seek(start)?;
        Ok(reader)
    }

    pub fn corrupt(
        &self,
        offset: u64,
        length: Option<u64>,
        what: impl Into<String>,
    ) -> RecordError {
        RecordError::Corrupt {
            path: self.path.clone(),
            corruption: Corruption {
                offset,
                length,
                what: what.into(),
            },
        }
    }

    fn read_err(&self, offset: u64, error: std::io::Error) -> RecordError {
        RecordError::Read {
            path: self.path.clone(),
            offset,
            error,
        }
    }

    fn seek(&mut self, to: u64) -> Result<(), RecordError> {
        if to == self.pos {
            return Ok(());
        }
        let moved = match i64::try_from(to as i128 - self.pos as i128) {
            Ok(delta) => self.file.seek_relative(delta),
            Err(_) => self.file.seek(SeekFrom::Start(to)).map(|_| ()),
        };
        moved.map_err(|e| self.read_err(to, e))?;
        self.pos = to;
        Ok(())
    }

    fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), RecordError> {
        let at = self.pos;
        self.file
            .read_exact(buf)
            .map_err(|e| self.read_err(at, e))?;
        self.pos += buf.len() as u64;
        Ok(())
    }

    /// Whether every byte from `offset` to the end is zero (read up to the first that is not).
    fn zeros_to_end(&mut self, offset: u64) -> Result<bool, RecordError> {
        self.seek(offset)?;
        let mut block = [0u8; 4096];
        while self.pos < self.len {
            let n = (self.len - self.pos).min(block.len() as u64) as usize;
            self.read_exact(&mut block[..n])?;
            if block[..n].iter().any(|&b| b != 0) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The next record's head. Skips whatever of the current record was not read.
    pub fn next_head(&mut self) -> Result<Step, RecordError> {
        let offset = self.next;
        if offset >= self.len {
            return Ok(Step::End);
        }
        if self.len - offset < HEAD_LEN {
            return Ok(Step::Incomplete { offset });
        }
        self.seek(offset)?;
        let mut head = [0u8; HEAD_LEN as usize];
        self.read_exact(&mut head)?;
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        // A chunk the writer had not finished still has its placeholder length, !0.
        if len > self.len - offset - HEAD_LEN {
            return Ok(Step::Incomplete { offset });
        }
        if opcode == 0 && self.zeros_to_end(offset)? {
            // Space the writer had not filled yet: a recorder writing past the page cache pads
            // the file's last block with zeros until its next chunk (record::sink), and a file
            // system that lost power can leave zeros at a file's end too. A truncation, not
            // damage.
            return Ok(Step::Incomplete { offset });
        }
        if opcode == 0 || (op::DATA_END < opcode && opcode < 0x80) {
            return Err(self.corrupt(
                offset,
                None,
                format!(
                    "no MCAP record has opcode {opcode:#04x} (the record framing is broken here)"
                ),
            ));
        }
        let head = Head {
            offset,
            opcode,
            len,
        };
        self.next = head.end();
        Ok(Step::Record(head))
    }

    /// The body of the record `head` (just returned by `next_head`).
    pub fn read_body(&mut self, head: &Head) -> Result<&[u8], RecordError> {
        if head.len > MAX_RECORD {
            return Err(self.corrupt(
                head.offset,
                Some(HEAD_LEN + head.len),
                format!(
                    "a record of {} bytes is larger than any polypack writes",
                    head.len
                ),
            ));
        }
        self.seek(head.offset + HEAD_LEN)?;
        let mut body = std::mem::take(&mut self.body);
        body.resize(head.len as usize, 0);
        let read = self.read_exact(&mut body);
        self.body = body;
        read?;
        Ok(&self.body)
    }

    /// The header of the chunk record `head`, leaving the file at its compressed data.
    pub fn read_chunk_header(&mut self, head: &Head) -> Result<ChunkHeader, RecordError> {
        let record_len = Some(HEAD_LEN + head.len);
        let fixed = 8 + 8 + 8 + 4 + 4;
        if head.len < fixed + 8 {
            return Err(self.corrupt(
                head.offset,
                record_len,
                format!(
                    "a chunk record of {} bytes is too short for its header",
                    head.len
                ),
            ));
        }
        self.seek(head.offset + HEAD_LEN)?;
        let mut start = [0u8; 32];
        self.read_exact(&mut start)?;
        let u64_at = |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8"));
        let name_len = u64::from(u32::from_le_bytes(start[28..32].try_into().expect("4")));
        if name_len > MAX_COMPRESSION_NAME || fixed + name_len + 8 > head.len {
            return Err(self.corrupt(
                head.offset,
                record_len,
                format!("chunk compression name of {name_len} bytes"),
            ));
        }
        let mut rest = vec![0u8; name_len as usize + 8];
        self.read_exact(&mut rest)?;
        let compression = String::from_utf8(rest[..name_len as usize].to_vec()).map_err(|_| {
            self.corrupt(
                head.offset,
                record_len,
                "chunk compression name is not UTF-8",
            )
        })?;
        let compressed_size = u64_at(&rest, name_len as usize);
        let header_len = fixed + name_len + 8;
        if compressed_size > head.len - header_len || compressed_size > MAX_RECORD {
            return Err(self.corrupt(
                head.offset,
                record_len,
                format!(
                    "chunk claims {compressed_size} bytes of compressed data in a record of {} bytes",
                    head.len
                ),
            ));
        }
        Ok(ChunkHeader {
            message_start_time: u64_at(&start, 0),
            message_end_time: u64_at(&start, 8),
            uncompressed_size: u64_at(&start, 16),
            uncompressed_crc: u32::from_le_bytes(start[24..28].try_into().expect("4")),
            compression,
            compressed_size,
        })
    }

    /// After `read_chunk_header`: reads the compressed data, decompresses it into `out` and
    /// checks the CRC. A failure is damage confined to this chunk: the next record can still be
    /// read.
    pub fn read_chunk_records(
        &mut self,
        head: &Head,
        header: &ChunkHeader,
        decoder: &mut ChunkDecoder,
        out: &mut Vec<u8>,
    ) -> Result<(), RecordError> {
        let mut data = std::mem::take(&mut self.body);
        data.resize(header.compressed_size as usize, 0);
        let read = self.read_exact(&mut data);
        let decoded = read.and_then(|()| {
            decoder
                .decode(header, &data, out)
                .map_err(|what| self.corrupt(head.offset, Some(HEAD_LEN + head.len), what))
        });
        self.body = data;
        decoded
    }
}

/// Decompression state reused from chunk to chunk.
#[derive(Default)]
pub(crate) struct ChunkDecoder {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

impl ChunkDecoder {
    /// Decompresses a chunk's `data` into `out` and checks its size and CRC; the error says what
    /// failed.
    pub fn decode(
        &mut self,
        header: &ChunkHeader,
        data: &[u8],
        out: &mut Vec<u8>,
    ) -> Result<(), String> {
        let size = header.uncompressed_size;
        if size > MAX_RECORD {
            return Err(format!(
                "chunk claims {size} uncompressed bytes, more than any polypack chunk holds"
            ));
        }
        let size = size as usize;
        out.clear();
        match header.compression.as_str() {
            "" => out.extend_from_slice(data),
            "zstd" => {
                let zstd = match &mut self.zstd {
                    Some(z) => z,
                    slot @ None => slot.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| format!("cannot start zstd: {e}"))?,
                    ),
                };
                out.reserve_exact(size);
                zstd.decompress_to_buffer(data, out)
                    .map_err(|e| format!("zstd data do not decompress: {e}"))?;
            }
            "lz4" => {
                let mut decoder = lz4::Decoder::new(data)
                    .map_err(|e| format!("lz4 data do not decompress: {e}"))?;
                (&mut decoder)
                    .take(size as u64 + 1)
                    .read_to_end(out)
                    .map_err(|e| format!("lz4 data do not decompress: {e}"))?;
            }
            other => return Err(format!("unknown chunk compression `{other}`")),
        }
        if out.len() != size {
            return Err(format!(
                "chunk decompresses to {} bytes, its header says {size}",
                out.len()
            ));
        }
        if header.uncompressed_crc != 0 {
            let computed = crc32fast::hash(out);
            if computed != header.uncompressed_crc {
                return Err(format!(
                    "chunk CRC mismatch (stored {:08X}, computed {computed:08X})",
                    header.uncompressed_crc
                ));
            }
        }
        Ok(())
    }
}

/// A record inside a decompressed chunk.
pub(crate) struct Inner<'a> {
    /// Offset within the decompressed chunk.
    pub at: usize,
    pub opcode: u8,
    pub body: &'a [u8],
}

/// The records of a decompressed chunk; each error says where inside the chunk.
pub(crate) fn inner_records(records: &[u8]) -> impl Iterator<Item = Result<Inner<'_>, String>> {
    let mut at = 0usize;
    let mut failed = false;
    std::iter::from_fn(move || {
        if failed || at >= records.len() {
            return None;
        }
        let rest = &records[at..];
        let parsed = if rest.len() < HEAD_LEN as usize {
            Err(format!(
                "the decompressed chunk ends inside a record head at byte {at} of {}",
                records.len()
            ))
        } else {
            let opcode = rest[0];
            let len = u64::from_le_bytes(rest[1..9].try_into().expect("8 bytes"));
            if len > (rest.len() - HEAD_LEN as usize) as u64 {
                Err(format!(
                    "a record at byte {at} of the decompressed chunk claims {len} bytes, {} remain",
                    rest.len() - HEAD_LEN as usize
                ))
            } else {
                let body = &rest[HEAD_LEN as usize..HEAD_LEN as usize + len as usize];
                let inner = Inner { at, opcode, body };
                at += HEAD_LEN as usize + len as usize;
                Ok(inner)
            }
        };
        failed = parsed.is_err();
        Some(parsed)
    })
}

/// Hands every record of a decompressed chunk to `take`, in order, up to the first that fails;
/// the error says where inside the chunk.
pub(crate) fn take_records(
    records: &[u8],
    mut take: impl FnMut(&Inner<'_>) -> Result<(), String>,
) -> Result<(), String> {
    for inner in inner_records(records) {
        let inner = inner?;
        take(&inner).map_err(|what| format!("record at byte {} of the chunk: {what}", inner.at))?;
    }
    Ok(())
}

/// A message record's header and data.
pub(crate) fn message(body: &[u8]) -> Option<(MessageHeader, &[u8])> {
    if body.len() < MESSAGE_HEADER_LEN {
        return None;
    }
    let header = MessageHeader {
        channel_id: u16::from_le_bytes(body[0..2].try_into().ok()?),
        sequence: u32::from_le_bytes(body[2..6].try_into().ok()?),
        log_time: u64::from_le_bytes(body[6..14].try_into().ok()?),
        publish_time: u64::from_le_bytes(body[14..22].try_into().ok()?),
    };
    Some((header, &body[MESSAGE_HEADER_LEN..]))
}
