//! Recordings in the Rerun viewer (docs/design.md §6): `polypack view REC.mcap`.
//!
//! Rerun opens an MCAP file itself but cannot draw polypack's protobuf messages, so this module
//! converts them, streaming, into Rerun's 2D archetypes:
//!
//! | entity | archetype | from |
//! |---|---|---|
//! | `world/polygons` | LineStrips2D, one closed loop per particle, coloured by [`ColorBy`] | /sample shapes at /particles poses |
//! | `world/force_chains` | LineStrips2D, one segment per contact between the centroids, radius ∝ f_n | /contacts (+ latest /particles) |
//! | `world/contacts/points`, `world/contacts/sliding` | Points2D: every contact point; the sliding ones larger | /contacts |
//! | `world/membrane/a`, `world/membrane/b` | LineStrips2D, A and B segments in two colours | /membrane |
//! | `world/membrane/loads` | Arrows2D, −Σ·N_out at A midpoints, halves at B ends | /membrane |
//! | `plots/stress`, `plots/strain`, `plots/energy`, `plots/coordination`, `plots/damage` | Scalars + SeriesLines | /state |
//! | `events` | TextLog | /events |
//!
//! Every item is logged on two timelines: `step` (the engine's step count) and `sim_time`
//! (simulated time: the viewer's "seconds" are units of t0, exact to the recording's nanosecond of
//! t0). The default blueprint puts the sample plane and the plots side by side.
//!
//! Choices where the issue was silent, each written where it is made:
//! - One Rerun row per recorded message: `world/polygons` has as many rows as /particles
//!   (after `--every` and `--from/--to`), the plots as /state, `events` as /events.
//! - Polygons are coloured after all messages of their time point are read, so a `pressure` or
//!   `coordination` colouring uses the contacts of the same step when they were recorded, else
//!   the latest before.
//! - Force-chain radius: [`CHAIN_MEAN_RADIUS`] · f_n / ⟨f_n⟩ of the frame, capped at
//!   [`CHAIN_MAX_RADIUS`] (lattice cells).
//! - Load arrows: [`LOAD_ARROW_FRACTION`] of their segment at the scene's largest target stress.
//! - Damage d = (N0 − N)/N0 (the paper's Eq. 16) with N0 the tiling's coordination (edges
//!   shared in the initial poses), the same d as `polypack analyze`
//!   ([`crate::analysis::fabric::tiling_coordination`]).
//! - `--every N` keeps every N-th message of /particles, /contacts and /membrane; /state and
//!   /events are small and kept whole.
//!
//! The conversion itself ([`convert`], [`Converter`]) is plain Rust and builds without Rerun; the
//! sink that writes `.rrd` files or feeds a spawned viewer is behind the `viewer` feature.

pub mod colour;
mod convert;
mod item;
#[cfg(feature = "viewer")]
mod rerun_sink;

use std::path::PathBuf;

pub use convert::{
    CHAIN_MAX_RADIUS, CHAIN_MEAN_RADIUS, ColorBy, ConvertError, Converter, LOAD_ARROW_FRACTION,
    bound,
};
pub use item::{Arrows, Item, Level, Plot, Points, Radii, Stamp, Strips, entity, palette};
#[cfg(feature = "viewer")]
pub use rerun_sink::{RerunSink, Target, blueprint, viewer_on_path};

use crate::record::proto::Sample;
use crate::record::{Frame, RecordError, Recording, Truncation, topic};
use crate::scene::Scene;

/// What the viewer is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub color_by: ColorBy,
    /// Keep every N-th message of /particles, /contacts and /membrane (N ≥ 1).
    pub every: u64,
    /// Simulated-time range in t0, both ends included.
    pub from: Option<f64>,
    pub to: Option<f64>,
}

impl Options {
    /// Refuses options that select nothing.
    pub fn validate(&self) -> Result<(), VizError> {
        if self.every == 0 {
            return Err(VizError::Options("--every must be at least 1".into()));
        }
        if let (Some(a), Some(b)) = (self.from, self.to)
            && a > b
        {
            return Err(VizError::Options(format!(
                "--from {a} is after --to {b}: the time range is empty"
            )));
        }
        Ok(())
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            color_by: ColorBy::default(),
            every: 1,
            from: None,
            to: None,
        }
    }
}

/// Where converted items go: a Rerun stream, or a test's list.
pub trait Sink {
    fn emit(&mut self, stamp: Stamp, item: Item);
}

impl<F: FnMut(Stamp, Item)> Sink for F {
    fn emit(&mut self, stamp: Stamp, item: Item) {
        self(stamp, item)
    }
}

/// The topics the viewer reads, in the order of [`Summary::messages`].
pub const TOPICS: [&str; 5] = [
    topic::PARTICLES,
    topic::CONTACTS,
    topic::MEMBRANE,
    topic::STATE,
    topic::EVENTS,
];

/// Which of [`TOPICS`] `--every` thins out.
const DECIMATED: [bool; 5] = [true, true, true, false, false];

/// How far a conversion got.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// Messages converted, per topic of [`TOPICS`].
    pub messages: [u64; 5],
    /// Messages in the time range left out by `--every`, per topic.
    pub decimated: [u64; 5],
    /// Distinct recorded time points converted (for the speed: recorded steps per second).
    pub steps: u64,
    pub first: Option<Stamp>,
    pub last: Option<Stamp>,
    /// Bytes of the recording file.
    pub file_bytes: u64,
    /// Set when the file was cut short: everything before `valid_bytes` was converted.
    pub truncation: Option<Truncation>,
    /// Damaged data skipped (the messages around it were converted).
    pub corrupt: Vec<String>,
    /// Polygons were drawn from the static sample (the recording has no /particles).
    pub sample_only: bool,
}

impl Summary {
    /// Converted messages of `topic` (one of [`TOPICS`]).
    pub fn count(&self, topic: &str) -> u64 {
        TOPICS
            .iter()
            .position(|t| *t == topic)
            .map_or(0, |k| self.messages[k])
    }
}

/// Progress of a conversion, for a progress bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Messages of [`TOPICS`] read so far (kept or decimated).
    pub messages: u64,
    /// All messages of [`TOPICS`] in the recording, when its summary or scan says.
    pub total: Option<u64>,
    pub log_time: u64,
}

/// Errors of a conversion.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(
        "{} has no /sample message (the polygon shapes), so there is nothing to draw{}",
        path.display(),
        if *truncated { ": the file ends before its first complete chunk" } else { "" }
    )]
    NoSample { path: PathBuf, truncated: bool },
    #[error("cannot draw {}: {error}", path.display())]
    Convert { path: PathBuf, error: ConvertError },
    #[error("{0}")]
    Options(String),
    #[error("{0}")]
    Viewer(String),
}

/// Converts `recording` into `sink`, streaming: one chunk of the recording and one frame of
/// each topic in memory, whatever the length. `progress` is called every few messages.
pub fn convert(
    recording: &Recording,
    options: &Options,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(Progress),
) -> Result<Summary, VizError> {
    options.validate()?;
    let path = recording.path().to_owned();
    let sample = first_sample(recording)?;
    let mut converter = Converter::new(&sample, options.color_by, load_reference(recording))
        .map_err(|error| VizError::Convert {
            path: path.clone(),
            error,
        })?;

    let mut summary = Summary {
        file_bytes: recording.file_bytes(),
        truncation: recording.truncation().copied(),
        ..Summary::default()
    };
    let mut emit = |stamp: Stamp, item: Item| sink.emit(stamp, item);
    if recording.channel(topic::PARTICLES).is_none() {
        converter.initial_polygons(&mut emit);
        summary.sample_only = true;
    }

    let total = TOPICS
        .iter()
        .map(|t| recording.channel(t).map(|c| c.message_count))
        .try_fold(0u64, |sum, count| match count {
            None => Some(sum),
            Some(c) => c.map(|c| sum + c),
        });
    let from = options.from.unwrap_or(0.0);
    let to = options.to.map_or(u64::MAX, bound);
    let mut seen = [0u64; 5];
    let mut read = 0u64;
    let mut last_time = None;
    for item in recording.frames_from(&TOPICS, from) {
        let at = match item {
            Ok(at) => at,
            Err(err) => {
                summary.corrupt.push(err.to_string());
                continue;
            }
        };
        if at.log_time > to {
            break;
        }
        read += 1;
        if read % 64 == 0 {
            progress(Progress {
                messages: read,
                total,
                log_time: at.log_time,
            });
        }
        let k = at.topic;
        seen[k] += 1;
        if DECIMATED[k] && (seen[k] - 1) % options.every != 0 {
            summary.decimated[k] += 1;
            continue;
        }
        converter
            .push(at.log_time, &at.frame, &mut emit)
            .map_err(|error| VizError::Convert {
                path: path.clone(),
                error,
            })?;
        summary.messages[k] += 1;
        let stamp = Stamp {
            step: frame_step(&at.frame),
            log_time: at.log_time,
        };
        if last_time != Some(at.log_time) {
            summary.steps += 1;
            last_time = Some(at.log_time);
        }
        summary.first.get_or_insert(stamp);
        summary.last = Some(stamp);
    }
    converter.finish(&mut emit);
    progress(Progress {
        messages: read,
        total,
        log_time: summary.last.map_or(0, |s| s.log_time),
    });
    Ok(summary)
}

/// The static sample: the first /sample message, wherever the time range starts.
fn first_sample(recording: &Recording) -> Result<Sample, VizError> {
    match recording.messages::<Sample>(topic::SAMPLE).next() {
        Some(Ok((_, sample))) => Ok(sample),
        Some(Err(err)) => Err(err.into()),
        None => Err(VizError::NoSample {
            path: recording.path().to_owned(),
            truncated: recording.truncation().is_some(),
        }),
    }
}

/// The largest target stress (over k_n) of the recorded scene, from its resolved configuration.
fn load_reference(recording: &Recording) -> Option<f64> {
    let text = recording.run_metadata()?.get("resolved_config")?;
    let scene = Scene::from_toml_str(text, "<recording>").ok()?;
    scene
        .stage_targets()
        .into_iter()
        .map(|(s1, s3)| s1.max(s3))
        .reduce(f64::max)
        .filter(|s| *s > 0.0)
}

fn frame_step(frame: &Frame) -> u64 {
    match frame {
        Frame::Particles(m) => m.step,
        Frame::Contacts(m) => m.step,
        Frame::Membrane(m) => m.step,
        Frame::State(m) => m.step,
        Frame::Event(m) => m.step,
        _ => 0,
    }
}
