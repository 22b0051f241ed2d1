//! The recorder's threads, behind [`Recorder`](super::Recorder):
//!
//! ```text
//! engine ──messages──▶ open chunk ──chunks──▶ pool (encode, CRC, compress) ──▶ writer (in order)
//! ```
//!
//! - The engine's thread puts each message into the *open chunk* (under one lock, with no
//!   thread to wake) and hands the chunk to the pool when it is full, at every `end_chunk`, or
//!   — from a small *flusher* thread — after the flush interval.
//! - The *pool* builds each chunk on its own thread: protobuf encoding, the CRC, compression,
//!   the message indexes. Chunks are independent, so as many are built at once as the pool has
//!   threads.
//! - The *writer* puts the finished chunks back in order and writes each one whole, with its
//!   message indexes, then hands it to the operating system. A killed run therefore leaves only
//!   complete chunks before the cut, and every stream reader recovers them.
//!
//! One budget ([`Shared`]) bounds the memory of all of them: the engine reserves each message's
//! encoded size before it goes into the open chunk, and the writer gives it back once the
//! message's chunk is written.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::records::{self, MessageHeader};

use super::frame::Frame;
use super::mcap_out::{self, MESSAGE_OVERHEAD, SummaryParts};
use super::sink::Sink;
use super::writer::{Compression, TopicStats};
use super::{RecordError, file_descriptor_set};

/// One message on its way into a chunk.
pub(crate) struct Queued {
    pub channel: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub frame: Frame,
    /// Encoded length of `frame`.
    pub size: u64,
}

/// What the engine's thread, the flusher and the writer share: the byte budget and the chunk
/// being filled.
pub(crate) struct Shared {
    capacity: u64,
    state: Mutex<State>,
    /// Chunk buffers the writer is done with, for the next chunks.
    spares: Spares,
    /// Signalled when the writer gives bytes back (or stops).
    freed: Condvar,
    /// Signalled when a chunk starts, and at the end, for the flusher.
    started: Condvar,
}

struct State {
    /// Bytes reserved: messages in the open chunk, in chunks being built, in chunks waiting to
    /// be written.
    held: u64,
    peak: u64,
    /// The writer stopped (an error): nothing will be released any more.
    closed: bool,
    /// No more messages: the flusher ends.
    finished: bool,
    chunk: OpenChunk,
}

#[derive(Default)]
struct OpenChunk {
    /// Schema and channel records of the channels that start in this chunk.
    prefix: Vec<u8>,
    messages: Vec<Queued>,
    bytes: u64,
    /// When its first message came.
    started: Option<Instant>,
    /// Index of this chunk in the file's order.
    index: u64,
}

impl OpenChunk {
    /// The chunk, if it has messages, and a fresh one in its place.
    fn take(&mut self) -> Option<Job> {
        if self.messages.is_empty() {
            return None;
        }
        let job = Job {
            index: self.index,
            prefix: std::mem::take(&mut self.prefix),
            messages: std::mem::take(&mut self.messages),
            bytes: std::mem::take(&mut self.bytes),
        };
        self.index += 1;
        self.started = None;
        Some(job)
    }
}

/// Empty chunk buffers, handed back by the writer for the pool's next chunks, up to `limit`
/// bytes of capacity (a quarter of the budget). A new buffer of a chunk's size is memory the
/// kernel zeroes page by page as the encoder first writes it: without the spares that was 61 %
/// of the page faults of an every-step run, and 0.2–0.4 CPU s of 32 × 32's.
struct Spares {
    limit: u64,
    /// The buffers and the sum of their capacities.
    list: Mutex<(Vec<Vec<u8>>, u64)>,
}

impl Spares {
    /// An empty buffer with room for `capacity` bytes.
    fn take(&self, capacity: usize) -> Vec<u8> {
        let spare = {
            let mut list = self.list.lock().unwrap_or_else(|e| e.into_inner());
            let spare = list.0.pop();
            if let Some(b) = &spare {
                list.1 -= b.capacity() as u64;
            }
            spare
        };
        match spare {
            Some(mut buffer) => {
                buffer.clear();
                buffer.reserve(capacity);
                buffer
            }
            None => Vec::with_capacity(capacity),
        }
    }

    /// Keeps `buffer` for a later chunk, if there is room under the limit.
    fn give(&self, buffer: Vec<u8>) {
        let size = buffer.capacity() as u64;
        if size == 0 {
            return;
        }
        let mut list = self.list.lock().unwrap_or_else(|e| e.into_inner());
        if list.1 + size <= self.limit {
            list.1 += size;
            list.0.push(buffer);
        }
    }
}

/// What [`Shared::offer`] did.
pub(crate) enum Offer {
    /// Taken, after waiting this long for the writer (zero: at once); and the chunk it filled.
    Taken(Duration, Option<Job>),
    /// Not taken: the buffer is full and the caller would not wait.
    Full,
    /// The writer has stopped.
    Closed,
}

impl Shared {
    pub fn new(capacity: u64) -> Self {
        Shared {
            capacity: capacity.max(1),
            spares: Spares {
                limit: capacity / 4,
                list: Mutex::new((Vec::new(), 0)),
            },
            state: Mutex::new(State {
                held: 0,
                peak: 0,
                closed: false,
                finished: false,
                chunk: OpenChunk::default(),
            }),
            freed: Condvar::new(),
            started: Condvar::new(),
        }
    }

    pub fn capacity(&self) -> u64 {
        self.capacity
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // The state stays consistent whatever panicked while holding the lock.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Puts `message` into the open chunk if its bytes fit into the buffer under `limit` (a
    /// message larger than everything fits into an empty buffer); otherwise waits for the
    /// writer when `wait`, or gives up. Returns the chunk when this message filled it to
    /// `chunk_size`.
    pub fn offer(&self, message: Queued, limit: u64, wait: bool, chunk_size: u64) -> Offer {
        let bytes = message.size + MESSAGE_OVERHEAD;
        let fits = |s: &State| s.held == 0 || s.held.saturating_add(bytes) <= limit;
        let mut s = self.lock();
        let mut waited = Duration::ZERO;
        if !s.closed && !fits(&s) {
            if !wait {
                return Offer::Full;
            }
            let since = Instant::now();
            while !s.closed && !fits(&s) {
                s = self.freed.wait(s).unwrap_or_else(|e| e.into_inner());
            }
            waited = since.elapsed();
        }
        if s.closed {
            return Offer::Closed;
        }
        s.held += bytes;
        s.peak = s.peak.max(s.held);
        let chunk = &mut s.chunk;
        chunk.messages.push(message);
        chunk.bytes += bytes;
        let job = if chunk.bytes >= chunk_size {
            chunk.take()
        } else {
            if chunk.started.is_none() {
                chunk.started = Some(Instant::now());
                self.started.notify_one();
            }
            None
        };
        Offer::Taken(waited, job)
    }

    /// Appends records (schema, channel) for the open chunk to carry before its messages.
    pub fn prefix(&self, write: impl FnOnce(&mut Vec<u8>)) {
        write(&mut self.lock().chunk.prefix);
    }

    /// The open chunk, ended now.
    pub fn end_chunk(&self) -> Option<Job> {
        self.lock().chunk.take()
    }

    /// The last chunk, and how many chunks there are in all; the flusher is told to stop.
    pub fn finish(&self) -> (Option<Job>, u64) {
        let mut s = self.lock();
        s.finished = true;
        let job = s.chunk.take();
        let chunks = s.chunk.index;
        drop(s);
        self.started.notify_all();
        (job, chunks)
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
    pub flush_interval: Option<Duration>,
    pub compression: Compression,
    pub chunk_crcs: bool,
    pub sync_interval: Option<u64>,
    pub direct_io: bool,
    pub throttle: Option<Duration>,
}

/// The messages of one chunk, and the schema and channel records of the channels it is the
/// first to use.
pub(crate) struct Job {
    index: u64,
    prefix: Vec<u8>,
    messages: Vec<Queued>,
    /// Encoded bytes of the messages with their record heads: the chunk's uncompressed size,
    /// less the prefix, and what the budget gets back once it is written.
    bytes: u64,
}

/// A chunk ready to be written.
struct Built {
    index: u64,
    /// Opcode, length and chunk header.
    head: Vec<u8>,
    /// The compressed records.
    data: Vec<u8>,
    /// The CRC of `data`, computed on the pool's thread.
    data_crc: crc32fast::Hasher,
    /// The message index records, and where each channel's starts in `indexes`.
    indexes: Vec<u8>,
    index_offsets: BTreeMap<u16, u64>,
    counts: BTreeMap<u16, u64>,
    header: records::ChunkHeader,
    released: u64,
}

enum ToWriter {
    Chunk(Built),
    /// Building a chunk failed.
    Failed(RecordError),
    /// No more chunks after `chunks` in all; and what the summary lists.
    End(End),
}

/// What the summary lists besides the chunks.
pub(crate) struct End {
    pub chunks: u64,
    /// (id, name, encoding) of every schema.
    pub schemas: Vec<(u16, String, String)>,
    pub channels: Vec<records::Channel>,
    pub topics: Vec<(String, TopicStats)>,
}

/// What the writer thread reports.
#[derive(Debug, Default)]
pub(crate) struct Written {
    pub topics: BTreeMap<String, TopicStats>,
    pub chunks: u32,
    /// Time spent in `fdatasync` during the run and at its end.
    pub sync: Duration,
    /// Whether the data section went past the page cache.
    pub direct_io: bool,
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

/// Hands chunks to the pool; the pool hands them to the writer.
#[derive(Clone)]
pub(crate) struct Spawner {
    to_pool: Sender<Job>,
    to_writer: Sender<ToWriter>,
    shared: Arc<Shared>,
}

impl Spawner {
    pub fn spawn(&self, job: Job) {
        if self.shared.is_closed() {
            // The writer has stopped: building the chunk would be wasted.
            return;
        }
        // The pool's threads end only once every spawner is gone, so this cannot fail while
        // `self` exists (unless every one of them died outside its `catch_unwind`).
        let _ = self.to_pool.send(job);
    }

    /// Tells the writer that no chunk comes after the `end.chunks` it was given.
    pub fn end(self, end: End) {
        let _ = self.to_writer.send(ToWriter::End(end));
    }
}

/// The threads of one recording.
pub(crate) struct Threads {
    pub spawner: Spawner,
    pub flusher: Option<JoinHandle<()>>,
    pub writer: WriterThread,
}

/// Starts the pool of `workers` threads, the writer and (with a flush interval) the flusher.
pub(crate) fn start(
    settings: Settings,
    workers: usize,
    start: FileStart,
    shared: Arc<Shared>,
) -> std::io::Result<Threads> {
    let (to_writer, from_pool) = std::sync::mpsc::channel();
    let writer = {
        let settings = settings.clone();
        let shared = Arc::clone(&shared);
        std::thread::Builder::new()
            .name("polypack-recorder-writer".to_owned())
            .spawn(move || {
                yield_to_the_engine();
                let result = write_loop(&settings, start, &from_pool, &shared);
                if result.is_err() {
                    shared.close();
                }
                result
            })?
    };
    // The pool: plain threads that sleep on the job channel between chunks. (A rayon pool's idle
    // threads spin for a while before they sleep, on cores the engine wants.)
    let (to_pool, jobs) = std::sync::mpsc::channel::<Job>();
    let jobs = Arc::new(Mutex::new(jobs));
    for k in 0..workers.max(1) {
        let (jobs, to_writer, shared) = (Arc::clone(&jobs), to_writer.clone(), Arc::clone(&shared));
        let (compression, crcs, path) = (
            settings.compression,
            settings.chunk_crcs,
            settings.path.clone(),
        );
        std::thread::Builder::new()
            .name(format!("polypack-recorder-chunk-{k}"))
            .spawn(move || {
                yield_to_the_engine();
                loop {
                    // The lock is held only while waiting for the next job.
                    let next = jobs.lock().unwrap_or_else(|e| e.into_inner()).recv();
                    let Ok(job) = next else {
                        // Every spawner is gone: the recording is finished.
                        return;
                    };
                    let built = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        build(job, compression, crcs, &shared.spares)
                    }));
                    let message = match built {
                        Ok(Ok(built)) => ToWriter::Chunk(built),
                        Ok(Err(error)) => ToWriter::Failed(RecordError::Write {
                            path: path.clone(),
                            error,
                        }),
                        Err(_) => {
                            ToWriter::Failed(RecordError::WriterPanicked { path: path.clone() })
                        }
                    };
                    // A closed channel means the writer has already stopped on an error.
                    let _ = to_writer.send(message);
                }
            })?;
    }
    let spawner = Spawner {
        to_pool,
        to_writer,
        shared,
    };
    let flusher = match settings.flush_interval {
        None => None,
        Some(interval) => {
            let spawner = spawner.clone();
            Some(
                std::thread::Builder::new()
                    .name("polypack-recorder-flush".to_owned())
                    .spawn(move || {
                        yield_to_the_engine();
                        flush_loop(&spawner, interval)
                    })?,
            )
        }
    };
    Ok(Threads {
        spawner,
        flusher,
        writer,
    })
}

/// Lowers the calling thread's scheduling priority (nice 10, Linux), so that a recorder thread
/// takes a core from the simulation only when no core is idle. It cannot starve: when the
/// buffer is full the engine waits for the writer (or drops frames, where the scene says so).
/// Where thread priorities cannot be set this does nothing.
fn yield_to_the_engine() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority only reads its arguments; `who` 0 with PRIO_PROCESS is, on Linux,
    // the calling thread. A failure (not permitted) leaves the priority as it was.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, RECORDER_NICE);
    }
}

/// The niceness of the recorder's threads (0 is the default, 19 the lowest priority).
#[cfg(target_os = "linux")]
const RECORDER_NICE: libc::c_int = 10;

/// Ends every chunk that has been open for `interval` of wall time, so that a crash loses at
/// most that much of a run that logs slowly.
fn flush_loop(spawner: &Spawner, interval: Duration) {
    let shared = &spawner.shared;
    let mut s = shared.lock();
    while !s.finished {
        match s.chunk.started {
            Some(started) if started.elapsed() >= interval => {
                let job = s.chunk.take();
                drop(s);
                if let Some(job) = job {
                    spawner.spawn(job);
                }
                s = shared.lock();
            }
            Some(started) => {
                let wait = (started + interval).saturating_duration_since(Instant::now());
                s = shared
                    .started
                    .wait_timeout(s, wait)
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
            None => s = shared.started.wait(s).unwrap_or_else(|e| e.into_inner()),
        }
    }
}

thread_local! {
    /// Each pool thread keeps its zstd context (level, context) from chunk to chunk.
    static ZSTD: std::cell::RefCell<Option<(i32, zstd::bulk::Compressor<'static>)>> =
        const { std::cell::RefCell::new(None) };
}

/// Builds one chunk: encodes its messages into records, checksums and compresses them, and
/// writes its message indexes.
fn build(
    job: Job,
    compression: Compression,
    crcs: bool,
    spares: &Spares,
) -> std::io::Result<Built> {
    let mut records = spares.take(job.prefix.len() + job.bytes as usize);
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
    // The CRC of the records: the chunk's own (with `crcs`) and, uncompressed, also the CRC of
    // the chunk's data in the data section, which the writer combines instead of reading the
    // bytes again.
    let records_crc = (crcs || matches!(compression, Compression::None)).then(|| crc_of(&records));
    let crc = match &records_crc {
        Some(hasher) if crcs => hasher.clone().finalize(),
        _ => 0,
    };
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
    // Compressed, the records' buffer is free now (uncompressed, it is `data`).
    spares.give(records);
    let data_crc = match records_crc {
        Some(hasher) if matches!(compression, Compression::None) => hasher,
        _ => crc_of(&data),
    };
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
        data_crc,
        indexes,
        index_offsets,
        counts,
        header,
        released: job.bytes,
    })
}

/// The running CRC-32 of `bytes` (its length included, so that it can be combined).
fn crc_of(bytes: &[u8]) -> crc32fast::Hasher {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(bytes);
    hasher
}

/// Counts what goes into the data section (its length and CRC) on its way to the file.
struct DataSection {
    out: Sink,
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

    /// [`write`](Self::write) of bytes whose CRC is known: combined into the section's, not
    /// computed again.
    fn write_hashed(&mut self, bytes: &[u8], crc: &crc32fast::Hasher) -> std::io::Result<()> {
        self.out.write_all(bytes)?;
        self.crc.combine(crc);
        self.position += bytes.len() as u64;
        self.unsynced += bytes.len() as u64;
        Ok(())
    }

    fn sync(&mut self) -> std::io::Result<()> {
        let started = Instant::now();
        self.out.sync()?;
        self.sync += started.elapsed();
        self.unsynced = 0;
        Ok(())
    }

    /// The last bytes are written: the file cut to its length and synced.
    fn finish(&mut self) -> std::io::Result<()> {
        let started = Instant::now();
        self.out.finish()?;
        self.sync += started.elapsed();
        Ok(())
    }
}

/// The writer: chunks in order, then the summary.
fn write_loop(
    settings: &Settings,
    start: FileStart,
    from_pool: &Receiver<ToWriter>,
    shared: &Shared,
) -> Result<Written, RecordError> {
    let io_err = |error| RecordError::Write {
        path: settings.path.clone(),
        error,
    };
    let mut data = DataSection {
        out: Sink::open(start.file, start.position, settings.direct_io).map_err(io_err)?,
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
            Ok(ToWriter::End(e)) => end = Some(e),
            Err(_) => {
                return Err(RecordError::WriterPanicked {
                    path: settings.path.clone(),
                });
            }
        }
        while let Some(built) = waiting.remove(&next) {
            let chunk_start = data.position;
            data.write(&built.head).map_err(io_err)?;
            data.write_hashed(&built.data, &built.data_crc)
                .map_err(io_err)?;
            shared.spares.give(built.data);
            let index_start = data.position;
            data.write(&built.indexes).map_err(io_err)?;
            // Whole chunks reach the operating system one at a time: what a killed run leaves
            // on disk ends with complete chunks.
            data.out.end_chunk().map_err(io_err)?;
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
            shared.release(built.released);
            next += 1;
        }
        if end.as_ref().is_some_and(|e| next == e.chunks) {
            break;
        }
    }
    let End {
        schemas,
        channels,
        topics,
        ..
    } = end.expect("the loop ends on End");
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
    data.finish().map_err(io_err)?;
    Ok(Written {
        chunks: parts.chunk_indexes.len() as u32,
        topics: topics.into_iter().collect(),
        sync: data.sync,
        direct_io: data.out.is_direct(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spare_buffers_come_back_empty_and_within_their_limit() {
        let spares = Spares {
            limit: 3 << 20,
            list: Mutex::new((Vec::new(), 0)),
        };
        let mut first = spares.take(1 << 20);
        assert!(first.capacity() >= 1 << 20);
        first.extend_from_slice(&[7; 1000]);
        let at = first.as_ptr();
        spares.give(first);
        // The same memory again, empty, and grown where more is asked.
        let again = spares.take(1000);
        assert_eq!((again.as_ptr(), again.len()), (at, 0));
        spares.give(again);
        let larger = spares.take(2 << 20);
        assert!(larger.is_empty() && larger.capacity() >= 2 << 20);
        // Kept only up to the limit; empty vectors are not kept at all.
        let sizes = [larger.capacity(), 1 << 20, 1 << 20];
        spares.give(larger);
        spares.give(Vec::with_capacity(1 << 20));
        spares.give(Vec::with_capacity(1 << 20));
        spares.give(Vec::new());
        let (list, held) = &*spares.list.lock().unwrap();
        let kept: u64 = list.iter().map(|b| b.capacity() as u64).sum();
        assert_eq!(kept, *held);
        assert!(*held <= 3 << 20, "{held} bytes kept");
        assert_eq!(
            list.len(),
            2,
            "{sizes:?}: the third buffer exceeds the limit"
        );
    }
}
