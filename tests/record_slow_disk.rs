//! When the disk is slower than the engine (a writer slowed on purpose): the recorder never
//! holds more than its buffer, the lossless policy makes the engine wait and loses nothing, and
//! the drop policy drops frames only of the topics it names and records every run of them as a
//! gap, which the reader, `polypack info` and the analysis report.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use polypack::record::synthetic::Synthetic;
use polypack::record::{
    Frame, Recorder, Recording, RecordingInfo, RecordingStats, WriterOptions, proto, topic,
};

const STEPS: u64 = 400;
const DROPPABLE: [&str; 2] = [topic::PARTICLES, topic::CONTACTS];

fn options(drop: &[&str]) -> WriterOptions {
    WriterOptions {
        buffer_bytes: 1 << 20,
        chunk_size: 128 << 10,
        // 10 × 10 frames are ~40 kB a step: the writer manages about 3 steps per pause.
        throttle: Some(Duration::from_millis(4)),
        flush_interval: None,
        drop_when_behind: drop.iter().map(|t| (*t).to_owned()).collect(),
        ..WriterOptions::default()
    }
}

/// A synthetic 10 × 10 run of `STEPS` steps with every periodic topic every step and a stage
/// end (events, checkpoint, `end_chunk`) every 100 steps. Returns what was logged: topic, step,
/// frame.
fn write(path: &Path, options: WriterOptions) -> (Vec<(&'static str, u64, Frame)>, RecordingStats) {
    let info = RecordingInfo {
        scene_name: "slow.toml".to_owned(),
        scene_toml: "[sample]\nnx = 10\n".to_owned(),
        ..RecordingInfo::default()
    };
    let mut recorder = Recorder::create(path, &info, options).expect("create");
    let mut s = Synthetic::new(10, 10, 4);
    let mut logged = Vec::new();
    let mut log = |r: &mut Recorder, topic: &'static str, step: u64, t: f64, frame: Frame| {
        logged.push((topic, step, frame.clone()));
        r.log(topic, t, frame).expect("log");
    };
    log(&mut recorder, topic::SAMPLE, 0, 0.0, s.sample(1).into());
    for step in 1..=STEPS {
        let t = step as f64 * 1e-4;
        log(
            &mut recorder,
            topic::PARTICLES,
            step,
            t,
            s.particles(step, t).into(),
        );
        log(
            &mut recorder,
            topic::CONTACTS,
            step,
            t,
            s.contacts(step, t).into(),
        );
        log(
            &mut recorder,
            topic::MEMBRANE,
            step,
            t,
            s.membrane(step, t).into(),
        );
        log(
            &mut recorder,
            topic::STATE,
            step,
            t,
            s.state(step, t, 0, "shear").into(),
        );
        if step % 100 == 0 {
            let event = Synthetic::event(step, t, proto::EventKind::Relaxed, 0, "shear", "");
            log(&mut recorder, topic::EVENTS, step, t, event.into());
            log(
                &mut recorder,
                topic::CHECKPOINT,
                step,
                t,
                s.checkpoint(step, t, 0).into(),
            );
            recorder.end_chunk().expect("end chunk");
        }
    }
    let stats = recorder.finish().expect("finish");
    (logged, stats)
}

fn steps_of(frames: &[(&str, u64, Frame)], topic: &str) -> BTreeSet<u64> {
    frames
        .iter()
        .filter(|(t, _, _)| *t == topic)
        .map(|(_, s, _)| *s)
        .collect()
}

#[test]
fn the_lossless_policy_waits_within_the_buffer_and_loses_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("wait.mcap");
    let options = options(&[]);
    let bound = options.buffer_bytes;
    let (logged, stats) = write(&path, options);

    assert!(
        stats.queue_full > 0,
        "the slowed writer never made the engine wait: {stats:?}"
    );
    assert!(
        stats.peak_buffered <= bound,
        "the recorder held {} bytes, more than its buffer of {bound}",
        stats.peak_buffered
    );
    assert!(
        stats.peak_buffered > bound / 2,
        "the buffer was never near full: {stats:?}"
    );
    assert_eq!(stats.dropped, 0);
    assert_eq!(stats.gaps, 0);

    let rec = Recording::open(&path).expect("open");
    let topics: Vec<&str> = topic::ALL.iter().map(|(t, _)| *t).collect();
    let read: Vec<(&str, Frame)> = rec
        .frames(&topics)
        .map(|f| {
            let f = f.expect("readable");
            (topics[f.topic], f.frame)
        })
        .collect();
    assert_eq!(read.len(), logged.len(), "every message is in the file");
    for ((t, frame), (want_t, _, want)) in read.iter().zip(&logged) {
        assert_eq!(t, want_t);
        assert!(frame == want, "a {t} message differs");
    }
    assert!(rec.gaps().expect("gaps").is_empty());
}

#[test]
fn the_drop_policy_records_every_gap() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("drop.mcap");
    let options = options(&DROPPABLE);
    let bound = options.buffer_bytes;
    let (logged, stats) = write(&path, options);

    assert!(
        stats.dropped > 0,
        "the slowed writer never made frames drop: {stats:?}"
    );
    assert!(
        stats.peak_buffered <= bound,
        "held {} > {bound}",
        stats.peak_buffered
    );

    let rec = Recording::open(&path).expect("open");
    let gaps: Vec<proto::Gap> = rec
        .gaps()
        .expect("gaps")
        .into_iter()
        .map(|(_, g)| g)
        .collect();
    assert_eq!(gaps.len() as u64, stats.gaps);
    assert!(!gaps.is_empty());
    let mut frames: BTreeMap<&str, Vec<(u64, Frame)>> = BTreeMap::new();
    let topics: Vec<&str> = topic::ALL.iter().map(|(t, _)| *t).collect();
    for f in rec.frames(&topics) {
        let f = f.expect("readable");
        let step = f.frame.step().unwrap_or(0);
        frames
            .entry(topics[f.topic])
            .or_default()
            .push((step, f.frame));
    }
    for (t, _) in topic::ALL {
        if t == topic::GAPS || t == topic::PROBE || t == topic::FAILURE {
            continue;
        }
        let want = steps_of(&logged, t);
        let got: BTreeSet<u64> = frames
            .get(t)
            .into_iter()
            .flatten()
            .map(|(s, _)| *s)
            .collect();
        assert!(got.is_subset(&want), "{t}: a frame that was never logged");
        let missing: BTreeSet<u64> = want.difference(&got).copied().collect();
        if !DROPPABLE.contains(&t) {
            assert!(
                missing.is_empty(),
                "{t} is not droppable but lost steps {missing:?}"
            );
            continue;
        }
        // Every missing frame lies in exactly one gap of its topic, and every gap covers only
        // missing frames: the gaps are the missing frames, exactly.
        let of: Vec<&proto::Gap> = gaps.iter().filter(|g| g.topic == t).collect();
        let mut covered = BTreeSet::new();
        for g in &of {
            let range: BTreeSet<u64> = want.range(g.first_step..=g.last_step).copied().collect();
            assert_eq!(range.len() as u64, g.frames, "{t}: gap {g:?}");
            assert!(
                range.is_subset(&missing),
                "{t}: gap {g:?} covers a recorded frame"
            );
            assert!(covered.is_disjoint(&range), "{t}: gaps overlap");
            assert!(g.first_time <= g.last_time && g.first_step <= g.last_step);
            covered.extend(range);
        }
        assert_eq!(covered, missing, "{t}: dropped frames without a gap");
        assert_eq!(
            stats.topics[t].dropped,
            missing.len() as u64,
            "{t}: the recorder's count"
        );
    }
    // Each gap is logged at or after the last frame it lost.
    for (log_time, g) in rec.gaps().expect("gaps") {
        assert!(polypack::record::sim_time(log_time) >= g.last_time - 1e-9);
    }

    // `polypack info` lists them and warns.
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .arg("info")
        .arg(&path)
        .output()
        .expect("polypack runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = format!(
        "gaps         {} on /gaps: {} frames dropped",
        gaps.len(),
        stats.dropped
    );
    assert!(stdout.contains(&line), "missing {line:?} in:\n{stdout}");
    assert!(
        stderr.contains(&format!("lacks {} frames", stats.dropped)),
        "{stderr}"
    );

    // The analysis carries them, and says so.
    let analysis = polypack::analysis::recording::analyse(&path).expect("analyse");
    assert_eq!(analysis.gaps.len(), gaps.len());
    let summary = polypack::analysis::recording::gap_summary(&analysis.gaps);
    for t in DROPPABLE {
        let n = stats.topics[t].dropped;
        if n > 0 {
            assert!(
                summary
                    .iter()
                    .any(|l| l.starts_with(&format!("{n} frames of {t} dropped"))),
                "{summary:?}"
            );
        }
    }
}
