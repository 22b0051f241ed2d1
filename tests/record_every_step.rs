//! A run recorded at every step is complete: each periodic topic has one message per step plus
//! one per stage end, and every message read back is bit for bit the frame the engine's state
//! gave live (its protobuf bytes, so every f64 compared by its bits).

use polypack::protocol::capture::{
    contacts_frame, membrane_frame, particles_frame, state_frame, state_frame_at_end,
};
use polypack::protocol::execute::{Options, execute};
use polypack::protocol::{Observer, Run, StageReport};
use polypack::record::{Frame, Recording, topic};
use polypack::scene::Scene;
use prost::Message;

const SCENE: &str = r#"
[sample]
nx = 4
ny = 4
seed = 7

[numerics.relaxation]
max_time = 0.05

[[stages]]
name = "compress"
kind = "isotropic"
pressure = 0.5
ramp_time = 0.02

[[stages]]
name = "shear"
kind = "axial"
sigma1 = 1.0
ramp_time = 0.02

[recording]
particles = "every step"
contacts = "every step"
membrane = "every step"
state = "every step"
chunk_kib = 64
buffer_mib = 1
"#;

/// The frames of the periodic topics as the engine's state gives them, in the recorder's order.
#[derive(Default)]
struct Live {
    frames: Vec<(&'static str, Vec<u8>)>,
    steps: u64,
    stage_ends: u64,
}

impl Live {
    fn take(&mut self, run: &Run<'_>) {
        let bytes = |f: Frame| {
            let mut b = Vec::new();
            f.encode(&mut b);
            b
        };
        self.frames.push((
            topic::PARTICLES,
            bytes(Frame::Particles(particles_frame(run))),
        ));
        self.frames
            .push((topic::CONTACTS, bytes(Frame::Contacts(contacts_frame(run)))));
        if let Some(m) = membrane_frame(run) {
            self.frames
                .push((topic::MEMBRANE, bytes(Frame::Membrane(m))));
        }
    }
}

impl Observer for Live {
    fn step(&mut self, run: &Run<'_>) {
        self.steps += 1;
        self.take(run);
        let m = run.measure();
        self.frames
            .push((topic::STATE, state_frame(run, &m, false).encode_to_vec()));
    }

    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        self.stage_ends += 1;
        self.take(run);
        let relaxed = r.outcome == polypack::protocol::StageOutcome::Relaxed;
        self.frames.push((
            topic::STATE,
            state_frame_at_end(run, r, relaxed).encode_to_vec(),
        ));
    }
}

#[test]
fn an_every_step_recording_is_complete_and_replays_bitwise() {
    let scene = Scene::from_toml_str(SCENE, "every_step.toml").expect("a valid scene");
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    let mut live = Live::default();
    let done = execute(
        &scene,
        Options {
            recording: Some(path.clone()),
            observer: Some(&mut live),
            ..Options::default()
        },
    )
    .expect("the run");
    let summary = done.summary.expect("a stage run");
    let (_, stats) = done.recording.expect("a recording");
    // Every step of every stage (the run's first step, at zero stress before the stages,
    // builds the first membrane and is not a stage's).
    let steps: u64 = summary.stages.iter().map(|r| r.steps).sum();
    assert_eq!(steps + 1, summary.steps);
    assert_eq!(live.steps, steps, "the observer saw every step");
    assert_eq!(live.stage_ends, scene.stages.len() as u64);
    assert!(
        stats.chunks > 10,
        "small chunks, so that many are built side by side: {} chunks",
        stats.chunks
    );

    // Message counts: steps × topics, plus the stage ends.
    let rec = Recording::open(&path).expect("open");
    let per_topic = steps + live.stage_ends;
    for t in [topic::PARTICLES, topic::CONTACTS, topic::STATE] {
        let channel = rec.channel(t).expect("the topic was recorded");
        assert_eq!(channel.message_count, Some(per_topic), "{t}");
    }
    // The membrane exists from the first rebuild, in the first step.
    let membrane = rec
        .channel(topic::MEMBRANE)
        .and_then(|c| c.message_count)
        .expect("membrane frames");
    assert_eq!(
        membrane,
        live.frames
            .iter()
            .filter(|(t, _)| *t == topic::MEMBRANE)
            .count() as u64
    );
    assert!(membrane + 1 >= per_topic, "{membrane} of {per_topic}");

    // Replay equals live, bit for bit, in order.
    let topics = [
        topic::PARTICLES,
        topic::CONTACTS,
        topic::MEMBRANE,
        topic::STATE,
    ];
    let replayed: Vec<(&str, Vec<u8>)> = rec
        .frames(&topics)
        .map(|f| {
            let f = f.expect("a readable frame");
            let mut b = Vec::new();
            f.frame.encode(&mut b);
            (topics[f.topic], b)
        })
        .collect();
    assert_eq!(replayed.len(), live.frames.len());
    for (k, (got, want)) in replayed.iter().zip(&live.frames).enumerate() {
        assert!(
            got == want,
            "message {k} ({} live, {} replayed) differs",
            want.0,
            got.0
        );
    }
    assert_eq!(stats.dropped, 0);
    assert_eq!(rec.gaps().expect("gaps").len(), 0);
}
