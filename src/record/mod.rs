//! Recordings: one MCAP file per run (docs/design.md §4).
//!
//! Every message is protobuf (the MCAP protobuf profile): each channel's schema is the
//! serialized `FileDescriptorSet` of `proto/` with its imports ([`file_descriptor_set`]), the
//! schema name is the fully qualified message name (`polypack.v1.Particles`), schema encoding and
//! message encoding are both `"protobuf"`. Message `log_time` is simulated time in nanoseconds of
//! t0 ([`log_time`], [`TIME_SCALE`]). The scene file is an attachment; the program version, schema
//! version, seed and resolved configuration are the metadata record [`METADATA_NAME`].
//!
//! - [`Recorder`] checks and queues each message on the engine's thread; chunks are built and
//!   compressed on a pool of threads and written in order ([`pipeline`]), with a bound on the
//!   memory they hold. Chunks end at every [`Recorder::end_chunk`] and at least every
//!   [`WriterOptions::flush_interval`], so a crash loses at most the chunks in progress.
//! - [`Recording`] replays a file as a stream, one chunk in memory at a time, in file order
//!   (= time order), and recovers every complete chunk of a truncated file.

mod chunk;
mod error;
mod frame;
mod mcap_out;
mod packed;
mod pipeline;
mod reader;
mod sink;
pub mod synthetic;
mod writer;

/// The message types generated from `proto/polypack/v1/recording.proto` by `build.rs`.
#[allow(clippy::all, missing_docs)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/polypack.v1.rs"));
}

pub use error::{Corruption, RecordError, Truncation};
pub use frame::{Frame, FrameKind, topic};
pub use reader::{
    AttachmentRecord, ChannelInfo, FrameAt, Frames, Messages, MetadataRecord, RecordMessage,
    Recording, Scan, Statistics, TopicScan,
};
pub use writer::{Compression, Recorder, RecordingInfo, RecordingStats, TopicStats, WriterOptions};

/// The protobuf package of every recorded message; stored in the metadata as `schema_version`.
pub const SCHEMA_VERSION: &str = "polypack.v1";

/// Name of the metadata record that describes the run.
pub const METADATA_NAME: &str = "polypack";

/// Schema and message encoding of every channel (MCAP protobuf profile).
pub const ENCODING: &str = "protobuf";

/// How `log_time` relates to simulated time; stored in the metadata as `time_scale`.
pub const TIME_SCALE: &str =
    "log_time = simulated time in units of t0, in nanoseconds of t0: log_time = round(t · 1e9)";

/// `log_time` units per t0.
pub const LOG_TIME_PER_T0: f64 = 1e9;

/// The serialized `FileDescriptorSet` of `proto/` (imports included, no source info): the schema
/// data of every channel.
pub fn file_descriptor_set() -> &'static [u8] {
    include_bytes!(concat!(env!("OUT_DIR"), "/polypack_descriptors.bin"))
}

/// `log_time` of simulated time `t` (in t0): `round(t · 1e9)`. `None` for a NaN, negative or
/// infinite time, or one past `u64::MAX` ns (≈ 1.8e10 t0).
pub fn log_time(t: f64) -> Option<u64> {
    let ns = (t * LOG_TIME_PER_T0).round();
    // 2^64 is exactly representable; anything at or past it does not fit.
    (0.0..18_446_744_073_709_551_616.0)
        .contains(&ns)
        .then_some(ns as u64)
}

/// Simulated time (in t0) of a `log_time`; exact to the nanosecond of t0 the recording keeps.
pub fn sim_time(log_time: u64) -> f64 {
    log_time as f64 / LOG_TIME_PER_T0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_time_rounds_to_nanoseconds_of_t0() {
        assert_eq!(log_time(0.0), Some(0));
        assert_eq!(log_time(1.5), Some(1_500_000_000));
        assert_eq!(log_time(8e-4 / 3.0), Some(266_667));
        assert_eq!(log_time(-1e-12), Some(0));
        assert_eq!(log_time(-1e-9), None);
        assert_eq!(log_time(f64::NAN), None);
        assert_eq!(log_time(f64::INFINITY), None);
        assert_eq!(log_time(2e10), None);
        assert_eq!(sim_time(1_500_000_000), 1.5);
    }

    #[test]
    fn the_descriptor_set_names_every_message() {
        use prost::Message;
        let fds = prost_types_free_decode(file_descriptor_set());
        for name in [
            "Sample",
            "Particles",
            "Contacts",
            "Membrane",
            "SampleState",
            "Event",
            "Checkpoint",
            "Gap",
        ] {
            assert!(
                fds.contains(&name.to_string()),
                "{name} missing from {fds:?}"
            );
        }

        /// Message names of the first file, decoded with a hand-written prost message so the
        /// crate needs no prost-types: FileDescriptorSet.file = 1, FileDescriptorProto.package = 2,
        /// .message_type = 4, DescriptorProto.name = 1.
        fn prost_types_free_decode(bytes: &[u8]) -> Vec<String> {
            #[derive(Clone, PartialEq, prost::Message)]
            struct Set {
                #[prost(message, repeated, tag = "1")]
                file: Vec<File>,
            }
            #[derive(Clone, PartialEq, prost::Message)]
            struct File {
                #[prost(string, tag = "2")]
                package: String,
                #[prost(message, repeated, tag = "4")]
                message_type: Vec<Descriptor>,
            }
            #[derive(Clone, PartialEq, prost::Message)]
            struct Descriptor {
                #[prost(string, tag = "1")]
                name: String,
            }
            let set = Set::decode(bytes).expect("a FileDescriptorSet");
            let file = set
                .file
                .iter()
                .find(|f| f.package == SCHEMA_VERSION)
                .expect("the polypack.v1 file");
            file.message_type.iter().map(|m| m.name.clone()).collect()
        }
    }
}
