//! The one error type of `record`: every message names the file, and for damaged data the byte
//! offset.

use std::fmt;
use std::io;
use std::path::PathBuf;

/// A recording cut short (a crash, `kill -9`, a full disk): everything before `valid_bytes` was
/// read; the rest could not be, as it ends in the middle of a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Truncation {
    /// End of the last complete record: everything before it was read.
    pub valid_bytes: u64,
    /// Size of the file.
    pub total_bytes: u64,
    /// `total_bytes - valid_bytes`: the incomplete record at the end (usually the chunk being
    /// written when the run stopped).
    pub lost_bytes: u64,
}

impl Truncation {
    pub(crate) fn at(valid_bytes: u64, total_bytes: u64) -> Self {
        Self {
            valid_bytes,
            total_bytes,
            lost_bytes: total_bytes.saturating_sub(valid_bytes),
        }
    }
}

impl fmt::Display for Truncation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.lost_bytes == 0 {
            return write!(
                f,
                "unfinished: it has no footer or index (the recorder never finished: a crash or \
                 a kill); its {} bytes end with a complete record, so every record on disk was \
                 read, but whatever the recorder had not yet written when it stopped is missing",
                self.total_bytes
            );
        }
        write!(
            f,
            "truncated: the first {} of {} bytes are complete records; the last {} bytes \
             (an unfinished record, usually the chunk in progress when the run stopped) are lost",
            self.valid_bytes, self.total_bytes, self.lost_bytes
        )
    }
}

/// Damaged bytes: a record whose contents fail their check.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Corruption {
    /// Byte offset in the file of the damaged record (for a chunk: of the chunk record).
    pub offset: u64,
    /// Length in bytes of that record, when known: the damage is in `offset .. offset + length`.
    pub length: Option<u64>,
    /// What failed.
    pub what: String,
}

impl fmt::Display for Corruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.length {
            Some(len) => write!(
                f,
                "byte offset {} (record of {len} bytes, up to offset {}): {}",
                self.offset,
                self.offset.saturating_add(len),
                self.what
            ),
            None => write!(f, "byte offset {}: {}", self.offset, self.what),
        }
    }
}

/// Errors of writing and reading recordings. The message of each is complete on its own (it
/// includes the OS or decoder message), so none has a separate `source`.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create the recording {}: {error}", path.display())]
    Create { path: PathBuf, error: io::Error },

    #[error(
        "cannot write to the recording {}: {error} (everything up to the last complete chunk \
         stays readable)",
        path.display()
    )]
    Write { path: PathBuf, error: io::Error },

    #[error("the recorder of {} stopped after an earlier error", path.display())]
    WriterStopped { path: PathBuf },

    #[error("the recorder thread of {} panicked", path.display())]
    WriterPanicked { path: PathBuf },

    #[error(
        "cannot record {topic} at t = {time} in {}: a log time must be finite, ≥ 0 and below \
         1.8e10 t0",
        path.display()
    )]
    InvalidTime {
        path: PathBuf,
        topic: String,
        time: f64,
    },

    #[error(
        "cannot record {topic} at t = {time} in {}: messages are logged in time order and the \
         last one was at t = {previous}",
        path.display()
    )]
    TimeOrder {
        path: PathBuf,
        topic: String,
        time: f64,
        previous: f64,
    },

    #[error("cannot record a {got} on {topic} in {}: that topic carries {expected}", path.display())]
    TopicType {
        path: PathBuf,
        topic: String,
        expected: &'static str,
        got: &'static str,
    },

    #[error(
        "cannot create the recording {}: extra metadata key `{key}` is reserved for polypack's \
         own entries; rename it",
        path.display()
    )]
    ReservedMetadataKey { path: PathBuf, key: String },

    #[error("cannot open {}: {error}", path.display())]
    Open { path: PathBuf, error: io::Error },

    #[error("cannot read {} at byte offset {offset}: {error}", path.display())]
    Read {
        path: PathBuf,
        offset: u64,
        error: io::Error,
    },

    #[error("{} is empty (0 bytes): not a recording, or the run stopped before its recorder started", path.display())]
    Empty { path: PathBuf },

    #[error(
        "{} is not an MCAP recording: it starts with {found} instead of the MCAP magic bytes \
         89 4D 43 41 50 30 0D 0A",
        path.display()
    )]
    NotMcap { path: PathBuf, found: String },

    #[error(
        "{} is cut off after {len} bytes, inside the MCAP magic: nothing in it can be read",
        path.display()
    )]
    TooShort { path: PathBuf, len: u64 },

    #[error("{} is corrupt at {corruption}", path.display())]
    Corrupt {
        path: PathBuf,
        corruption: Corruption,
    },

    #[error(
        "cannot decode the {schema} message on {topic} at log_time {log_time} (chunk at byte \
         offset {offset}) in {}: {error}",
        path.display()
    )]
    Decode {
        path: PathBuf,
        topic: String,
        schema: String,
        log_time: u64,
        offset: u64,
        error: prost::DecodeError,
    },

    #[error("{topic} in {} carries `{schema}`, not `{requested}`", path.display())]
    WrongType {
        path: PathBuf,
        topic: String,
        schema: String,
        requested: String,
    },
}

impl RecordError {
    /// The byte offset of the damage, for [`RecordError::Corrupt`] and [`RecordError::Read`].
    pub fn offset(&self) -> Option<u64> {
        match self {
            RecordError::Corrupt { corruption, .. } => Some(corruption.offset),
            RecordError::Read { offset, .. } | RecordError::Decode { offset, .. } => Some(*offset),
            _ => None,
        }
    }
}
