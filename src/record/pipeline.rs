//! The recorder's threads, behind [`Recorder`](super::Recorder):
//!
//! ```text
//! engine ──frames──▶ dispatcher ──chunks──▶ pool (encode, CRC, compress) ──▶ writer (in order)
//! ```
//!
//! - The *dispatcher* gives each topic its channel, numbers the messages and cuts them into
//!   chunks: at the chunk size, at every `end_chunk` and after the flush interval.
//! - The *pool* builds each chunk on its own thread: protobuf encoding, the CRC, compression,
//!   the message indexes. Chunks are independent, so any number are built at once.
//! - The *writer* puts the finished chunks back in order and writes each one whole, with its
//!   message indexes, then hands it to the operating system. A killed run therefore leaves only
//!   complete chunks before the cut, and every stream reader recovers them.
//!
//! One [`Gate`] bounds the memory of all three: the engine reserves each message's encoded size
//! before queueing it, and the writer gives it back once the message's chunk is written.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::records::{self, MessageHeader, op};

use super::frame::{Frame, FrameKind};
use super::mcap_out::{self, MESSAGE_OVERHEAD, SummaryParts};
use super::writer::{Compression, TopicStats};
use super::{ENCODING, RecordError, file_descriptor_set};

/// What the engine's thread sends to the dispatcher.
#[expect(
    clippy::large_enum_variant,
    reason = "a queue slot holds one frame's inline part (~400 B); boxing would allocate per message"
)]
pub(crate) enum Command {
    Channel {
        topic: String,
        kind: FrameKind,
    },
    Message {
        slot: u16,
        log_time: u64,
        frame: Frame,
        /// Encoded length of `frame`.
        size: u64,
    },
    EndChunk,
}

/// The memory bound shared by the engine's thread (which reserves) and the writer (which
/// releases): bytes of encoded messages queued, being built into chunks, or compressed and
/// waiting for their turn to be written.
pub(crate) struct Gate {
    capacity: u64,
    state: Mutex<GateState>,
    freed: Condvar,
}

#[derive(Default)]
struct GateState {
    held: u64,
    peak: u64,
    /// The writer stopped (an error): nothing will be released any more.
    closed: bool,
}

/// What [`Gate::admit`] did.
pub(crate) enum Admit {
    /// Reserved at once.
    Now,
    /// Reserved after waiting for the writer.
    Waited(Duration),
    /// Not reserved: the buffer is full and the caller would not wait.
    Full,
    /// The writer has stopped.
    Closed,
}

impl Gate {
    pub fn new(capacity: u64) -> Self {
        Gate {
            capacity: capacity.max(1),
            state: Mutex::new(GateState::default()),
            freed: Condvar::new(),
        }
    }

    pub fn capacity(&self) -> u64 {
        self.capacity
    }

    fn lock(&self) -> MutexGuard<'_, GateState> {
        // The state stays consistent whatever panicked while holding the lock.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Reserves `bytes` if they fit under `limit` (a message larger than everything fits into
    /// an empty buffer); otherwise waits for the writer when `wait`, or gives up.
    pub fn admit(&self, bytes: u64, limit: u64, wait: bool) -> Admit {
        let fits = |s: &GateState| s.held == 0 || s.held.saturating_add(bytes) <= limit;
        let mut s = self.lock();
        if s.closed {
            return Admit::Closed;
        }
        let mut waited = None;
        if !fits(&s) {
            if !wait {
                return Admit::Full;
            }
            let started = Instant::now();
            while !s.closed && !fits(&s) {
                s = self.freed.wait(s).unwrap_or_else(|e| e.into_inner());
            }
            if s.closed {
                return Admit::Closed;
            }
            waited = Some(started.elapsed());
        }
        s.held += bytes;
        s.peak = s.peak.max(s.held);
        match waited {
            Some(d) => Admit::Waited(d),
            None => Admit::Now,
        }
    }

    fn release(&self, bytes: u64) {
        let mut s = self.lock();
        s.held = s.held.saturating_sub(bytes);
        drop(s);
        self.freed.notify_all();
    }

    pub fn close(&self) {
        self.lock().closed = true;
        self.freed.notify_all();
    }

    pub fn is_closed(&self) -> bool {
        self.lock().closed
    }

    /// The most ever reserved at once.
    pub fn peak(&self) -> u64 {
        self.lock().peak
    }
}

/// How the pipeline runs (from [`WriterOptions`](super::WriterOptions)).
#[derive(Clone)]
pub(crate) struct Settings {
    pub path: PathBuf,
    pub chunk_size: u64,
    pub flush_interval: Option<Duration>,
    pub compression: Compression,
    pub chunk_crcs: bool,
    pub sync_interval: Option<u64>,
    pub throttle: Option<Duration>,
}

/// One message on its way into a chunk.
struct Queued {
    channel: u16,
    sequence: u32,
    log_time: u64,
    frame: Frame,
    size: u64,
}

/// The messages of one chunk, and the schema and channel records of the channels it is the
/// first to use.
struct Job {
    index: u64,
    prefix: Vec<u8>,
    messages: Vec<Queued>,
    /// Encoded bytes of the messages with their record heads: the chunk's uncompressed size,
    /// less the prefix, and what the gate gets back once it is written.
    bytes: u64,
}

/// A chunk ready to be written.
struct Built {
    index: u64,
    /// Opcode, length and chunk header.
    head: Vec<u8>,
    /// The compressed records.
    data: Vec<u8>,
    /// The message index records, and where each channel's starts in `indexes`.
    indexes: Vec<u8>,
    index_offsets: BTreeMap<u16, u64>,
    counts: BTreeMap<u16, u64>,
    header: records::ChunkHeader,
    released: u64,
}

enum ToWriter {
    Chunk(Built),
    /// Building chunk `index` failed.
    Failed(RecordError),
    /// The dispatcher is done: `chunks` chunks in all, and what the summary lists.
    End {
        chunks: u64,
        schemas: Vec<(u16, String, String)>,
        channels: Vec<records::Channel>,
        topics: Vec<(String, TopicStats)>,
    },
}

/// What the writer thread reports.
#[derive(Debug, Default)]
pub(crate) struct Written {
    pub topics: BTreeMap<String, TopicStats>,
    pub chunks: u32,
    /// Time spent in `fdatasync` during the run and at its end.
    pub sync: Duration,
}

/// The start of the file as written before the threads start: its length, the running CRC of
/// the data section and the indexes of the records in it.
pub(crate) struct FileStart {
    pub file: File,
    pub position: u64,
    pub crc: crc32fast::Hasher,
    pub attachment_indexes: Vec<records::AttachmentIndex>,
    pub metadata_indexes: Vec<records::MetadataIndex>,
}

/// The writer thread, whose result is the recording's.
pub(crate) type WriterThread = JoinHandle<Result<Written, RecordError>>;

/// Starts the dispatcher, the pool of `workers` threads and the writer.
pub(crate) fn start(
    settings: Settings,
    workers: usize,
    start: FileStart,
    gate: Arc<Gate>,
    commands: Receiver<Command>,
) -> std::io::Result<(JoinHandle<()>, WriterThread)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers.max(1))
        .thread_name(|k| format!("polypack-recorder-chunk-{k}"))
        .build()
        .map_err(std::io::Error::other)?;
    let (to_writer, from_pool) = std::sync::mpsc::channel();
    let writer = {
        let settings = settings.clone();
        let gate = Arc::clone(&gate);
        std::thread::Builder::new()
            .name("polypack-recorder-writer".to_owned())
            .spawn(move || {
                let result = write_loop(&settings, start, &from_pool, &gate);
                if result.is_err() {
                    gate.close();
                }
                result
            })?
    };
    let dispatcher = std::thread::Builder::new()
        .name("polypack-recorder".to_owned())
        .spawn(move || dispatch_loop(&settings, &commands, &to_writer, &pool, &gate))?;
    Ok((dispatcher, writer))
}

struct DispatchChannel {
    id: u16,
    schema_id: u16,
    topic: String,
    sequence: u32,
    stats: TopicStats,
}

/// The dispatcher: channels, sequence numbers, chunk boundaries.
fn dispatch_loop(
    settings: &Settings,
    commands: &Receiver<Command>,
    to_writer: &Sender<ToWriter>,
    pool: &rayon::ThreadPool,
    gate: &Gate,
) {
    let mut channels: Vec<DispatchChannel> = Vec::new();
    let mut schemas: Vec<(FrameKind, u16)> = Vec::new();
    let mut prefix = Vec::new();
    let mut messages: Vec<Queued> = Vec::new();
    let mut bytes = 0u64;
    let mut next_index = 0u64;
    // When the first message of the chunk in progress came.
    let mut chunk_started: Option<Instant> = None;
    let mut send = |prefix: &mut Vec<u8>, messages: &mut Vec<Queued>, bytes: &mut u64| {
        if messages.is_empty() {
            return;
        }
        let job = Job {
            index: next_index,
            prefix: std::mem::take(prefix),
            messages: std::mem::take(messages),
            bytes: std::mem::take(bytes),
        };
        next_index += 1;
        if gate.is_closed() {
            // The writer has stopped: building the chunk would be wasted.
            return;
        }
        let to_writer = to_writer.clone();
        let (compression, crcs, path) = (
            settings.compression,
            settings.chunk_crcs,
            settings.path.clone(),
        );
        pool.spawn_fifo(move || {
            let built = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                build(job, compression, crcs)
            }));
            let message = match built {
                Ok(Ok(built)) => ToWriter::Chunk(built),
                Ok(Err(error)) => ToWriter::Failed(RecordError::Write { path, error }),
                Err(_) => ToWriter::Failed(RecordError::WriterPanicked { path }),
            };
            // A closed channel means the writer has already stopped on an error.
            let _ = to_writer.send(message);
        });
    };
    loop {
        let command = match (chunk_started, settings.flush_interval) {
            (Some(started), Some(interval)) => {
                let wait = (started + interval).saturating_duration_since(Instant::now());
                match commands.recv_timeout(wait) {
                    Ok(command) => Some(command),
                    Err(RecvTimeoutError::Timeout) => Some(Command::EndChunk),
                    Err(RecvTimeoutError::Disconnected) => None,
                }
            }
            _ => commands.recv().ok(),
        };
        let Some(command) = command else { break };
        match command {
            Command::Channel { topic, kind } => {
                let schema_id = match schemas.iter().find(|(k, _)| *k == kind) {
                    Some(&(_, id)) => id,
                    None => {
                        let id = schemas.len() as u16 + 1;
                        schemas.push((kind, id));
                        mcap_out::schema(
                            &mut prefix,
                            id,
                            kind.schema_name(),
                            ENCODING,
                            file_descriptor_set(),
                        );
                        id
                    }
                };
                let id = channels.len() as u16 + 1;
                mcap_out::record(
                    &mut prefix,
                    op::CHANNEL,
                    &channel_record(id, schema_id, &topic),
                );
                channels.push(DispatchChannel {
                    id,
                    schema_id,
                    topic,
                    sequence: 0,
                    stats: TopicStats::default(),
                });
            }
            Command::Message {
                slot,
                log_time,
                frame,
                size,
            } => {
                let channel = &mut channels[usize::from(slot)];
                messages.push(Queued {
                    channel: channel.id,
                    sequence: channel.sequence,
                    log_time,
                    frame,
                    size,
                });
                channel.sequence = channel.sequence.wrapping_add(1);
                channel.stats.messages += 1;
                channel.stats.message_bytes += size;
                bytes += size + MESSAGE_OVERHEAD;
                let started = *chunk_started.get_or_insert_with(Instant::now);
                let late = settings
                    .flush_interval
                    .is_some_and(|interval| started.elapsed() >= interval);
                if bytes >= settings.chunk_size || late {
                    send(&mut prefix, &mut messages, &mut bytes);
                    chunk_started = None;
                }
            }
            Command::EndChunk => {
                send(&mut prefix, &mut messages, &mut bytes);
                chunk_started = None;
            }
        }
    }
    send(&mut prefix, &mut messages, &mut bytes);
    let _ = to_writer.send(ToWriter::End {
        chunks: next_index,
        schemas: schemas
            .iter()
            .map(|&(kind, id)| (id, kind.schema_name().to_owned(), ENCODING.to_owned()))
            .collect(),
        channels: channels
            .iter()
            .map(|c| channel_record(c.id, c.schema_id, &c.topic))
            .collect(),
        topics: channels.into_iter().map(|c| (c.topic, c.stats)).collect(),
    });
}

fn channel_record(id: u16, schema_id: u16, topic: &str) -> records::Channel {
    records::Channel {
        id,
        schema_id,
        topic: topic.to_owned(),
        message_encoding: ENCODING.to_owned(),
        metadata: BTreeMap::new(),
    }
}

thread_local! {
    /// Each pool thread keeps its zstd context (level, context) from chunk to chunk.
    static ZSTD: std::cell::RefCell<Option<(i32, zstd::bulk::Compressor<'static>)>> =
        const { std::cell::RefCell::new(None) };
}

/// Builds one chunk: encodes its messages into records, checksums and compresses them, and
/// writes its message indexes.
fn build(job: Job, compression: Compression, crcs: bool) -> std::io::Result<Built> {
    let mut records = Vec::with_capacity(job.prefix.len() + job.bytes as usize);
    records.extend_from_slice(&job.prefix);
    let mut entries: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
    let (mut start, mut end) = (u64::MAX, 0u64);
    for m in job.messages {
        let offset = records.len() as u64;
        let header = MessageHeader {
            channel_id: m.channel,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        mcap_out::message_head(&mut records, &header, m.size);
        let before = records.len();
        m.frame.encode(&mut records);
        debug_assert_eq!((records.len() - before) as u64, m.size, "encoded_len");
        entries
            .entry(m.channel)
            .or_default()
            .push((m.log_time, offset));
        start = start.min(m.log_time);
        end = end.max(m.log_time);
    }
    let crc = if crcs { crc32fast::hash(&records) } else { 0 };
    let uncompressed_size = records.len() as u64;
    let data = match compression {
        Compression::None => std::mem::take(&mut records),
        Compression::Zstd { level } => ZSTD.with(|slot| {
            let mut slot = slot.borrow_mut();
            if !matches!(&*slot, Some((l, _)) if *l == level) {
                *slot = Some((level, zstd::bulk::Compressor::new(level)?));
            }
            let (_, compressor) = slot.as_mut().expect("set just above");
            compressor.compress(&records)
        })?,
        Compression::Lz4 => {
            let mut encoder = lz4::EncoderBuilder::new()
                .level(0)
                .build(Vec::with_capacity(records.len() / 2))?;
            encoder.write_all(&records)?;
            let (data, result) = encoder.finish();
            result?;
            data
        }
    };
    let header = records::ChunkHeader {
        message_start_time: start,
        message_end_time: end,
        uncompressed_size,
        uncompressed_crc: crc,
        compression: compression.mcap_name().to_owned(),
        compressed_size: data.len() as u64,
    };
    drop(records);
    let mut indexes = Vec::new();
    let mut index_offsets = BTreeMap::new();
    let mut counts = BTreeMap::new();
    for (channel, list) in &entries {
        index_offsets.insert(*channel, indexes.len() as u64);
        counts.insert(*channel, list.len() as u64);
        mcap_out::message_index(&mut indexes, *channel, list);
    }
    Ok(Built {
        index: job.index,
        head: mcap_out::chunk_head(&header),
        data,
        indexes,
        index_offsets,
        counts,
        header,
        released: job.bytes,
    })
}

/// Counts what goes into the data section (its length and CRC) on its way to the file.
struct DataSection {
    out: BufWriter<File>,
    position: u64,
    crc: crc32fast::Hasher,
    unsynced: u64,
    sync: Duration,
}

impl DataSection {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.out.write_all(bytes)?;
        self.crc.update(bytes);
        self.position += bytes.len() as u64;
        self.unsynced += bytes.len() as u64;
        Ok(())
    }

    fn sync(&mut self) -> std::io::Result<()> {
        self.out.flush()?;
        let started = Instant::now();
        self.out.get_ref().sync_data()?;
        self.sync += started.elapsed();
        self.unsynced = 0;
        Ok(())
    }
}

/// The writer: chunks in order, then the summary.
fn write_loop(
    settings: &Settings,
    start: FileStart,
    from_pool: &Receiver<ToWriter>,
    gate: &Gate,
) -> Result<Written, RecordError> {
    let io_err = |error| RecordError::Write {
        path: settings.path.clone(),
        error,
    };
    let mut data = DataSection {
        out: BufWriter::with_capacity(1 << 16, start.file),
        position: start.position,
        crc: start.crc,
        unsynced: 0,
        sync: Duration::ZERO,
    };
    let mut waiting: BTreeMap<u64, Built> = BTreeMap::new();
    let mut next = 0u64;
    let mut chunk_indexes = Vec::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut span: Option<(u64, u64)> = None;
    let mut end = None;
    loop {
        match from_pool.recv() {
            Ok(ToWriter::Chunk(built)) => {
                waiting.insert(built.index, built);
            }
            Ok(ToWriter::Failed(err)) => return Err(err),
            Ok(ToWriter::End {
                chunks,
                schemas,
                channels,
                topics,
            }) => end = Some((chunks, schemas, channels, topics)),
            Err(_) => {
                return Err(RecordError::WriterPanicked {
                    path: settings.path.clone(),
                });
            }
        }
        while let Some(built) = waiting.remove(&next) {
            let chunk_start = data.position;
            data.write(&built.head).map_err(io_err)?;
            data.write(&built.data).map_err(io_err)?;
            let index_start = data.position;
            data.write(&built.indexes).map_err(io_err)?;
            // Whole chunks reach the operating system one at a time: what a killed run leaves
            // on disk ends with complete chunks.
            data.out.flush().map_err(io_err)?;
            let h = &built.header;
            chunk_indexes.push(records::ChunkIndex {
                message_start_time: h.message_start_time,
                message_end_time: h.message_end_time,
                chunk_start_offset: chunk_start,
                chunk_length: index_start - chunk_start,
                message_index_offsets: built
                    .index_offsets
                    .iter()
                    .map(|(&id, &at)| (id, index_start + at))
                    .collect(),
                message_index_length: built.indexes.len() as u64,
                compression: h.compression.clone(),
                compressed_size: h.compressed_size,
                uncompressed_size: h.uncompressed_size,
            });
            for (id, n) in &built.counts {
                *counts.entry(*id).or_default() += n;
            }
            span = Some(match span {
                None => (h.message_start_time, h.message_end_time),
                Some((a, b)) => (a.min(h.message_start_time), b.max(h.message_end_time)),
            });
            if let Some(pause) = settings.throttle {
                std::thread::sleep(pause);
            }
            if settings.sync_interval.is_some_and(|n| data.unsynced >= n) {
                data.sync().map_err(io_err)?;
            }
            gate.release(built.released);
            next += 1;
        }
        if let Some((chunks, _, _, _)) = &end
            && next == *chunks
        {
            break;
        }
    }
    let (_, schemas, channels, topics) = end.expect("the loop ends on End");
    let parts = SummaryParts {
        statistics: records::Statistics {
            message_count: counts.values().sum(),
            schema_count: schemas.len() as u16,
            channel_count: channels.len() as u32,
            attachment_count: start.attachment_indexes.len() as u32,
            metadata_count: start.metadata_indexes.len() as u32,
            chunk_count: chunk_indexes.len() as u32,
            message_start_time: span.map_or(0, |s| s.0),
            message_end_time: span.map_or(0, |s| s.1),
            channel_message_counts: counts,
        },
        schemas,
        schema_data: file_descriptor_set().to_vec(),
        channels,
        chunk_indexes,
        attachment_indexes: start.attachment_indexes,
        metadata_indexes: start.metadata_indexes,
    };
    let crc = data.crc.clone().finalize();
    let tail = mcap_out::tail(&parts, data.position, crc);
    data.out.write_all(&tail).map_err(io_err)?;
    data.sync().map_err(io_err)?;
    Ok(Written {
        chunks: parts.chunk_indexes.len() as u32,
        topics: topics.into_iter().collect(),
        sync: data.sync,
    })
}
