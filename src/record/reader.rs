//! [`Recording`]: streaming replay of a recording, one chunk in memory at a time.
//!
//! Opening reads the footer and summary when the file has them (a finished recording); without
//! them (a crash, `kill -9`, a full disk) it scans the file once, recovers every complete chunk
//! and reports the [`Truncation`]. Message iterators read the file in order, which for
//! polypack's writer is time order, skipping without decompression the chunks that end before
//! the time asked for or (with a summary) that hold none of the topics asked for.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::marker::PhantomData;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{Record, op};

use super::chunk::{
    ChunkDecoder, HEAD_LEN, MAGIC, MAX_RECORD, RecordReader, Step, inner_records, message,
};
use super::error::{Corruption, RecordError, Truncation};
use super::frame::{Frame, FrameKind};
use super::{METADATA_NAME, log_time};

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
    schemas: HashMap<u16, (String, String)>,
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

        let mut recording = Recording {
            path,
            len,
            complete: false,
            summary: false,
            profile: String::new(),
            library: String::new(),
            schemas: HashMap::new(),
            channels: Vec::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
            statistics: None,
            chunk_channels: None,
            truncation: None,
            scan: None,
        };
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
                    path: self.path.clone(),
                    len: self.len,
                    complete: self.complete,
                    summary: false,
                    profile: String::new(),
                    library: String::new(),
                    schemas: HashMap::new(),
                    channels: Vec::new(),
                    metadata: Vec::new(),
                    attachments: Vec::new(),
                    statistics: None,
                    chunk_channels: None,
                    truncation: None,
                    scan: None,
                };
                probe.run_scan(false)
            }
        }
    }

    /// The messages of `topic` decoded as `M`, with their `log_time`, in file (= time) order.
    /// Empty when the topic was not recorded. An `Err` item names the file and byte offset;
    /// after damage confined to one chunk the iterator goes on with the next chunk.
    pub fn messages<M: RecordMessage>(&self, topic: &str) -> Messages<M> {
        self.messages_from(topic, 0.0)
    }

    /// As [`Recording::messages`], from simulated time `from_time` (in t0) on: chunks that end
    /// earlier are skipped without being decompressed.
    pub fn messages_from<M: RecordMessage>(&self, topic: &str, from_time: f64) -> Messages<M> {
        let requested = M::full_name();
        let mut cursor = self.cursor(&[topic], from_time);
        let mut error = cursor
            .as_ref()
            .err()
            .map(|e| clone_open_error(e, &self.path));
        if let Ok(cursor) = &cursor
            && let Some(schema) = cursor
                .known
                .iter()
                .map(|(_, schema)| schema)
                .find(|schema| **schema != requested)
        {
            error = Some(RecordError::WrongType {
                path: self.path.clone(),
                topic: topic.to_owned(),
                schema: schema.clone(),
                requested: requested.clone(),
            });
        }
        if let Ok(c) = &mut cursor {
            c.known.clear();
        }
        Messages {
            path: self.path.clone(),
            cursor: cursor.ok(),
            error,
            topic: topic.to_owned(),
            requested,
            _message: PhantomData,
        }
    }

    /// The frames the recorder dropped because the recording was behind the engine (the
    /// [`topic::GAPS`](super::topic::GAPS) messages, for topics the scene let it drop), with
    /// their `log_time`. Empty for a lossless recording.
    pub fn gaps(&self) -> Result<Vec<(u64, super::proto::Gap)>, RecordError> {
        self.messages::<super::proto::Gap>(super::topic::GAPS)
            .collect()
    }

    /// The messages of several topics in one pass, decoded by their schema into [`Frame`]s, in
    /// file (= time) order. [`FrameAt::topic`] is the index into `topics`.
    pub fn frames(&self, topics: &[&str]) -> Frames {
        self.frames_from(topics, 0.0)
    }

    /// As [`Recording::frames`], from simulated time `from_time` on.
    pub fn frames_from(&self, topics: &[&str], from_time: f64) -> Frames {
        let mut cursor = self.cursor(topics, from_time);
        let error = cursor
            .as_ref()
            .err()
            .map(|e| clone_open_error(e, &self.path));
        let mut kinds = HashMap::new();
        let mut bad = None;
        if let Ok(c) = &mut cursor {
            for (channel, schema) in std::mem::take(&mut c.known) {
                match FrameKind::from_schema_name(&schema) {
                    Some(kind) => {
                        kinds.insert(channel, kind);
                    }
                    None => bad = Some((channel, schema)),
                }
            }
        }
        let error = error.or_else(|| {
            let (channel, schema) = bad?;
            let topic = cursor.as_ref().ok()?.topic_of(channel)?;
            Some(RecordError::WrongType {
                path: self.path.clone(),
                topic,
                schema,
                requested: "a polypack.v1 message".to_owned(),
            })
        });
        Frames {
            path: self.path.clone(),
            topics: topics.iter().map(|t| (*t).to_owned()).collect(),
            cursor: cursor.ok(),
            error,
            kinds,
        }
    }

    fn cursor(&self, topics: &[&str], from_time: f64) -> Result<Cursor, RecordError> {
        let reader = RecordReader::open(&self.path, MAGIC.len() as u64, self.len)?;
        let topics: Vec<String> = topics.iter().map(|t| (*t).to_owned()).collect();
        let mut channels = HashMap::new();
        let mut known = Vec::new();
        for c in &self.channels {
            if let Some(slot) = topics.iter().position(|t| *t == c.topic) {
                channels.insert(c.id, slot);
                known.push((c.id, c.schema_name.clone()));
            }
        }
        Ok(Cursor {
            reader,
            complete: self.complete,
            decoder: ChunkDecoder::default(),
            records: Vec::new(),
            pending: VecDeque::new(),
            chunk_offset: 0,
            topics,
            channels,
            schemas: self
                .schemas
                .iter()
                .map(|(id, (name, _))| (*id, name.clone()))
                .collect(),
            channel_schemas: HashMap::new(),
            known,
            // Negative and NaN times mean "from the start".
            from: log_time(from_time.max(0.0)).unwrap_or(u64::MAX),
            chunk_channels: self.chunk_channels.clone(),
            done: false,
        })
    }

    /// Reads the summary section; false (and nothing changed) when it is absent or damaged, so
    /// that `open` scans instead.
    fn load_summary(&mut self, file: &mut File, footer: Footer) -> bool {
        let Ok(summary) = read_summary(file, &footer) else {
            return false;
        };
        let mut schemas = HashMap::new();
        let mut channels = Vec::new();
        let mut stats = None;
        let mut chunk_channels = HashMap::new();
        let mut chunks = 0u64;
        let mut attachment_indexes = Vec::new();
        let mut metadata_indexes = Vec::new();
        for inner in inner_records(&summary) {
            let Ok(inner) = inner else { return false };
            let Ok(record) = mcap::parse_record(inner.opcode, inner.body) else {
                return false;
            };
            match record {
                Record::Schema { header, .. } => {
                    schemas.insert(header.id, (header.name, header.encoding));
                }
                Record::Channel(c) => channels.push(c),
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
                let (schema_name, schema_encoding) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                ChannelInfo {
                    id: c.id,
                    message_count: stats
                        .as_ref()
                        .map(|s| s.channel_message_counts.get(&c.id).copied().unwrap_or(0)),
                    topic: c.topic,
                    schema_name,
                    schema_encoding,
                    message_encoding: c.message_encoding,
                }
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

    /// One pass over the data section. With `fill`, also takes the header, schemas, channels,
    /// metadata, attachments and truncation into `self` (an `open` without summary).
    fn run_scan(&mut self, fill: bool) -> Result<Scan, RecordError> {
        let mut reader = RecordReader::open(&self.path, MAGIC.len() as u64, self.len)?;
        let mut decoder = ChunkDecoder::default();
        let mut records = Vec::new();
        let mut scan = Scan::default();
        let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
        let mut channels: BTreeMap<u16, mcap::records::Channel> = BTreeMap::new();
        let mut topics: BTreeMap<u16, TopicScan> = BTreeMap::new();
        let mut chunk_share: BTreeMap<u16, u64> = BTreeMap::new();
        let mut data_end = false;
        loop {
            let head = match reader.next_head() {
                Ok(Step::Record(head)) => head,
                Ok(Step::End) => {
                    if !self.complete {
                        scan.truncation = Some(Truncation::at(self.len, self.len));
                    }
                    break;
                }
                Ok(Step::Incomplete { offset }) => {
                    if self.complete {
                        scan.damage.push(Corruption {
                            offset,
                            length: None,
                            what: "a record runs past the end of a finished file".to_owned(),
                        });
                        scan.stopped = true;
                    } else {
                        scan.truncation = Some(Truncation::at(offset, self.len));
                    }
                    break;
                }
                Err(RecordError::Corrupt { corruption, .. }) => {
                    scan.damage.push(corruption);
                    scan.stopped = true;
                    break;
                }
                Err(err) => return Err(err),
            };
            if data_end {
                // Summary records of an unfinished file: only their extent matters.
                continue;
            }
            let damaged = |what: String| Corruption {
                offset: head.offset,
                length: Some(HEAD_LEN + head.len),
                what,
            };
            match head.opcode {
                op::CHUNK => {
                    let header = match reader.read_chunk_header(&head) {
                        Ok(h) => h,
                        Err(RecordError::Corrupt { corruption, .. }) => {
                            scan.damage.push(corruption);
                            continue;
                        }
                        Err(err) => return Err(err),
                    };
                    match reader.read_chunk_records(&head, &header, &mut decoder, &mut records) {
                        Ok(()) => {}
                        Err(RecordError::Corrupt { corruption, .. }) => {
                            scan.damage.push(corruption);
                            continue;
                        }
                        Err(err) => return Err(err),
                    }
                    scan.statistics.chunks += 1;
                    scan.chunk_bytes += header.compressed_size;
                    scan.uncompressed_bytes += header.uncompressed_size;
                    if !scan.compression.contains(&header.compression) {
                        scan.compression.push(header.compression.clone());
                    }
                    chunk_share.clear();
                    let mut failed = None;
                    for inner in inner_records(&records) {
                        let inner = match inner {
                            Ok(inner) => inner,
                            Err(what) => {
                                failed = Some(what);
                                break;
                            }
                        };
                        let outcome = take_record(
                            inner.opcode,
                            inner.body,
                            &mut schemas,
                            &mut channels,
                            &mut topics,
                            &mut scan.statistics,
                            Some(&mut chunk_share),
                        );
                        if let Err(what) = outcome {
                            failed =
                                Some(format!("record at byte {} of the chunk: {what}", inner.at));
                            break;
                        }
                    }
                    if let Some(what) = failed {
                        scan.damage.push(damaged(what));
                        continue;
                    }
                    let total: u64 = chunk_share.values().sum();
                    if total > 0 {
                        for (id, bytes) in &chunk_share {
                            if let Some(t) = topics.get_mut(id) {
                                t.compressed_bytes += (header.compressed_size as u128
                                    * u128::from(*bytes)
                                    / u128::from(total))
                                    as u64;
                            }
                        }
                    }
                }
                op::MESSAGE
                | op::SCHEMA
                | op::CHANNEL
                | op::HEADER
                | op::METADATA
                | op::ATTACHMENT => {
                    let body = match reader.read_body(&head) {
                        Ok(body) => body,
                        Err(RecordError::Corrupt { corruption, .. }) => {
                            scan.damage.push(corruption);
                            continue;
                        }
                        Err(err) => return Err(err),
                    };
                    let outcome = match head.opcode {
                        op::HEADER => match mcap::parse_record(op::HEADER, body) {
                            Ok(Record::Header(h)) => {
                                if fill {
                                    self.profile = h.profile;
                                    self.library = h.library;
                                }
                                Ok(())
                            }
                            Ok(_) => Ok(()),
                            Err(e) => Err(format!("header record: {e}")),
                        },
                        op::METADATA => match mcap::parse_record(op::METADATA, body) {
                            Ok(Record::Metadata(m)) => {
                                if fill {
                                    self.metadata.push(MetadataRecord {
                                        name: m.name,
                                        entries: m.metadata,
                                    });
                                }
                                Ok(())
                            }
                            Ok(_) => Ok(()),
                            Err(e) => Err(format!("metadata record: {e}")),
                        },
                        op::ATTACHMENT => match parse_attachment(body) {
                            Ok(attachment) => {
                                if fill {
                                    self.attachments.push(attachment);
                                }
                                Ok(())
                            }
                            Err(what) => Err(format!("attachment record: {what}")),
                        },
                        opcode => {
                            let body = body.to_vec();
                            take_record(
                                opcode,
                                &body,
                                &mut schemas,
                                &mut channels,
                                &mut topics,
                                &mut scan.statistics,
                                None,
                            )
                        }
                    };
                    if let Err(what) = outcome {
                        scan.damage.push(damaged(what));
                    }
                }
                op::DATA_END => {
                    if self.complete {
                        break;
                    }
                    data_end = true;
                }
                _ => {}
            }
        }
        for (id, t) in topics.iter_mut() {
            if let Some(c) = channels.get(id) {
                t.topic = c.topic.clone();
                t.schema_name = schemas
                    .get(&c.schema_id)
                    .map(|s| s.0.clone())
                    .unwrap_or_default();
            }
        }
        // Channels without messages are topics too.
        for (id, c) in &channels {
            topics.entry(*id).or_insert_with(|| TopicScan {
                topic: c.topic.clone(),
                schema_name: schemas
                    .get(&c.schema_id)
                    .map(|s| s.0.clone())
                    .unwrap_or_default(),
                ..TopicScan::default()
            });
        }
        if fill {
            self.channels = channels
                .values()
                .map(|c| {
                    let (schema_name, schema_encoding) =
                        schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    ChannelInfo {
                        id: c.id,
                        topic: c.topic.clone(),
                        schema_name,
                        schema_encoding,
                        message_encoding: c.message_encoding.clone(),
                        message_count: Some(topics.get(&c.id).map_or(0, |t| t.messages)),
                    }
                })
                .collect();
            self.schemas = schemas;
            self.truncation = scan.truncation;
        }
        scan.topics = topics.into_values().collect();
        Ok(scan)
    }
}

/// Takes one schema, channel or message record into the scan's tables.
fn take_record(
    opcode: u8,
    body: &[u8],
    schemas: &mut HashMap<u16, (String, String)>,
    channels: &mut BTreeMap<u16, mcap::records::Channel>,
    topics: &mut BTreeMap<u16, TopicScan>,
    stats: &mut Statistics,
    chunk_share: Option<&mut BTreeMap<u16, u64>>,
) -> Result<(), String> {
    match opcode {
        op::MESSAGE => {
            let (header, data) = message(body).ok_or("message record too short")?;
            let t = topics.entry(header.channel_id).or_default();
            t.messages += 1;
            t.message_bytes += data.len() as u64;
            t.time_span = Some(widen(t.time_span, header.log_time));
            stats.messages += 1;
            stats.time_span = Some(widen(stats.time_span, header.log_time));
            match chunk_share {
                Some(share) => *share.entry(header.channel_id).or_default() += data.len() as u64,
                None => t.compressed_bytes += data.len() as u64,
            }
        }
        op::SCHEMA => match mcap::parse_record(opcode, body) {
            Ok(Record::Schema { header, .. }) => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Ok(_) => {}
            Err(e) => return Err(format!("schema record: {e}")),
        },
        op::CHANNEL => match mcap::parse_record(opcode, body) {
            Ok(Record::Channel(c)) => {
                channels.insert(c.id, c);
            }
            Ok(_) => {}
            Err(e) => return Err(format!("channel record: {e}")),
        },
        _ => {}
    }
    Ok(())
}

fn widen(span: Option<(u64, u64)>, t: u64) -> (u64, u64) {
    match span {
        None => (t, t),
        Some((a, b)) => (a.min(t), b.max(t)),
    }
}

/// An attachment record's body, CRC-checked. (`mcap::parse_record` slices the body before
/// checking its length, so a damaged attachment could make it panic.)
fn parse_attachment(body: &[u8]) -> Result<AttachmentRecord, String> {
    struct Fields<'a> {
        body: &'a [u8],
        at: usize,
    }
    impl<'a> Fields<'a> {
        fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
            let end = usize::try_from(n)
                .ok()
                .and_then(|n| self.at.checked_add(n))
                .filter(|&end| end <= self.body.len())
                .ok_or_else(|| format!("ends after {} bytes, inside a field", self.body.len()))?;
            let field = &self.body[self.at..end];
            self.at = end;
            Ok(field)
        }
        fn u64(&mut self) -> Result<u64, String> {
            Ok(u64::from_le_bytes(
                self.take(8)?.try_into().expect("8 bytes"),
            ))
        }
        fn u32(&mut self) -> Result<u32, String> {
            Ok(u32::from_le_bytes(
                self.take(4)?.try_into().expect("4 bytes"),
            ))
        }
        fn string(&mut self) -> Result<String, String> {
            let len = self.u32()?;
            String::from_utf8(self.take(u64::from(len))?.to_vec())
                .map_err(|_| "a name is not UTF-8".to_owned())
        }
    }
    let mut f = Fields { body, at: 0 };
    let log_time = f.u64()?;
    let create_time = f.u64()?;
    let name = f.string()?;
    let media_type = f.string()?;
    let len = f.u64()?;
    let data = f.take(len)?.to_vec();
    let covered = f.at;
    let crc = f.u32()?;
    if crc != 0 {
        let computed = crc32fast::hash(&body[..covered]);
        if computed != crc {
            return Err(format!(
                "CRC mismatch (stored {crc:08X}, computed {computed:08X})"
            ));
        }
    }
    Ok(AttachmentRecord {
        name,
        media_type,
        log_time,
        create_time,
        data,
    })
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

fn clone_open_error(err: &RecordError, path: &Path) -> RecordError {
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

enum Pending {
    /// A channel of a wanted topic first seen in the stream (not in the summary or scan).
    Channel { channel: u16 },
    Message {
        channel: u16,
        log_time: u64,
        data: Range<usize>,
    },
}

/// The raw messages of a set of topics, in file order; one chunk in memory.
struct Cursor {
    reader: RecordReader,
    complete: bool,
    decoder: ChunkDecoder,
    /// The current chunk, decompressed (or the current unchunked message's body).
    records: Vec<u8>,
    pending: VecDeque<Pending>,
    chunk_offset: u64,
    topics: Vec<String>,
    /// Wanted channel → index in `topics`.
    channels: HashMap<u16, usize>,
    schemas: HashMap<u16, String>,
    /// Schema names of the wanted channels first seen in the stream.
    channel_schemas: HashMap<u16, String>,
    /// Wanted channels known before reading, with their schema names: the typed wrappers check
    /// them once, then clear this.
    known: Vec<(u16, String)>,
    from: u64,
    chunk_channels: Option<Arc<HashMap<u64, Vec<u16>>>>,
    done: bool,
}

enum Raw<'a> {
    Channel {
        channel: u16,
        schema: &'a str,
    },
    Message {
        channel: u16,
        slot: usize,
        log_time: u64,
        data: &'a [u8],
        offset: u64,
    },
}

impl Cursor {
    fn topic_of(&self, channel: u16) -> Option<String> {
        self.channels.get(&channel).map(|&s| self.topics[s].clone())
    }

    fn next_raw(&mut self) -> Option<Result<Raw<'_>, RecordError>> {
        if self.pending.is_empty() {
            match self.fill() {
                Ok(()) => {}
                Err(err) => return Some(Err(err)),
            }
        }
        match self.pending.pop_front()? {
            Pending::Channel { channel } => Some(Ok(Raw::Channel {
                channel,
                schema: self
                    .channel_schemas
                    .get(&channel)
                    .map_or("", |s| s.as_str()),
            })),
            Pending::Message {
                channel,
                log_time,
                data,
            } => Some(Ok(Raw::Message {
                channel,
                slot: self.channels.get(&channel).copied().unwrap_or(0),
                log_time,
                data: &self.records[data],
                offset: self.chunk_offset,
            })),
        }
    }

    /// Reads records until something is pending or the data ends. An error leaves the cursor
    /// at the next record when the damage was confined to one record's contents, or done.
    fn fill(&mut self) -> Result<(), RecordError> {
        while self.pending.is_empty() && !self.done {
            let head = match self.reader.next_head() {
                Ok(Step::Record(head)) => head,
                Ok(Step::End) => {
                    self.done = true;
                    break;
                }
                Ok(Step::Incomplete { offset }) => {
                    self.done = true;
                    if self.complete {
                        return Err(self.reader.corrupt(
                            offset,
                            None,
                            "a record runs past the end of a finished file",
                        ));
                    }
                    // An unfinished file: the truncation is `Recording::truncation`'s to report.
                    break;
                }
                Err(err) => {
                    self.done = true;
                    return Err(err);
                }
            };
            match head.opcode {
                op::DATA_END => self.done = true,
                op::CHUNK => {
                    let header = match self.reader.read_chunk_header(&head) {
                        Ok(header) => header,
                        Err(err) => return Err(self.stop_unless_corrupt(err)),
                    };
                    if header.message_end_time < self.from {
                        continue;
                    }
                    if let Some(map) = &self.chunk_channels
                        && let Some(in_chunk) = map.get(&head.offset)
                        && !in_chunk.is_empty()
                        && !in_chunk.iter().any(|c| self.channels.contains_key(c))
                    {
                        continue;
                    }
                    if let Err(err) = self.reader.read_chunk_records(
                        &head,
                        &header,
                        &mut self.decoder,
                        &mut self.records,
                    ) {
                        return Err(self.stop_unless_corrupt(err));
                    }
                    self.chunk_offset = head.offset;
                    let records = std::mem::take(&mut self.records);
                    let taken = self.take_chunk(&records);
                    self.records = records;
                    if let Err(what) = taken {
                        self.pending.clear();
                        return Err(self.reader.corrupt(
                            head.offset,
                            Some(HEAD_LEN + head.len),
                            what,
                        ));
                    }
                }
                op::MESSAGE | op::CHANNEL | op::SCHEMA => {
                    let body = match self.reader.read_body(&head) {
                        Ok(body) => body.to_vec(),
                        Err(err) => return Err(self.stop_unless_corrupt(err)),
                    };
                    self.chunk_offset = head.offset;
                    self.records = body;
                    let body = std::mem::take(&mut self.records);
                    let taken = self.take(head.opcode, &body, 0..body.len());
                    self.records = body;
                    if let Err(what) = taken {
                        return Err(self.reader.corrupt(
                            head.offset,
                            Some(HEAD_LEN + head.len),
                            what,
                        ));
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn stop_unless_corrupt(&mut self, err: RecordError) -> RecordError {
        if !matches!(err, RecordError::Corrupt { .. }) {
            self.done = true;
        }
        err
    }

    fn take_chunk(&mut self, records: &[u8]) -> Result<(), String> {
        for inner in inner_records(records) {
            let inner = inner?;
            let start = inner.at + HEAD_LEN as usize;
            self.take(inner.opcode, inner.body, start..start + inner.body.len())
                .map_err(|what| format!("record at byte {} of the chunk: {what}", inner.at))?;
        }
        Ok(())
    }

    /// One record; `range` is where its body sits in the buffer that will be `self.records`.
    fn take(&mut self, opcode: u8, body: &[u8], range: Range<usize>) -> Result<(), String> {
        match opcode {
            op::MESSAGE => {
                let (header, _) = message(body).ok_or("message record too short")?;
                if header.log_time >= self.from && self.channels.contains_key(&header.channel_id) {
                    self.pending.push_back(Pending::Message {
                        channel: header.channel_id,
                        log_time: header.log_time,
                        data: range.start + 22..range.end,
                    });
                }
            }
            op::SCHEMA => match mcap::parse_record(opcode, body) {
                Ok(Record::Schema { header, .. }) => {
                    self.schemas.insert(header.id, header.name);
                }
                Ok(_) => {}
                Err(e) => return Err(format!("schema record: {e}")),
            },
            op::CHANNEL => match mcap::parse_record(opcode, body) {
                Ok(Record::Channel(c)) => {
                    if let Some(slot) = self.topics.iter().position(|t| *t == c.topic)
                        && self.channels.insert(c.id, slot).is_none()
                    {
                        let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                        self.channel_schemas.insert(c.id, schema);
                        self.pending.push_back(Pending::Channel { channel: c.id });
                    }
                }
                Ok(_) => {}
                Err(e) => return Err(format!("channel record: {e}")),
            },
            _ => {}
        }
        Ok(())
    }
}

/// Decoded messages of one topic: `(log_time, message)`. See [`Recording::messages`].
pub struct Messages<M> {
    path: PathBuf,
    cursor: Option<Cursor>,
    error: Option<RecordError>,
    topic: String,
    requested: String,
    _message: PhantomData<fn() -> M>,
}

impl<M: RecordMessage> Iterator for Messages<M> {
    type Item = Result<(u64, M), RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(err) = self.error.take() {
            self.cursor = None;
            return Some(Err(err));
        }
        let cursor = self.cursor.as_mut()?;
        loop {
            match cursor.next_raw()? {
                Err(err) => return Some(Err(err)),
                Ok(Raw::Channel { schema, .. }) => {
                    if schema != self.requested {
                        let err = RecordError::WrongType {
                            path: self.path.clone(),
                            topic: self.topic.clone(),
                            schema: schema.to_owned(),
                            requested: self.requested.clone(),
                        };
                        self.cursor = None;
                        return Some(Err(err));
                    }
                }
                Ok(Raw::Message {
                    log_time,
                    data,
                    offset,
                    ..
                }) => {
                    return Some(M::decode(data).map(|m| (log_time, m)).map_err(|error| {
                        RecordError::Decode {
                            path: self.path.clone(),
                            topic: self.topic.clone(),
                            schema: self.requested.clone(),
                            log_time,
                            offset,
                            error,
                        }
                    }));
                }
            }
        }
    }
}

/// A decoded message of one of several topics. See [`Recording::frames`].
#[derive(Debug, Clone, PartialEq)]
pub struct FrameAt {
    pub log_time: u64,
    /// Index into the topics given to [`Recording::frames`].
    pub topic: usize,
    pub frame: Frame,
}

/// Decoded messages of several topics. See [`Recording::frames`].
pub struct Frames {
    path: PathBuf,
    topics: Vec<String>,
    cursor: Option<Cursor>,
    error: Option<RecordError>,
    kinds: HashMap<u16, FrameKind>,
}

impl Iterator for Frames {
    type Item = Result<FrameAt, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(err) = self.error.take() {
            self.cursor = None;
            return Some(Err(err));
        }
        let cursor = self.cursor.as_mut()?;
        loop {
            match cursor.next_raw()? {
                Err(err) => return Some(Err(err)),
                Ok(Raw::Channel { channel, schema }) => match FrameKind::from_schema_name(schema) {
                    Some(kind) => {
                        self.kinds.insert(channel, kind);
                    }
                    None => {
                        let schema = schema.to_owned();
                        let err = RecordError::WrongType {
                            path: self.path.clone(),
                            topic: cursor.topic_of(channel).unwrap_or_default(),
                            schema,
                            requested: "a polypack.v1 message".to_owned(),
                        };
                        self.cursor = None;
                        return Some(Err(err));
                    }
                },
                Ok(Raw::Message {
                    channel,
                    slot: topic,
                    log_time,
                    data,
                    offset,
                }) => {
                    let Some(&kind) = self.kinds.get(&channel) else {
                        continue;
                    };
                    return Some(
                        Frame::decode(kind, data)
                            .map(|frame| FrameAt {
                                log_time,
                                topic,
                                frame,
                            })
                            .map_err(|error| RecordError::Decode {
                                path: self.path.clone(),
                                topic: self.topics[topic].clone(),
                                schema: kind.schema_name().to_owned(),
                                log_time,
                                offset,
                                error,
                            }),
                    );
                }
            }
        }
    }
}
