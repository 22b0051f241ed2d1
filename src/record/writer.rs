//! [`Recorder`]: the MCAP writer on a background thread, fed through a bounded queue.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};

use super::frame::{Frame, FrameKind, topic};
use super::{
    ENCODING, METADATA_NAME, RecordError, SCHEMA_VERSION, TIME_SCALE, file_descriptor_set, log_time,
};

/// What a recording says about its run: the metadata record [`METADATA_NAME`] and the scene
/// attachment.
#[derive(Debug, Clone, Default)]
pub struct RecordingInfo {
    /// The scene file's name, e.g. `biaxial.toml`: the attachment is named after it (with
    /// `.toml` added when it lacks the extension).
    pub scene_name: String,
    /// The scene file as the user wrote it, stored as the attachment.
    pub scene_toml: String,
    /// The configuration after defaults and validation (metadata `resolved_config`).
    pub resolved_config: String,
    /// The sample's seed (metadata `seed`).
    pub seed: u64,
    /// More metadata entries; their keys must differ from polypack's own
    /// ([`RecordingInfo::RESERVED_KEYS`]).
    pub extra: BTreeMap<String, String>,
}

impl RecordingInfo {
    /// Keys of the metadata record that polypack fills itself.
    pub const RESERVED_KEYS: [&str; 7] = [
        "program",
        "program_version",
        "schema_version",
        "seed",
        "resolved_config",
        "time_scale",
        "scene_name",
    ];

    /// The attachment's name: the scene file's name, ending in `.toml`.
    pub fn attachment_name(&self) -> String {
        let name = if self.scene_name.is_empty() {
            "scene"
        } else {
            &self.scene_name
        };
        if name.ends_with(".toml") {
            name.to_owned()
        } else {
            format!("{name}.toml")
        }
    }

    fn metadata(&self, path: &Path) -> Result<BTreeMap<String, String>, RecordError> {
        if let Some(key) = self
            .extra
            .keys()
            .find(|k| Self::RESERVED_KEYS.contains(&k.as_str()))
        {
            return Err(RecordError::ReservedMetadataKey {
                path: path.to_owned(),
                key: key.clone(),
            });
        }
        let mut map = self.extra.clone();
        let own = [
            ("program", "polypack".to_owned()),
            ("program_version", env!("CARGO_PKG_VERSION").to_owned()),
            ("schema_version", SCHEMA_VERSION.to_owned()),
            ("seed", self.seed.to_string()),
            ("resolved_config", self.resolved_config.clone()),
            ("time_scale", TIME_SCALE.to_owned()),
            ("scene_name", self.scene_name.clone()),
        ];
        map.extend(own.into_iter().map(|(k, v)| (k.to_owned(), v)));
        Ok(map)
    }
}

/// Chunk compression. Recordings use zstd; the others exist for measurements and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    Zstd,
    Lz4,
    None,
}

/// How the recorder writes.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Frames the engine may be ahead of the disk before [`Recorder::log`] blocks. The queue
    /// holds whole frames: its memory is at most this many of the largest frame.
    pub queue_capacity: usize,
    /// Uncompressed size after which the writer starts a new chunk (the MCAP writer's target).
    pub chunk_size: u64,
    /// Wall time after which the chunk in progress is finished even if it is not full, so that
    /// a crash loses at most this much of the run. `None`: only size and `end_chunk` end chunks
    /// (then the file's bytes, not only its messages, are the same run after run).
    pub flush_interval: Option<Duration>,
    pub compression: ChunkCompression,
    /// zstd or lz4 level; 0 is the library's default (zstd 3).
    pub compression_level: u32,
    /// zstd worker threads; 0 compresses on the recorder thread itself, which is already off the
    /// engine's thread.
    pub compression_threads: u32,
    /// Chunk CRCs, checked by readers: a damaged chunk is reported instead of misread.
    pub chunk_crcs: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            queue_capacity: 32,
            chunk_size: mcap::WriteOptions::DEFAULT_CHUNK_SIZE,
            flush_interval: Some(Duration::from_secs(2)),
            compression: ChunkCompression::Zstd,
            compression_level: 0,
            compression_threads: 0,
            chunk_crcs: true,
        }
    }
}

/// Messages and bytes of one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TopicStats {
    pub messages: u64,
    /// Encoded (protobuf) bytes, before compression.
    pub message_bytes: u64,
}

/// What [`Recorder::finish`] reports.
#[derive(Debug, Clone, Default)]
pub struct RecordingStats {
    pub path: PathBuf,
    pub topics: BTreeMap<String, TopicStats>,
    pub messages: u64,
    /// Encoded message bytes of all topics, before compression.
    pub message_bytes: u64,
    /// Size of the finished file.
    pub file_bytes: u64,
    pub chunks: u32,
    /// How often [`Recorder::log`] had to wait for a full queue, and for how long in all.
    pub queue_full: u64,
    pub blocked: Duration,
    /// Wall time from [`Recorder::create`] to the end of [`Recorder::finish`].
    pub elapsed: Duration,
}

#[expect(
    clippy::large_enum_variant,
    reason = "a queue slot holds one frame's inline part (~400 B); boxing would allocate per message"
)]
enum Command {
    Channel {
        topic: String,
        kind: FrameKind,
    },
    Message {
        slot: u16,
        log_time: u64,
        frame: Frame,
    },
    EndChunk,
}

/// Printed once per process, the first time the engine has to wait for the disk.
static WARNED_QUEUE_FULL: AtomicBool = AtomicBool::new(false);

/// Writes one recording on a background thread. The engine calls [`Recorder::log`] for each
/// message it records and [`Recorder::end_chunk`] at each stage end; a topic it does not log costs
/// nothing. [`Recorder::finish`] writes the summary and index. Dropping the recorder finishes the
/// file too, but can only print a late write error instead of returning it.
pub struct Recorder {
    path: PathBuf,
    tx: Option<SyncSender<Command>>,
    thread: Option<JoinHandle<Result<ThreadStats, RecordError>>>,
    failed: Arc<AtomicBool>,
    /// Topics in the order of their first message: the slot is the index.
    topics: Vec<(String, FrameKind)>,
    last_time: Option<(u64, f64)>,
    queue_full: u64,
    blocked: Duration,
    started: Instant,
}

impl Recorder {
    /// Creates (or truncates) `path` and writes the header, the metadata record and the scene
    /// attachment before returning, so that errors such as a missing directory or a full disk
    /// show here.
    pub fn create(
        path: impl AsRef<Path>,
        info: &RecordingInfo,
        options: WriterOptions,
    ) -> Result<Recorder, RecordError> {
        let started = Instant::now();
        let path = path.as_ref().to_owned();
        let metadata = info.metadata(&path)?;
        let file = File::create(&path).map_err(|error| RecordError::Create {
            path: path.clone(),
            error,
        })?;
        let compression = match options.compression {
            ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
            ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
            ChunkCompression::None => None,
        };
        let mcap_err = |e| RecordError::from_mcap(&path, e);
        let mut writer = mcap::WriteOptions::new()
            .library(format!(
                "polypack/{} {}",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .compression(compression)
            .compression_level(options.compression_level)
            .compression_threads(options.compression_threads)
            .chunk_size(Some(options.chunk_size))
            .calculate_chunk_crcs(options.chunk_crcs)
            // Build each chunk in memory and write it at once: a crash then leaves no chunk with
            // a placeholder header on disk, and stream readers in other languages (which stop at
            // the first incomplete record) recover every complete chunk too.
            .disable_seeking(true)
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_err)?;
        writer
            .write_metadata(&Metadata {
                name: METADATA_NAME.to_owned(),
                metadata,
            })
            .map_err(mcap_err)?;
        writer
            .attach(&mcap::Attachment {
                log_time: 0,
                // Wall-clock time would make two runs of one scene differ.
                create_time: 0,
                name: info.attachment_name(),
                media_type: "application/toml".to_owned(),
                data: Cow::Borrowed(info.scene_toml.as_bytes()),
            })
            .map_err(mcap_err)?;
        writer.flush().map_err(mcap_err)?;

        let (tx, rx) = sync_channel(options.queue_capacity.max(1));
        let failed = Arc::new(AtomicBool::new(false));
        let thread = {
            let thread_path = path.clone();
            let failed = Arc::clone(&failed);
            let interval = options.flush_interval;
            std::thread::Builder::new()
                .name("polypack-recorder".to_owned())
                .spawn(move || {
                    let result = write_loop(writer, &rx, interval, &thread_path);
                    if result.is_err() {
                        failed.store(true, Ordering::Release);
                    }
                    result
                })
                .map_err(|error| RecordError::Create {
                    path: path.clone(),
                    error,
                })?
        };
        Ok(Recorder {
            path,
            tx: Some(tx),
            thread: Some(thread),
            failed,
            topics: Vec::new(),
            last_time: None,
            queue_full: 0,
            blocked: Duration::ZERO,
            started,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Queues `message` on `topic` at simulated time `time` (in t0). Times must not decrease
    /// from one call to the next (across all topics): the file's order is then its time order.
    /// A standard topic ([`topic::ALL`]) takes only its own message type; any other topic name
    /// takes the type of its first message. Blocks while the queue is full. An error of the
    /// writer thread (full disk, …) is returned by the next call after it happened.
    pub fn log(
        &mut self,
        topic: &str,
        time: f64,
        message: impl Into<Frame>,
    ) -> Result<(), RecordError> {
        let frame = message.into();
        let kind = frame.kind();
        let Some(log_time) = log_time(time) else {
            return Err(RecordError::InvalidTime {
                path: self.path.clone(),
                topic: topic.to_owned(),
                time,
            });
        };
        if let Some((previous, previous_time)) = self.last_time
            && log_time < previous
        {
            return Err(RecordError::TimeOrder {
                path: self.path.clone(),
                topic: topic.to_owned(),
                time,
                previous: previous_time,
            });
        }
        let slot = match self.topics.iter().position(|(t, _)| t == topic) {
            Some(slot) => {
                let expected = self.topics[slot].1;
                if expected != kind {
                    return Err(self.topic_type(topic, expected, kind));
                }
                slot
            }
            None => {
                if let Some(expected) = topic::kind(topic)
                    && expected != kind
                {
                    return Err(self.topic_type(topic, expected, kind));
                }
                self.send(Command::Channel {
                    topic: topic.to_owned(),
                    kind,
                })?;
                self.topics.push((topic.to_owned(), kind));
                self.topics.len() - 1
            }
        };
        self.send(Command::Message {
            slot: u16::try_from(slot).expect("fewer than 65536 topics"),
            log_time,
            frame,
        })?;
        self.last_time = Some((log_time, time));
        Ok(())
    }

    /// Ends the chunk in progress and hands it to the operating system: everything logged so far
    /// survives a crash of the process. Call it at every stage end.
    pub fn end_chunk(&mut self) -> Result<(), RecordError> {
        self.send(Command::EndChunk)
    }

    /// Writes the last chunk, the summary and the index, syncs the file to disk and reports.
    pub fn finish(mut self) -> Result<RecordingStats, RecordError> {
        self.tx = None;
        let thread = self.thread.take();
        let stats = join(&self.path, thread)?;
        let file_bytes = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        Ok(RecordingStats {
            path: self.path.clone(),
            messages: stats.topics.values().map(|t| t.messages).sum(),
            message_bytes: stats.topics.values().map(|t| t.message_bytes).sum(),
            topics: stats.topics,
            file_bytes,
            chunks: stats.chunks,
            queue_full: self.queue_full,
            blocked: self.blocked,
            elapsed: self.started.elapsed(),
        })
    }

    fn topic_type(&self, topic: &str, expected: FrameKind, got: FrameKind) -> RecordError {
        RecordError::TopicType {
            path: self.path.clone(),
            topic: topic.to_owned(),
            expected: expected.schema_name(),
            got: got.schema_name(),
        }
    }

    fn send(&mut self, command: Command) -> Result<(), RecordError> {
        if self.failed.load(Ordering::Acquire) {
            return Err(self.stop());
        }
        let Some(tx) = &self.tx else {
            return Err(RecordError::WriterStopped {
                path: self.path.clone(),
            });
        };
        let sent = match tx.try_send(command) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(command)) => {
                if !WARNED_QUEUE_FULL.swap(true, Ordering::Relaxed) {
                    eprintln!(
                        "recorder: disk is slower than the simulation; waiting for the writer"
                    );
                }
                let waiting = Instant::now();
                let sent = tx.send(command).map_err(|_| ());
                self.queue_full += 1;
                self.blocked += waiting.elapsed();
                sent
            }
            Err(TrySendError::Disconnected(_)) => Err(()),
        };
        sent.map_err(|()| self.stop())
    }

    /// The writer thread has stopped: its error, once; afterwards `WriterStopped`.
    fn stop(&mut self) -> RecordError {
        self.tx = None;
        match join(&self.path, self.thread.take()) {
            Err(err) => err,
            Ok(_) => RecordError::WriterStopped {
                path: self.path.clone(),
            },
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(thread) = self.thread.take()
            && let Err(err) = join(&self.path, Some(thread))
        {
            // The last chance to tell: nobody called finish to receive it.
            eprintln!("recorder: {err}");
        }
    }
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .field("last_time", &self.last_time.map(|(_, t)| t))
            .finish_non_exhaustive()
    }
}

fn join(
    path: &Path,
    thread: Option<JoinHandle<Result<ThreadStats, RecordError>>>,
) -> Result<ThreadStats, RecordError> {
    match thread {
        None => Err(RecordError::WriterStopped {
            path: path.to_owned(),
        }),
        Some(handle) => handle.join().unwrap_or_else(|_| {
            Err(RecordError::WriterPanicked {
                path: path.to_owned(),
            })
        }),
    }
}

#[derive(Debug, Default)]
struct ThreadStats {
    topics: BTreeMap<String, TopicStats>,
    chunks: u32,
}

struct Channel {
    id: u16,
    topic: String,
    sequence: u32,
    stats: TopicStats,
}

/// The recorder thread: encode, write, end chunks on request and on time; on a closed queue
/// write the summary. Returns at the first error, which closes the queue.
fn write_loop(
    mut writer: mcap::Writer<BufWriter<File>>,
    rx: &Receiver<Command>,
    flush_interval: Option<Duration>,
    path: &Path,
) -> Result<ThreadStats, RecordError> {
    let mcap_err = |e| RecordError::from_mcap(path, e);
    let mut channels: Vec<Channel> = Vec::new();
    let mut buf = Vec::new();
    // Start of the chunk in progress, if anything has gone into it.
    let mut chunk_started: Option<Instant> = None;
    loop {
        let command = match (chunk_started, flush_interval) {
            (Some(started), Some(interval)) => {
                let wait = (started + interval).saturating_duration_since(Instant::now());
                match rx.recv_timeout(wait) {
                    Ok(command) => Some(command),
                    Err(RecvTimeoutError::Timeout) => Some(Command::EndChunk),
                    Err(RecvTimeoutError::Disconnected) => None,
                }
            }
            _ => rx.recv().ok(),
        };
        let Some(command) = command else { break };
        match command {
            Command::Channel { topic, kind } => {
                let schema = writer
                    .add_schema(kind.schema_name(), ENCODING, file_descriptor_set())
                    .map_err(mcap_err)?;
                let id = writer
                    .add_channel(schema, &topic, ENCODING, &BTreeMap::new())
                    .map_err(mcap_err)?;
                channels.push(Channel {
                    id,
                    topic,
                    sequence: 0,
                    stats: TopicStats::default(),
                });
                chunk_started.get_or_insert_with(Instant::now);
            }
            Command::Message {
                slot,
                log_time,
                frame,
            } => {
                let channel = &mut channels[usize::from(slot)];
                buf.clear();
                frame.encode(&mut buf);
                drop(frame);
                writer
                    .write_to_known_channel(
                        &MessageHeader {
                            channel_id: channel.id,
                            sequence: channel.sequence,
                            log_time,
                            publish_time: log_time,
                        },
                        &buf,
                    )
                    .map_err(mcap_err)?;
                channel.sequence = channel.sequence.wrapping_add(1);
                channel.stats.messages += 1;
                channel.stats.message_bytes += buf.len() as u64;
                let started = *chunk_started.get_or_insert_with(Instant::now);
                if flush_interval.is_some_and(|interval| started.elapsed() >= interval) {
                    writer.flush().map_err(mcap_err)?;
                    chunk_started = None;
                }
            }
            Command::EndChunk => {
                if chunk_started.take().is_some() {
                    writer.flush().map_err(mcap_err)?;
                }
            }
        }
    }
    let summary = writer.finish().map_err(mcap_err)?;
    let file = writer
        .into_inner()
        .into_inner()
        .map_err(|e| RecordError::Write {
            path: path.to_owned(),
            error: e.into_error(),
        })?;
    file.sync_all().map_err(|error| RecordError::Write {
        path: path.to_owned(),
        error,
    })?;
    Ok(ThreadStats {
        topics: channels.into_iter().map(|c| (c.topic, c.stats)).collect(),
        chunks: summary.stats.map(|s| s.chunk_count).unwrap_or(0),
    })
}
