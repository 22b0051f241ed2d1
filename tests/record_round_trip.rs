//! A recording reads back exactly what was logged: every message type with realistic contents,
//! several stages ended with `end_chunk`, metadata and the scene attachment.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use polypack::record::proto::{self, EventKind};
use polypack::record::synthetic::{Logged, Synthetic, write_run};
use polypack::record::{
    Frame, FrameKind, METADATA_NAME, RecordError, Recorder, Recording, RecordingInfo,
    SCHEMA_VERSION, WriterOptions, log_time, topic,
};

const SCENE: &str = "[sample]\nnx = 6\nny = 5\nseed = 7\n\n[[stages]]\nkind = \"compress\"\n";

fn info() -> RecordingInfo {
    RecordingInfo {
        scene_name: "biaxial.toml".to_owned(),
        scene_toml: SCENE.to_owned(),
        resolved_config: "nx = 6\nny = 5\nlambda = 0.0008\n".to_owned(),
        seed: 7,
        extra: BTreeMap::from([("host".to_owned(), "test".to_owned())]),
    }
}

fn record(path: &Path, stages: u32, frames: u32, options: WriterOptions) -> Logged {
    let mut recorder = Recorder::create(path, &info(), options).expect("create");
    let logged = write_run(&mut recorder, &mut Synthetic::new(6, 5, 11), stages, frames)
        .expect("log the run");
    let stats = recorder.finish().expect("finish");
    assert_eq!(stats.messages, logged.len() as u64);
    assert!(
        stats.chunks >= stages,
        "one chunk per stage at least: {stats:?}"
    );
    assert_eq!(
        stats.file_bytes,
        std::fs::metadata(path).expect("the file").len()
    );
    logged
}

/// The logged frames of one topic, as the reader returns them.
fn of<M>(logged: &Logged, topic: &str, pick: impl Fn(&Frame) -> Option<M>) -> Vec<(u64, M)> {
    logged
        .iter()
        .filter(|(t, _, _)| *t == topic)
        .map(|(_, time, f)| (log_time(*time).expect("valid time"), pick(f).expect("type")))
        .collect()
}

fn read<M: polypack::record::RecordMessage>(rec: &Recording, topic: &str) -> Vec<(u64, M)> {
    rec.messages::<M>(topic)
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("reading {topic}: {e}"))
}

#[test]
fn every_message_type_reads_back_identical() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    let logged = record(&path, 4, 3, WriterOptions::default());

    let rec = Recording::open(&path).expect("open");
    assert!(rec.is_complete() && rec.has_summary());
    assert_eq!(rec.truncation(), None);

    macro_rules! same {
        ($topic:expr, $ty:ty, $variant:ident) => {{
            let want = of(&logged, $topic, |f| match f {
                Frame::$variant(m) => Some(m.clone()),
                _ => None,
            });
            let got: Vec<(u64, $ty)> = read(&rec, $topic);
            assert!(!want.is_empty(), "{} logged nothing", $topic);
            assert_eq!(got.len(), want.len(), "{}", $topic);
            assert!(got == want, "{} differs", $topic);
        }};
    }
    same!(topic::SAMPLE, proto::Sample, Sample);
    same!(topic::PARTICLES, proto::Particles, Particles);
    same!(topic::CONTACTS, proto::Contacts, Contacts);
    same!(topic::MEMBRANE, proto::Membrane, Membrane);
    same!(topic::STATE, proto::SampleState, State);
    same!(topic::EVENTS, proto::Event, Event);
    let want = of(&logged, topic::CHECKPOINT, |f| match f {
        Frame::Checkpoint(m) => Some((**m).clone()),
        _ => None,
    });
    assert_eq!(read::<proto::Checkpoint>(&rec, topic::CHECKPOINT), want);
    let want = of(&logged, topic::PROBE, |f| match f {
        Frame::Probe(m) => Some((**m).clone()),
        _ => None,
    });
    assert!(!want.is_empty());
    assert_eq!(read::<proto::ProbeState>(&rec, topic::PROBE), want);
    let want = of(&logged, topic::FAILURE, |f| match f {
        Frame::Trial(m) => Some((**m).clone()),
        _ => None,
    });
    assert!(!want.is_empty());
    assert_eq!(read::<proto::FailureTrial>(&rec, topic::FAILURE), want);

    // All topics in one pass come back in the order they were logged.
    let topics: Vec<&str> = topic::ALL.iter().map(|(t, _)| *t).collect();
    let frames: Vec<_> = rec
        .frames(&topics)
        .collect::<Result<_, _>>()
        .expect("frames");
    assert_eq!(frames.len(), logged.len());
    for (got, (topic, time, frame)) in frames.iter().zip(&logged) {
        assert_eq!(topics[got.topic], *topic);
        assert_eq!(got.log_time, log_time(*time).expect("valid"));
        assert!(got.frame == *frame, "{topic} at {time}");
    }

    // Channels: one per topic, protobuf profile.
    assert_eq!(rec.channels().len(), topic::ALL.len());
    for (topic, kind) in topic::ALL {
        let c = rec.channel(topic).expect("channel");
        assert_eq!(c.schema_name, kind.schema_name());
        assert_eq!(c.schema_encoding, "protobuf");
        assert_eq!(c.message_encoding, "protobuf");
        let count = logged.iter().filter(|(t, _, _)| *t == topic).count() as u64;
        assert_eq!(c.message_count, Some(count), "{topic}");
    }
    let stats = rec.statistics().expect("statistics");
    assert_eq!(stats.messages, logged.len() as u64);
    assert_eq!(stats.time_span, Some((0, log_time(4.0).expect("valid"))));
}

#[test]
fn metadata_and_scene_attachment_are_present() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    record(&path, 2, 2, WriterOptions::default());
    let rec = Recording::open(&path).expect("open");
    let meta = rec.run_metadata().expect("the polypack metadata record");
    assert_eq!(rec.metadata()[0].name, METADATA_NAME);
    assert_eq!(meta["program"], "polypack");
    assert_eq!(meta["program_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(meta["schema_version"], SCHEMA_VERSION);
    assert_eq!(meta["seed"], "7");
    assert_eq!(meta["resolved_config"], info().resolved_config);
    assert_eq!(meta["scene_name"], "biaxial.toml");
    assert!(meta["time_scale"].contains("round(t · 1e9)"));
    assert_eq!(meta["host"], "test");

    let [scene] = rec.attachments() else {
        panic!("one attachment: {:?}", rec.attachments());
    };
    assert_eq!(scene.name, "biaxial.toml");
    assert_eq!(scene.media_type, "application/toml");
    assert_eq!(scene.data, SCENE.as_bytes());

    // The same from a scan, as a reader of an unfinished file sees it.
    let scan = rec.scan().expect("scan");
    assert!(scan.damage.is_empty() && scan.truncation.is_none());
    assert_eq!(scan.topics.len(), topic::ALL.len());
    let on_disk: u64 = scan.topics.iter().map(|t| t.compressed_bytes).sum();
    assert!(on_disk <= scan.chunk_bytes && on_disk * 10 >= scan.chunk_bytes * 9);
}

#[test]
fn messages_from_a_time_skips_the_earlier_ones() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    let logged = record(&path, 5, 3, WriterOptions::default());
    let rec = Recording::open(&path).expect("open");
    let all: Vec<(u64, proto::SampleState)> = read(&rec, topic::STATE);
    let from = 2.5;
    let later: Vec<_> = rec
        .messages_from::<proto::SampleState>(topic::STATE, from)
        .collect::<Result<_, _>>()
        .expect("read");
    let cut = log_time(from).expect("valid");
    let want: Vec<_> = all.into_iter().filter(|(t, _)| *t >= cut).collect();
    assert!(!want.is_empty() && want.len() < logged.len());
    assert_eq!(later, want);
}

#[test]
fn a_wrong_type_or_an_absent_topic_is_told_apart() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    record(&path, 1, 1, WriterOptions::default());
    let rec = Recording::open(&path).expect("open");
    let mut wrong = rec.messages::<proto::Contacts>(topic::PARTICLES);
    match wrong.next() {
        Some(Err(RecordError::WrongType { schema, .. })) => {
            assert_eq!(schema, "polypack.v1.Particles")
        }
        other => panic!("expected a type error, got {other:?}"),
    }
    assert!(wrong.next().is_none());
    assert_eq!(
        rec.messages::<proto::Particles>("/probe/particles").count(),
        0
    );
}

#[test]
fn the_recorder_refuses_what_would_make_a_bad_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    let mut extra = info();
    extra.extra.insert("seed".to_owned(), "8".to_owned());
    let err = Recorder::create(&path, &extra, WriterOptions::default()).expect_err("reserved key");
    assert!(err.to_string().contains("`seed` is reserved"), "{err}");

    let mut rec = Recorder::create(&path, &info(), WriterOptions::default()).expect("create");
    let event = Synthetic::event(0, 1.0, EventKind::StageStart, 0, "compress", "");
    let err = rec
        .log(topic::PARTICLES, 1.0, event.clone())
        .expect_err("a standard topic has one type");
    assert!(matches!(err, RecordError::TopicType { .. }), "{err}");
    rec.log(topic::EVENTS, 1.0, event.clone()).expect("log");
    let err = rec
        .log(topic::EVENTS, 0.5, event.clone())
        .expect_err("time order");
    assert!(err.to_string().contains("time order"), "{err}");
    let err = rec
        .log(topic::EVENTS, f64::NAN, event.clone())
        .expect_err("NaN time");
    assert!(matches!(err, RecordError::InvalidTime { .. }), "{err}");
    // A topic outside the standard set takes the type of its first message, then only that.
    rec.log("/probe/3/events", 1.0, event.clone())
        .expect("custom topic");
    let state = Synthetic::new(2, 2, 1).state(0, 1.0, 0, "x");
    assert!(rec.log("/probe/3/events", 1.0, state).is_err());
    rec.finish().expect("finish");

    let back = Recording::open(&path).expect("open");
    assert_eq!(back.messages::<proto::Event>("/probe/3/events").count(), 1);
    assert_eq!(
        back.channel("/probe/3/events")
            .map(|c| c.schema_name.as_str()),
        Some(FrameKind::Event.schema_name())
    );
}

#[test]
fn dropping_the_recorder_still_finishes_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("dropped.mcap");
    let logged = {
        let mut recorder =
            Recorder::create(&path, &info(), WriterOptions::default()).expect("create");
        write_run(&mut recorder, &mut Synthetic::new(4, 4, 3), 2, 2).expect("log")
        // dropped here, no finish
    };
    let rec = Recording::open(&path).expect("open");
    assert!(rec.is_complete());
    let topics: Vec<&str> = topic::ALL.iter().map(|(t, _)| *t).collect();
    assert_eq!(rec.frames(&topics).count(), logged.len());
}

#[test]
fn the_flush_interval_ends_chunks_on_wall_time() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("live.mcap");
    let options = WriterOptions {
        flush_interval: Some(Duration::from_millis(50)),
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &info(), options).expect("create");
    let mut synthetic = Synthetic::new(4, 4, 5);
    for k in 0..3u64 {
        let t = k as f64 * 0.1;
        recorder
            .log(topic::PARTICLES, t, synthetic.particles(k, t))
            .expect("log");
    }
    // No end_chunk: only the timer can have written the chunk.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    let copy = dir.path().join("copy.mcap");
    loop {
        std::thread::sleep(Duration::from_millis(60));
        std::fs::copy(&path, &copy).expect("copy the live file");
        let live = Recording::open(&copy).expect("open the live copy");
        assert!(live.truncation().is_some(), "a live file is unfinished");
        let n = live.messages::<proto::Particles>(topic::PARTICLES).count();
        if n == 3 {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the chunk never came out"
        );
    }
    recorder.finish().expect("finish");
}
