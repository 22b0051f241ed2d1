//! [`Recording`]: streaming replay of a recording, one chunk in memory at a time.
//!
//! Opening reads the footer and summary when the file has them (a finished recording); without
//! them (a crash, `kill -9`, a full disk) it scans the file once, recovers every complete chunk
//! and reports the [`Truncation`]. Message iterators read the file in order, which for
//! polypack's writer is time order, skipping without decompression the chunks that end before
//! the time asked for or (with a summary) that hold none of the topics asked for.
//!
//! The framing is read by `record::chunk`; `scan` is the one pass over the data section,
//! `stream` the iterators, `records` the parse of schemas, channels and attachments that
//! all of them share.
//!
//! # Why not mcap's `LinearReader`
//!
//! `mcap::sans_io::LinearReader` (mcap 0.26) was measured against this reader on the damaged
//! files of tests/record_truncation.rs; tests/record_linear_reader.rs keeps the experiment. It
//! bounds record sizes (`record_length_limit`) and checks chunk CRCs, but it cannot carry the
//! damage reporting. Its errors hold no byte offset and its records come without one (a caller
//! would count every record's bytes itself), so it names neither a damaged record nor a cut
//! file's last complete record. After a chunk that does not
//! decompress, or a record longer than the limit, it returns the same error on every call and
//! never reaches the next chunk; a CRC mismatch comes only after the damaged chunk's messages
//! were yielded (with `prevalidate_chunk_crcs` it is stuck at it instead); a cut file ends in
//! a bare `UnexpectedEof`, repeated. Being sans-I/O it is fed every byte, where the iterators
//! here seek past the chunks they skip. So the reader keeps its own framing, and uses mcap for
//! the record types and `parse_record`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{Record, op};

use super::METADATA_NAME;
use super::chunk::{HEAD_LEN, MAGIC, MAX_RECORD, RecordReader, Step, inner_records};
use super::error::{Corruption, RecordError, Truncation};

mod records;
mod scan;
mod stream;

use records::{Naming, Schemas, naming, parse_attachment};
pub use stream::{FrameAt, Frames, Messages};

/// A protobuf message type that can be read from a channel: every type in
/// [`proto`](super::proto) (its full name is checked against the channel's schema name).
pub trait RecordMessage: prost::Message + prost::Name + Default {}

impl<T: prost::Message + prost::Name + Default> RecordMessage for T {}

/// One channel (topic) of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// Fully qualified message name, e.g. `polypack.v1.Particles`.
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    /// From the summary's statistics or the scan; `None` when neither says.
    pub message_count: Option<u64>,
}

/// A metadata record: a name and string entries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRecord {
    pub name: String,
    pub entries: BTreeMap<String, String>,
}

/// An attachment, with its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentRecord {
    pub name: String,
    pub media_type: String,
    pub log_time: u64,
    pub create_time: u64,
    pub data: Vec<u8>,
}

/// Counts over the whole recording.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Statistics {
    pub messages: u64,
    pub chunks: u64,
    /// First and last message `log_time`; `None` without messages.
    pub time_span: Option<(u64, u64)>,
}

/// One topic as measured by a full pass over the file ([`Recording::scan`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicScan {
    pub topic: String,
    pub schema_name: String,
    pub messages: u64,
    /// Encoded (protobuf) message bytes, uncompressed.
    pub message_bytes: u64,
    /// Each chunk's compressed size shared among its topics in proportion to their uncompressed
    /// message bytes in that chunk: an estimate of the disk space the topic takes.
    pub compressed_bytes: u64,
    pub time_span: Option<(u64, u64)>,
}

/// The result of a full pass over a recording.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Scan {
    /// In channel-id order (the order of their first messages).
    pub topics: Vec<TopicScan>,
    pub statistics: Statistics,
    /// Compressed bytes of all chunks, and their uncompressed size.
    pub chunk_bytes: u64,
    pub uncompressed_bytes: u64,
    /// Compression names of the chunks ("zstd", "lz4", "" for none).
    pub compression: Vec<String>,
    pub truncation: Option<Truncation>,
    /// Damaged records. Damage confined to one chunk's contents is skipped; damage to the
    /// record framing ends the pass (then `stopped` is true and the last entry says where).
    pub damage: Vec<Corruption>,
    pub stopped: bool,
}

/// An open recording. Reading it never loads the whole file: iterators hold one chunk.
#[derive(Debug)]
pub struct Recording {
    path: PathBuf,
    len: u64,
    /// The file ends with a valid footer and the closing magic.
    complete: bool,
    summary: bool,
    profile: String,
    library: String,
    schemas: Schemas,
    channels: Vec<ChannelInfo>,
    metadata: Vec<MetadataRecord>,
    attachments: Vec<AttachmentRecord>,
    statistics: Option<Statistics>,
    /// From the summary's chunk indexes: the channels in the chunk that starts at each offset.
    chunk_channels: Option<Arc<HashMap<u64, Vec<u16>>>>,
    truncation: Option<Truncation>,
    scan: Option<Scan>,
}

impl Recording {
    /// A recording of `len` bytes at `path` of which nothing has been read yet.
    fn unread(path: PathBuf, len: u64) -> Recording {
        Recording {
            path,
            len,
            complete: false,
            summary: false,
            profile: String::new(),
            library: String::new(),
            schemas: Schemas::new(),
            channels: Vec::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
            statistics: None,
            chunk_channels: None,
            truncation: None,
            scan: None,
        }
    }

    /// Opens a recording: footer and summary when present, otherwise one pass over the file.
    /// Fails only when nothing can be read: a missing, empty or non-MCAP file, or I/O errors.
    pub fn open(path: impl AsRef<Path>) -> Result<Recording, RecordError> {
        let path = path.as_ref().to_owned();
        let mut file = File::open(&path).map_err(|error| RecordError::Open {
            path: path.clone(),
            error,
        })?;
        let len = file
            .metadata()
            .map_err(|error| RecordError::Open {
                path: path.clone(),
                error,
            })?
            .len();
        if len == 0 {
            return Err(RecordError::Empty { path });
        }
        let mut magic = vec![0u8; len.min(MAGIC.len() as u64) as usize];
        file.read_exact(&mut magic)
            .map_err(|error| RecordError::Read {
                path: path.clone(),
                offset: 0,
                error,
            })?;
        if magic[..] != MAGIC[..magic.len()] {
            return Err(RecordError::NotMcap {
                path,
                found: describe_start(&magic),
            });
        }
        if magic.len() < MAGIC.len() {
            return Err(RecordError::TooShort { path, len });
        }

        let mut recording = Recording::unread(path, len);
        let footer = read_footer(&mut file, len).map_err(|error| RecordError::Read {
            path: recording.path.clone(),
            offset: len.saturating_sub(FOOTER_AND_MAGIC),
            error,
        })?;
        recording.complete = footer.is_some();
        let from_summary = match footer {
            Some(footer) if footer.summary_start != 0 => recording.load_summary(&mut file, footer),
            _ => false,
        };
        if from_summary {
            recording.read_header()?;
        } else {
            recording.scan = Some(recording.run_scan(true)?);
        }
        Ok(recording)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the file when it was opened.
    pub fn file_bytes(&self) -> u64 {
        self.len
    }

    /// The file ends with a valid footer: the writer finished it.
    pub fn is_complete(&self) -> bool {
        self.complete
    }

    /// The summary (index, statistics) was present and valid, and `open` used it.
    pub fn has_summary(&self) -> bool {
        self.summary
    }

    /// How much of an unfinished file was lost; `None` for a finished one.
    pub fn truncation(&self) -> Option<&Truncation> {
        self.truncation.as_ref()
    }

    /// The MCAP header's profile and library fields.
    pub fn profile(&self) -> &str {
        &self.profile
    }

    pub fn library(&self) -> &str {
        &self.library
    }

    /// Every channel, in id order.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// The channel of `topic` (the first, should a foreign file have several).
    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.topic == topic)
    }

    pub fn metadata(&self) -> &[MetadataRecord] {
        &self.metadata
    }

    /// The entries of the metadata record [`METADATA_NAME`] (program and schema version, seed,
    /// resolved configuration, time scale).
    pub fn run_metadata(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|m| m.name == METADATA_NAME)
            .map(|m| &m.entries)
    }

    pub fn attachments(&self) -> &[AttachmentRecord] {
        &self.attachments
    }

    /// Message and chunk counts and the time span, from the summary or the opening scan.
    pub fn statistics(&self) -> Option<&Statistics> {
        self.statistics
            .as_ref()
            .or(self.scan.as_ref().map(|s| &s.statistics))
    }

    /// A full pass over the file: per-topic counts and sizes, damage. Free when `open` already
    /// had to scan (no summary); otherwise it reads and decompresses every chunk once.
    pub fn scan(&self) -> Result<Scan, RecordError> {
        match &self.scan {
            Some(scan) => Ok(scan.clone()),
            None => {
                let mut probe = Recording {
                    complete: self.complete,
                    ..Recording::unread(self.path.clone(), self.len)
                };
                probe.run_scan(false)
            }
        }
    }

    /// Reads the summary section; false (and nothing changed) when it is absent or damaged, so
    /// that `open` scans instead.
    fn load_summary(&mut self, file: &mut File, footer: Footer) -> bool {
        let Ok(summary) = read_summary(file, &footer) else {
            return false;
        };
        let mut schemas = Schemas::new();
        let mut channels = Vec::new();
        let mut stats = None;
        let mut chunk_channels = HashMap::new();
        let mut chunks = 0u64;
        let mut attachment_indexes = Vec::new();
        let mut metadata_indexes = Vec::new();
        for inner in inner_records(&summary) {
            let Ok(inner) = inner else { return false };
            match naming(inner.opcode, inner.body) {
                Ok(Some(Naming::Schema(schema))) => {
                    schemas.insert(schema.id, (schema.name, schema.encoding));
                    continue;
                }
                Ok(Some(Naming::Channel(c))) => {
                    channels.push(c);
                    continue;
                }
                Ok(None) => {}
                Err(_) => return false,
            }
            let Ok(record) = mcap::parse_record(inner.opcode, inner.body) else {
                return false;
            };
            match record {
                Record::Statistics(s) => stats = Some(s),
                Record::ChunkIndex(index) => {
                    chunks += 1;
                    chunk_channels.insert(
                        index.chunk_start_offset,
                        index.message_index_offsets.keys().copied().collect(),
                    );
                }
                Record::AttachmentIndex(index) => attachment_indexes.push(index),
                Record::MetadataIndex(index) => metadata_indexes.push(index),
                _ => {}
            }
        }
        let mut metadata = Vec::new();
        for index in &metadata_indexes {
            match read_record_at(file, self.len, index.offset, index.length) {
                Some((op::METADATA, body)) => match mcap::parse_record(op::METADATA, &body) {
                    Ok(Record::Metadata(m)) => metadata.push(MetadataRecord {
                        name: m.name,
                        entries: m.metadata,
                    }),
                    _ => return false,
                },
                _ => return false,
            }
        }
        let mut attachments = Vec::new();
        for index in &attachment_indexes {
            match read_record_at(file, self.len, index.offset, index.length) {
                Some((op::ATTACHMENT, body)) => match parse_attachment(&body) {
                    Ok(attachment) => attachments.push(attachment),
                    Err(_) => return false,
                },
                _ => return false,
            }
        }
        channels.sort_by_key(|c| c.id);
        self.channels = channels
            .into_iter()
            .map(|c| {
                let count = stats
                    .as_ref()
                    .map(|s| s.channel_message_counts.get(&c.id).copied().unwrap_or(0));
                ChannelInfo::new(c, &schemas, count)
            })
            .collect();
        self.statistics = stats.map(|s| Statistics {
            messages: s.message_count,
            chunks: u64::from(s.chunk_count).max(chunks),
            time_span: (s.message_count > 0).then_some((s.message_start_time, s.message_end_time)),
        });
        self.schemas = schemas;
        self.metadata = metadata;
        self.attachments = attachments;
        self.chunk_channels = Some(Arc::new(chunk_channels));
        self.summary = true;
        true
    }

    /// The header record, right after the magic.
    fn read_header(&mut self) -> Result<(), RecordError> {
        let mut reader = RecordReader::open(&self.path, MAGIC.len() as u64, self.len)?;
        if let Step::Record(head) = reader.next_head()?
            && head.opcode == op::HEADER
            && let Ok(Record::Header(h)) = mcap::parse_record(op::HEADER, reader.read_body(&head)?)
        {
            self.profile = h.profile;
            self.library = h.library;
        }
        Ok(())
    }
}

/// A short description of what a non-MCAP file starts with.
fn describe_start(bytes: &[u8]) -> String {
    let hex: Vec<String> = bytes.iter().map(|b| format!("{b:02X}")).collect();
    let text = bytes
        .iter()
        .all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace());
    if text {
        format!(
            "{} (text: {:?})",
            hex.join(" "),
            String::from_utf8_lossy(bytes)
        )
    } else {
        hex.join(" ")
    }
}

pub(super) fn clone_open_error(err: &RecordError, path: &Path) -> RecordError {
    match err {
        RecordError::Open { error, .. } => RecordError::Open {
            path: path.to_owned(),
            error: std::io::Error::new(error.kind(), error.to_string()),
        },
        RecordError::Read { offset, error, .. } => RecordError::Read {
            path: path.to_owned(),
            offset: *offset,
            error: std::io::Error::new(error.kind(), error.to_string()),
        },
        other => RecordError::Read {
            path: path.to_owned(),
            offset: 0,
            error: std::io::Error::other(other.to_string()),
        },
    }
}

/// Footer record (9 + 20 bytes) and the closing magic.
const FOOTER_AND_MAGIC: u64 = HEAD_LEN + 20 + 8;

#[derive(Debug, Clone, Copy)]
struct Footer {
    offset: u64,
    summary_start: u64,
    summary_crc: u32,
    /// The footer's first 25 bytes (opcode, length, summary start, summary offset start): the
    /// summary CRC covers them.
    prefix: [u8; 25],
}

/// The footer, when the file ends with a valid one and the magic.
fn read_footer(file: &mut File, len: u64) -> std::io::Result<Option<Footer>> {
    if len < MAGIC.len() as u64 + FOOTER_AND_MAGIC {
        return Ok(None);
    }
    let offset = len - FOOTER_AND_MAGIC;
    let mut tail = [0u8; FOOTER_AND_MAGIC as usize];
    file.seek(SeekFrom::Start(offset))?;
    file.read_exact(&mut tail)?;
    let u64_at = |i: usize| u64::from_le_bytes(tail[i..i + 8].try_into().expect("8 bytes"));
    if tail[0] != op::FOOTER || u64_at(1) != 20 || tail[29..] != *MAGIC {
        return Ok(None);
    }
    let summary_start = u64_at(9);
    if summary_start != 0 && !(MAGIC.len() as u64..offset).contains(&summary_start) {
        return Ok(None);
    }
    Ok(Some(Footer {
        offset,
        summary_start,
        summary_crc: u32::from_le_bytes(tail[25..29].try_into().expect("4 bytes")),
        prefix: tail[..25].try_into().expect("25 bytes"),
    }))
}

/// The summary section's bytes, CRC-checked.
fn read_summary(file: &mut File, footer: &Footer) -> Result<Vec<u8>, ()> {
    let len = footer.offset - footer.summary_start;
    if len > MAX_RECORD {
        return Err(());
    }
    let mut summary = vec![0u8; len as usize];
    file.seek(SeekFrom::Start(footer.summary_start))
        .map_err(|_| ())?;
    file.read_exact(&mut summary).map_err(|_| ())?;
    if footer.summary_crc != 0 {
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&summary);
        hasher.update(&footer.prefix);
        if hasher.finalize() != footer.summary_crc {
            return Err(());
        }
    }
    Ok(summary)
}

/// The opcode and body of the record at `offset`, whose full length the index says is `length`.
fn read_record_at(file: &mut File, len: u64, offset: u64, length: u64) -> Option<(u8, Vec<u8>)> {
    if !(HEAD_LEN..=MAX_RECORD).contains(&length) || offset.checked_add(length)? > len {
        return None;
    }
    let mut record = vec![0u8; length as usize];
    file.seek(SeekFrom::Start(offset)).ok()?;
    file.read_exact(&mut record).ok()?;
    let body_len = u64::from_le_bytes(record[1..9].try_into().ok()?);
    if body_len != length - HEAD_LEN {
        return None;
    }
    let opcode = record[0];
    record.drain(..HEAD_LEN as usize);
    Some((opcode, record))
}
