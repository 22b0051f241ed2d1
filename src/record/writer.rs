//! [`Recorder`]: the engine's side of a recording. It checks and queues each message; the
//! threads of [`super::pipeline`] build, compress and write the chunks.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mcap::records::{self, Metadata, op};

use super::frame::{Frame, FrameKind, topic};
use super::mcap_out;
use super::pipeline::{
    self, End, FileStart, Job, Offer, Queued, Settings, Shared, Threads, Written,
};
use super::proto;
use super::sink;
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

/// How chunks are compressed. Every choice is a standard MCAP chunk compression that the
/// third-party readers decode (`zstd`, `lz4`, or none); the trade of speed against size of each
/// is measured in `docs/recording.md`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd at `level`: 1 ..= 22 (higher is smaller and slower), or the fast levels −7 ..= −1.
    Zstd { level: i32 },
    /// LZ4 frames, default level.
    Lz4,
    /// Uncompressed chunks.
    None,
}

impl Compression {
    /// The zstd levels a scene may ask for (0, zstd's alias of its default 3, is refused so that
    /// every spelling means one thing).
    pub const ZSTD_LEVELS: std::ops::RangeInclusive<i32> = -7..=22;

    /// The default: uncompressed chunks. Recorded frames are mostly doubles, which zstd's fast
    /// levels shrink by 7–12 % only. Recording every step of the bundled scene on 2 cores with the
    /// file on the disk, that cost +36 % over recording off at zstd −3 and +26 % at −7, against
    /// +20 % uncompressed (paired rounds, 2026-12-18); for archives, `"zstd 19"` takes 27–37 % off
    /// (docs/recording.md has the measurements).
    pub const DEFAULT: Compression = Compression::None;

    /// Parses the scene spelling: `"zstd"` (level 3), `"zstd N"`, `"lz4"`, `"none"`.
    pub fn parse(text: &str) -> Option<Compression> {
        let t = text.trim();
        match t {
            "lz4" => return Some(Compression::Lz4),
            "none" => return Some(Compression::None),
            "zstd" => return Some(Compression::Zstd { level: 3 }),
            _ => {}
        }
        let level: i32 = t.strip_prefix("zstd ")?.trim().parse().ok()?;
        (Self::ZSTD_LEVELS.contains(&level) && level != 0).then_some(Compression::Zstd { level })
    }

    /// The scene spelling.
    pub fn spelling(&self) -> String {
        match self {
            Compression::Zstd { level } => format!("zstd {level}"),
            Compression::Lz4 => "lz4".to_owned(),
            Compression::None => "none".to_owned(),
        }
    }

    /// The chunk compression name MCAP stores.
    pub fn mcap_name(&self) -> &'static str {
        match self {
            Compression::Zstd { .. } => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "",
        }
    }
}

impl Default for Compression {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How the recorder writes.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Encoded message bytes the recorder may hold at once: queued, being built into chunks, or
    /// compressed and waiting to be written. When it is full, [`Recorder::log`] waits (or drops
    /// the frame, for a topic in `drop_when_behind`). A single message larger than this still
    /// goes through, alone. The process's memory for the recording is at most about twice this
    /// (the frames, then their chunks uncompressed and compressed).
    pub buffer_bytes: u64,
    /// Uncompressed size after which a chunk ends.
    pub chunk_size: u64,
    /// Wall time after which the chunk in progress is finished even if it is not full, so that
    /// a crash loses at most this much of the run. `None`: only size and `end_chunk` end chunks
    /// (then the file's bytes, not only its messages, are the same run after run).
    pub flush_interval: Option<Duration>,
    pub compression: Compression,
    /// Threads that build and compress chunks; 0: as many as the engine's thread pool has
    /// (`RAYON_NUM_THREADS`). The file does not depend on it.
    pub workers: usize,
    /// Chunk CRCs, checked by readers: a damaged chunk is reported instead of misread.
    pub chunk_crcs: bool,
    /// Topics whose frames are dropped, rather than waited for, while the buffer is full. Each
    /// run of dropped frames is logged on [`topic::GAPS`] as a [`proto::Gap`]. Empty: lossless.
    pub drop_when_behind: Vec<String>,
    /// Bytes written between two `fdatasync`s, so that the disk works while the engine does and
    /// the end of the run does not wait for all of it; `None`: only at the end.
    pub sync_interval: Option<u64>,
    /// Write the file past the page cache (direct I/O) where the file system allows it, or
    /// through it (`record::sink`; docs/recording.md, "Past the page cache").
    pub direct_io: bool,
    /// Sleep this long after writing each chunk: a disk slower than the engine, on purpose
    /// (tests and benchmarks of the behaviour when the recording is behind).
    pub throttle: Option<Duration>,
}

impl WriterOptions {
    pub const DEFAULT_BUFFER_BYTES: u64 = 256 << 20;
    pub const DEFAULT_CHUNK_SIZE: u64 = 1 << 20;
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            buffer_bytes: Self::DEFAULT_BUFFER_BYTES,
            chunk_size: Self::DEFAULT_CHUNK_SIZE,
            flush_interval: Some(Duration::from_secs(2)),
            compression: Compression::DEFAULT,
            workers: 0,
            chunk_crcs: true,
            drop_when_behind: Vec::new(),
            sync_interval: Some(64 << 20),
            direct_io: true,
            throttle: None,
        }
    }
}

/// Messages and bytes of one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TopicStats {
    /// Messages written.
    pub messages: u64,
    /// Encoded (protobuf) bytes written, before compression.
    pub message_bytes: u64,
    /// Frames dropped while the recording was behind (see [`WriterOptions::drop_when_behind`]).
    pub dropped: u64,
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
    /// How often [`Recorder::log`] had to wait for a full buffer, and for how long in all.
    pub queue_full: u64,
    pub blocked: Duration,
    /// Frames dropped in all, and the gaps they make (the messages on [`topic::GAPS`]).
    pub dropped: u64,
    pub gaps: u64,
    /// The buffer's bound ([`WriterOptions::buffer_bytes`]) and the most it ever held.
    pub buffer_bytes: u64,
    pub peak_buffered: u64,
    /// Time the writer spent in `fdatasync`.
    pub sync: Duration,
    /// Whether the file was written past the page cache ([`WriterOptions::direct_io`] and a file
    /// system that allows it).
    pub direct_io: bool,
    /// Wall time from [`Recorder::create`] to the end of [`Recorder::finish`].
    pub elapsed: Duration,
}

/// Printed once per process, the first time the engine has to wait for the recording, and the
/// first time it drops a frame.
static WARNED_WAIT: AtomicBool = AtomicBool::new(false);
static WARNED_DROP: AtomicBool = AtomicBool::new(false);

/// One topic as the engine's side knows it.
#[derive(Debug)]
struct Slot {
    topic: String,
    kind: FrameKind,
    /// MCAP channel and schema ids.
    channel: u16,
    schema: u16,
    /// Every frame offered gets the next number, dropped ones too: a reader sees a dropped run
    /// as a jump in the MCAP sequence numbers as well as on /gaps.
    sequence: u32,
    droppable: bool,
    stats: TopicStats,
    /// The frames dropped since the last one kept.
    gap: Option<proto::Gap>,
}

/// Writes one recording. The engine calls [`Recorder::log`] for each message it records and
/// [`Recorder::end_chunk`] at each stage end; a topic it does not log costs nothing.
/// [`Recorder::finish`] writes the summary and index. Dropping the recorder finishes the file
/// too, but can only print a late write error instead of returning it.
pub struct Recorder {
    path: PathBuf,
    shared: Arc<Shared>,
    /// `None` once the threads have been joined.
    threads: Option<Threads>,
    chunk_size: u64,
    /// Topics in the order of their first message: the slot is the index.
    slots: Vec<Slot>,
    /// Schema ids by message type, in the order of first use.
    schemas: Vec<(FrameKind, u16)>,
    drop_when_behind: Vec<String>,
    last_time: Option<(u64, f64)>,
    queue_full: u64,
    blocked: Duration,
    gaps: u64,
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
        let create_err = |error| RecordError::Create {
            path: path.clone(),
            error,
        };
        let mut file = sink::create(&path).map_err(create_err)?;

        let mut bytes = mcap::MAGIC.to_vec();
        mcap_out::record(
            &mut bytes,
            op::HEADER,
            &records::Header {
                // The MCAP protobuf profile has no name of its own; mcap's writer leaves it
                // empty too.
                profile: String::new(),
                library: format!(
                    "polypack/{} {}",
                    env!("CARGO_PKG_VERSION"),
                    mcap::LIBRARY_IDENTIFIER
                ),
            },
        );
        let metadata_at = bytes.len() as u64;
        mcap_out::record(
            &mut bytes,
            op::METADATA,
            &Metadata {
                name: METADATA_NAME.to_owned(),
                metadata,
            },
        );
        let metadata_index = records::MetadataIndex {
            offset: metadata_at,
            length: bytes.len() as u64 - metadata_at,
            name: METADATA_NAME.to_owned(),
        };
        let attachment_at = bytes.len() as u64;
        let attachment = records::AttachmentHeader {
            log_time: 0,
            // Wall-clock time would make two runs of one scene differ.
            create_time: 0,
            name: info.attachment_name(),
            media_type: "application/toml".to_owned(),
        };
        mcap_out::attachment(&mut bytes, &attachment, info.scene_toml.as_bytes());
        let attachment_index = records::AttachmentIndex {
            offset: attachment_at,
            length: bytes.len() as u64 - attachment_at,
            log_time: attachment.log_time,
            create_time: attachment.create_time,
            data_size: info.scene_toml.len() as u64,
            name: attachment.name,
            media_type: attachment.media_type,
        };
        file.write_all(&bytes)
            .and_then(|()| file.flush())
            .map_err(|error| RecordError::Write {
                path: path.clone(),
                error,
            })?;
        let mut crc = crc32fast::Hasher::new();
        crc.update(&bytes);
        let start = FileStart {
            file,
            position: bytes.len() as u64,
            crc,
            attachment_indexes: vec![attachment_index],
            metadata_indexes: vec![metadata_index],
        };

        let shared = Arc::new(Shared::new(options.buffer_bytes));
        let workers = match options.workers {
            0 => rayon::current_num_threads(),
            n => n,
        };
        // A chunk must fill before the buffer does, or the engine would wait for a chunk that
        // only its own next message could finish.
        let chunk_size = options.chunk_size.clamp(1, (shared.capacity() / 4).max(1));
        let settings = Settings {
            path: path.clone(),
            flush_interval: options.flush_interval,
            compression: options.compression,
            chunk_crcs: options.chunk_crcs,
            sync_interval: options.sync_interval,
            direct_io: options.direct_io,
            throttle: options.throttle,
        };
        let threads =
            pipeline::start(settings, workers, start, Arc::clone(&shared)).map_err(create_err)?;
        Ok(Recorder {
            path,
            shared,
            threads: Some(threads),
            chunk_size,
            slots: Vec::new(),
            schemas: Vec::new(),
            drop_when_behind: options.drop_when_behind,
            last_time: None,
            queue_full: 0,
            blocked: Duration::ZERO,
            gaps: 0,
            started,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Queues `message` on `topic` at simulated time `time` (in t0). Times must not decrease
    /// from one call to the next (across all topics): the file's order is then its time order.
    /// A standard topic ([`topic::ALL`]) takes only its own message type; any other topic name
    /// takes the type of its first message. Waits while the buffer is full, unless the topic is
    /// one of [`WriterOptions::drop_when_behind`]: then the frame is dropped and the gap logged.
    /// An error of the writer (full disk, …) is returned by the next call after it happened.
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
        let slot = self.slot(topic, kind)?;
        let size = frame.encoded_len() as u64;
        let capacity = self.shared.capacity();
        let s = &mut self.slots[slot];
        let sequence = s.sequence;
        s.sequence = s.sequence.wrapping_add(1);
        let (droppable, limit) = match (s.droppable, &s.gap) {
            // Once a gap is open, frames are kept again only when half the buffer is free, so
            // that a recording just behind the engine drops runs of frames, not every other one.
            (true, Some(_)) => (true, capacity / 2),
            (droppable, _) => (droppable, capacity),
        };
        let (step, channel) = (frame.step(), s.channel);
        let queued = Queued {
            channel,
            sequence,
            log_time,
            frame,
            size,
        };
        self.last_time = Some((log_time, time));
        let job = match self
            .shared
            .offer(queued, limit, !droppable, self.chunk_size)
        {
            Offer::Closed => return Err(self.stop()),
            Offer::Full => {
                self.drop_frame(slot, step, time, size);
                return Ok(());
            }
            Offer::Taken(waited, job) => {
                if !waited.is_zero() {
                    self.waited(waited);
                }
                job
            }
        };
        let s = &mut self.slots[slot];
        s.stats.messages += 1;
        s.stats.message_bytes += size;
        if let Some(job) = job {
            self.spawn(job);
        }
        if let Some(gap) = self.slots[slot].gap.take() {
            // Logged right after the frame that closes it, at the same time.
            self.log_gap(gap, log_time)?;
        }
        Ok(())
    }

    /// The slot of `topic`, made (and its schema and channel records queued) on its first
    /// message.
    fn slot(&mut self, topic: &str, kind: FrameKind) -> Result<usize, RecordError> {
        if let Some(slot) = self.slots.iter().position(|s| s.topic == topic) {
            let expected = self.slots[slot].kind;
            if expected != kind {
                return Err(self.topic_type(topic, expected, kind));
            }
            return Ok(slot);
        }
        if let Some(expected) = topic::kind(topic)
            && expected != kind
        {
            return Err(self.topic_type(topic, expected, kind));
        }
        if self.slots.len() >= usize::from(u16::MAX) {
            return Err(RecordError::WriterStopped {
                path: self.path.clone(),
            });
        }
        let (schema, new_schema) = match self.schemas.iter().find(|(k, _)| *k == kind) {
            Some(&(_, id)) => (id, false),
            None => {
                let id = self.schemas.len() as u16 + 1;
                self.schemas.push((kind, id));
                (id, true)
            }
        };
        let channel = self.slots.len() as u16 + 1;
        self.shared.prefix(|out| {
            if new_schema {
                mcap_out::schema(
                    out,
                    schema,
                    kind.schema_name(),
                    ENCODING,
                    file_descriptor_set(),
                );
            }
            mcap_out::record(out, op::CHANNEL, &channel_record(channel, schema, topic));
        });
        self.slots.push(Slot {
            topic: topic.to_owned(),
            kind,
            channel,
            schema,
            sequence: 0,
            droppable: topic != topic::GAPS && self.drop_when_behind.iter().any(|t| t == topic),
            stats: TopicStats::default(),
            gap: None,
        });
        Ok(self.slots.len() - 1)
    }

    fn spawn(&self, job: Job) {
        if let Some(t) = &self.threads {
            t.spawner.spawn(job);
        }
    }

    fn waited(&mut self, waited: Duration) {
        if !WARNED_WAIT.swap(true, Ordering::Relaxed) {
            eprintln!(
                "recorder: the recording (compression and disk) is slower than the simulation; \
                 the simulation waits for it"
            );
        }
        self.queue_full += 1;
        self.blocked += waited;
    }

    fn drop_frame(&mut self, slot: usize, step: Option<u64>, time: f64, size: u64) {
        let s = &mut self.slots[slot];
        if !WARNED_DROP.swap(true, Ordering::Relaxed) {
            eprintln!(
                "recorder: the recording is slower than the simulation; dropping frames of {} \
                 (the gaps are recorded on {})",
                s.topic,
                topic::GAPS
            );
        }
        s.stats.dropped += 1;
        let step = step.unwrap_or(0);
        let gap = s.gap.get_or_insert_with(|| proto::Gap {
            topic: s.topic.clone(),
            first_step: step,
            first_time: time,
            ..proto::Gap::default()
        });
        gap.frames += 1;
        gap.bytes += size;
        gap.last_step = step;
        gap.last_time = time;
    }

    /// Logs a closed gap at `log_time` (never dropped, never waited for: it is tiny).
    fn log_gap(&mut self, gap: proto::Gap, log_time: u64) -> Result<(), RecordError> {
        let slot = self.slot(topic::GAPS, FrameKind::Gap)?;
        let frame = Frame::Gap(gap);
        let size = frame.encoded_len() as u64;
        let s = &mut self.slots[slot];
        let queued = Queued {
            channel: s.channel,
            sequence: s.sequence,
            log_time,
            frame,
            size,
        };
        s.sequence = s.sequence.wrapping_add(1);
        match self.shared.offer(queued, u64::MAX, false, self.chunk_size) {
            Offer::Closed => return Err(self.stop()),
            Offer::Full => unreachable!("nothing is over an unlimited budget"),
            Offer::Taken(_, job) => {
                if let Some(job) = job {
                    self.spawn(job);
                }
            }
        }
        let s = &mut self.slots[slot];
        s.stats.messages += 1;
        s.stats.message_bytes += size;
        self.gaps += 1;
        Ok(())
    }

    /// Logs every open gap, at the last time logged.
    fn close_gaps(&mut self) -> Result<(), RecordError> {
        let Some((log_time, _)) = self.last_time else {
            return Ok(());
        };
        for slot in 0..self.slots.len() {
            if let Some(gap) = self.slots[slot].gap.take() {
                self.log_gap(gap, log_time)?;
            }
        }
        Ok(())
    }

    /// Ends the chunk in progress and hands it to the pool: everything logged so far reaches the
    /// file as soon as the chunks before it have. Open gaps are logged first. Call it at every
    /// stage end.
    pub fn end_chunk(&mut self) -> Result<(), RecordError> {
        self.close_gaps()?;
        if self.shared.is_closed() {
            return Err(self.stop());
        }
        if let Some(job) = self.shared.end_chunk() {
            self.spawn(job);
        }
        Ok(())
    }

    /// Writes the last chunk, the summary and the index, syncs the file to disk and reports.
    pub fn finish(mut self) -> Result<RecordingStats, RecordError> {
        self.close_gaps()?;
        let written = self.join()?;
        let file_bytes = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        let topics: BTreeMap<String, TopicStats> = self
            .slots
            .iter()
            .map(|s| (s.topic.clone(), s.stats))
            .collect();
        debug_assert!(
            topics.iter().all(|(t, s)| written
                .topics
                .get(t)
                .is_some_and(|w| w.messages == s.messages)),
            "the writer wrote what was queued"
        );
        Ok(RecordingStats {
            path: self.path.clone(),
            messages: topics.values().map(|t| t.messages).sum(),
            message_bytes: topics.values().map(|t| t.message_bytes).sum(),
            dropped: topics.values().map(|t| t.dropped).sum(),
            topics,
            file_bytes,
            chunks: written.chunks,
            queue_full: self.queue_full,
            blocked: self.blocked,
            gaps: self.gaps,
            buffer_bytes: self.shared.capacity(),
            peak_buffered: self.shared.peak(),
            sync: written.sync,
            direct_io: written.direct_io,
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

    /// Hands over the last chunk, stops the flusher, tells the writer what the summary lists
    /// and waits for it: its report or its error.
    fn join(&mut self) -> Result<Written, RecordError> {
        let Some(threads) = self.threads.take() else {
            return Err(RecordError::WriterStopped {
                path: self.path.clone(),
            });
        };
        let (job, chunks) = self.shared.finish();
        if let Some(job) = job {
            threads.spawner.spawn(job);
        }
        let flusher = threads.flusher.map(|h| h.join());
        threads.spawner.end(End {
            chunks,
            schemas: self
                .schemas
                .iter()
                .map(|&(kind, id)| (id, kind.schema_name().to_owned(), ENCODING.to_owned()))
                .collect(),
            channels: self
                .slots
                .iter()
                .map(|s| channel_record(s.channel, s.schema, &s.topic))
                .collect(),
            topics: self
                .slots
                .iter()
                .map(|s| (s.topic.clone(), s.stats))
                .collect(),
        });
        let written = threads.writer.join().unwrap_or_else(|_| {
            Err(RecordError::WriterPanicked {
                path: self.path.clone(),
            })
        });
        match flusher {
            Some(Err(_)) if written.is_ok() => Err(RecordError::WriterPanicked {
                path: self.path.clone(),
            }),
            _ => written,
        }
    }

    /// The writer has stopped: its error, once; afterwards `WriterStopped`.
    fn stop(&mut self) -> RecordError {
        match self.join() {
            Err(err) => err,
            Ok(_) => RecordError::WriterStopped {
                path: self.path.clone(),
            },
        }
    }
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

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.threads.is_none() {
            return;
        }
        if let Err(err) = self.close_gaps().and_then(|()| self.join().map(|_| ())) {
            // The last chance to tell: nobody called finish to receive it.
            eprintln!("recorder: {err}");
        }
    }
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("topics", &self.slots)
            .field("last_time", &self.last_time.map(|(_, t)| t))
            .finish_non_exhaustive()
    }
}
