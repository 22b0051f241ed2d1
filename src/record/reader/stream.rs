//! The message iterators: raw records of the wanted channels, one chunk in memory, decoded as
//! one message type ([`Messages`]) or as [`Frame`]s of several topics ([`Frames`]).

use std::collections::{HashMap, VecDeque};
use std::marker::PhantomData;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;

use mcap::records::op;

use super::records::{Naming, naming};
use super::{RecordMessage, Recording, clone_open_error};
use crate::record::chunk::{
    ChunkDecoder, HEAD_LEN, MAGIC, RecordReader, Step, message, take_records,
};
use crate::record::error::RecordError;
use crate::record::frame::{Frame, FrameKind};
use crate::record::{log_time, proto, topic};

impl Recording {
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
            source: Source {
                cursor: cursor.ok(),
                error,
            },
            topic: topic.to_owned(),
            requested,
            _message: PhantomData,
        }
    }

    /// The frames the recorder dropped because the recording was behind the engine (the
    /// [`topic::GAPS`](topic::GAPS) messages, for topics the scene let it drop), with
    /// their `log_time`. Empty for a lossless recording.
    pub fn gaps(&self) -> Result<Vec<(u64, proto::Gap)>, RecordError> {
        self.messages::<proto::Gap>(topic::GAPS).collect()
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
            source: Source {
                cursor: cursor.ok(),
                error,
            },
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
        take_records(records, |inner| {
            let start = inner.at + HEAD_LEN as usize;
            self.take(inner.opcode, inner.body, start..start + inner.body.len())
        })
    }

    /// One record; `range` is where its body sits in the buffer that will be `self.records`.
    fn take(&mut self, opcode: u8, body: &[u8], range: Range<usize>) -> Result<(), String> {
        if opcode == op::MESSAGE {
            let (header, _) = message(body).ok_or("message record too short")?;
            if header.log_time >= self.from && self.channels.contains_key(&header.channel_id) {
                self.pending.push_back(Pending::Message {
                    channel: header.channel_id,
                    log_time: header.log_time,
                    data: range.start + 22..range.end,
                });
            }
            return Ok(());
        }
        match naming(opcode, body)? {
            Some(Naming::Schema(schema)) => {
                self.schemas.insert(schema.id, schema.name);
            }
            Some(Naming::Channel(c)) => {
                if let Some(slot) = self.topics.iter().position(|t| *t == c.topic)
                    && self.channels.insert(c.id, slot).is_none()
                {
                    let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    self.channel_schemas.insert(c.id, schema);
                    self.pending.push_back(Pending::Channel { channel: c.id });
                }
            }
            None => {}
        }
        Ok(())
    }
}

/// Where the typed iterators get raw records: an error found before reading, reported first
/// and last, or the cursor.
struct Source {
    cursor: Option<Cursor>,
    error: Option<RecordError>,
}

impl Source {
    fn next_raw(&mut self) -> Option<Result<Raw<'_>, RecordError>> {
        if let Some(err) = self.error.take() {
            self.cursor = None;
            return Some(Err(err));
        }
        self.cursor.as_mut()?.next_raw()
    }

    /// Ends the iteration with `err`.
    fn fail<T>(&mut self, err: RecordError) -> Option<Result<T, RecordError>> {
        self.cursor = None;
        Some(Err(err))
    }
}

/// Decoded messages of one topic: `(log_time, message)`. See [`Recording::messages`].
pub struct Messages<M> {
    path: PathBuf,
    source: Source,
    topic: String,
    requested: String,
    _message: PhantomData<fn() -> M>,
}

impl<M: RecordMessage> Iterator for Messages<M> {
    type Item = Result<(u64, M), RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.source.next_raw()? {
                Err(err) => return Some(Err(err)),
                Ok(Raw::Channel { schema, .. }) => {
                    if schema != self.requested {
                        let err = RecordError::WrongType {
                            path: self.path.clone(),
                            topic: self.topic.clone(),
                            schema: schema.to_owned(),
                            requested: self.requested.clone(),
                        };
                        return self.source.fail(err);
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
    source: Source,
    kinds: HashMap<u16, FrameKind>,
}

impl Iterator for Frames {
    type Item = Result<FrameAt, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.source.next_raw()? {
                Err(err) => return Some(Err(err)),
                Ok(Raw::Channel { channel, schema }) => match FrameKind::from_schema_name(schema) {
                    Some(kind) => {
                        self.kinds.insert(channel, kind);
                    }
                    None => {
                        let schema = schema.to_owned();
                        let topic = self
                            .source
                            .cursor
                            .as_ref()
                            .and_then(|c| c.topic_of(channel));
                        let err = RecordError::WrongType {
                            path: self.path.clone(),
                            topic: topic.unwrap_or_default(),
                            schema,
                            requested: "a polypack.v1 message".to_owned(),
                        };
                        return self.source.fail(err);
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
