//! An interrupted study task is resumed, not redone: a task killed midway and run again finishes
//! the study with exactly the result of an uninterrupted run; a recording cut after its last
//! checkpoint still gets its probe; a failure search is run again whole. And the study's clear
//! errors: a task index out of range, a manifest of another version, a done task whose recording
//! is gone.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use polypack::record::{Recording, proto, topic};
use prost::Message;

use common::{ok, polypack};

/// The small study on one sample: two probes (task 1 with an axial stage: three stages with
/// the probe hold) and two failure searches.
fn study() -> String {
    common::SMALL_STUDY
        .replace("seeds = [1, 2]", "seeds = [1]")
        .replace(
            "failure_pressures = [0.25, 0.5, 0.75]",
            "failure_pressures = [0.25, 0.5]",
        )
}

/// The probe task with three stages (isotropic, axial, probe hold).
const PROBE_TASK: usize = 1;
const FAILURE_TASK: usize = 2;

fn task_dir(study: &Path, index: usize) -> PathBuf {
    let prefix = format!("{index:04}-");
    std::fs::read_dir(study.join("tasks"))
        .expect("tasks/")
        .map(|e| e.expect("entry").path())
        .find(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with(&prefix)
        })
        .unwrap_or_else(|| panic!("no directory of task {index} under {}", study.display()))
}

fn checkpoints(path: &Path) -> Vec<proto::Checkpoint> {
    match Recording::open(path) {
        Ok(rec) => rec
            .messages::<proto::Checkpoint>(topic::CHECKPOINT)
            .filter_map(Result::ok)
            .map(|(_, cp)| cp)
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// The /probe messages and the last /state of a recording, encoded: equal bytes, equal bits.
fn probe_bytes(path: &Path) -> (Vec<Vec<u8>>, Vec<u8>) {
    let rec = Recording::open(path).expect("open");
    assert!(rec.is_complete(), "{} is not complete", path.display());
    let probes: Vec<Vec<u8>> = rec
        .messages::<proto::ProbeState>(topic::PROBE)
        .map(|m| m.expect("probe message").1.encode_to_vec())
        .collect();
    assert!(
        !probes.is_empty(),
        "{} has no /probe message",
        path.display()
    );
    let last_state = rec
        .messages::<proto::SampleState>(topic::STATE)
        .map(|m| m.expect("state message").1)
        .last()
        .expect("a /state message")
        .encode_to_vec();
    (probes, last_state)
}

/// Spawns `study task DIR --index I` and kills it (SIGKILL: a node lost, a time limit hit) as
/// soon as `ready(recording)` holds. Fails if the task finished first.
fn kill_midway(study: &Path, index: usize, ready: &dyn Fn(&Path) -> bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["--quiet", "study", "task"])
        .arg(study)
        .args(["--index", &index.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let started = Instant::now();
    let prefix = format!("{index:04}-");
    let recording = loop {
        let found = std::fs::read_dir(study.join("tasks"))
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
            .map(|e| e.path().join("run.mcap"))
            .find(|p| {
                let name = p.parent().unwrap().file_name().unwrap().to_string_lossy();
                name.starts_with(&prefix) && p.is_file()
            });
        if let Some(rec) = found
            && ready(&rec)
        {
            break rec;
        }
        if let Some(status) = child.try_wait().expect("wait") {
            panic!("task {index} ended ({status}) before it could be killed midway");
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "task {index}: the moment to kill it never came"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    child.kill().expect("kill");
    child.wait().expect("reap");
    let dir = recording.parent().expect("task dir");
    assert!(
        !dir.join("done.json").exists(),
        "task {index} finished before the kill landed; nothing was interrupted"
    );
}

#[test]
fn a_killed_task_run_again_finishes_the_study_with_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), study()).expect("write");
    ok(&polypack(
        &["--quiet", "study", "run", "study.toml", "--out", "whole"],
        tmp.path(),
    ));

    ok(&polypack(
        &["--quiet", "study", "plan", "study.toml", "--out", "killed"],
        tmp.path(),
    ));
    let killed = tmp.path().join("killed");
    // The probe task, killed once its recording holds the checkpoint after stage 0.
    kill_midway(&killed, PROBE_TASK, &|rec| !checkpoints(rec).is_empty());
    let tdir = task_dir(&killed, PROBE_TASK);
    let partial = Recording::open(tdir.join("run.mcap")).expect("a killed recording opens");
    assert!(!partial.is_complete() && partial.truncation().is_some());
    drop(partial);
    let out = ok(&polypack(
        &[
            "study",
            "task",
            "killed",
            "--index",
            &PROBE_TASK.to_string(),
        ],
        tmp.path(),
    ));
    assert!(
        out.contains("resumed from the checkpoint before stage")
            && out.contains("run.partial-1.mcap"),
        "{out}"
    );
    assert!(tdir.join("run.partial-1.mcap").is_file() && tdir.join("done.json").is_file());
    let meta = Recording::open(tdir.join("run.mcap")).expect("open");
    let meta = meta.run_metadata().expect("metadata");
    assert_eq!(
        meta.get("resumed_from").map(String::as_str),
        Some("run.partial-1.mcap")
    );

    // A failure search records no checkpoint: killed, it is run again whole.
    kill_midway(&killed, FAILURE_TASK, &|_| true);
    let out = ok(&polypack(
        &[
            "study",
            "task",
            "killed",
            "--index",
            &FAILURE_TASK.to_string(),
        ],
        tmp.path(),
    ));
    assert!(
        out.contains(": done; the interrupted attempt's recording is kept as")
            && !out.contains("resumed"),
        "{out}"
    );

    // The rest of the study, then the same report as the uninterrupted one, bit for bit.
    let out = polypack(
        &["study", "run", "study.toml", "--out", "killed"],
        tmp.path(),
    );
    ok(&out);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("2 to run (2 done before)"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let whole = tmp.path().join("whole");
    assert_eq!(common::study_report(&killed), common::study_report(&whole));
    assert_eq!(
        probe_bytes(&tdir.join("run.mcap")),
        probe_bytes(&task_dir(&whole, PROBE_TASK).join("run.mcap")),
        "the resumed task's probe differs from the uninterrupted one"
    );
}

/// The shortest prefix of `path` whose recovered content satisfies `holds` (which must hold for
/// longer prefixes too), written to `to`.
fn cut(path: &Path, to: &Path, holds: &dyn Fn(&Path) -> bool) {
    let bytes = std::fs::read(path).expect("read");
    let (mut lo, mut hi) = (0, bytes.len());
    while lo < hi {
        let mid = (lo + hi) / 2;
        std::fs::write(to, &bytes[..mid]).expect("write");
        if holds(to) { hi = mid } else { lo = mid + 1 }
    }
    std::fs::write(to, &bytes[..lo]).expect("write");
    assert!(holds(to) && lo < bytes.len());
}

#[test]
fn a_recording_cut_after_its_last_checkpoint_reruns_the_probe_hold_and_probes() {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), study()).expect("write");
    let index = PROBE_TASK.to_string();
    for dir in ["whole", "cut"] {
        ok(&polypack(
            &["--quiet", "study", "plan", "study.toml", "--out", dir],
            tmp.path(),
        ));
    }
    ok(&polypack(
        &["--quiet", "study", "task", "whole", "--index", &index],
        tmp.path(),
    ));
    let whole = task_dir(&tmp.path().join("whole"), PROBE_TASK).join("run.mcap");
    let stages = checkpoints(&whole).len();
    assert_eq!(
        stages, 3,
        "isotropic, axial and probe hold each end relaxed"
    );
    let cut_dir = tmp
        .path()
        .join("cut/tasks")
        .join(whole.parent().unwrap().file_name().unwrap());
    std::fs::create_dir_all(&cut_dir).expect("mkdir");
    let recording = cut_dir.join("run.mcap");

    // Killed before the first checkpoint: nothing to resume from, the task starts over; the
    // partial recording is kept.
    cut(&whole, &recording, &|p| !checkpoints(p).is_empty());
    let bytes = std::fs::read(&recording).expect("read");
    std::fs::write(&recording, &bytes[..bytes.len() - 1]).expect("write");
    assert!(checkpoints(&recording).is_empty());
    let out = ok(&polypack(
        &["study", "task", "cut", "--index", &index],
        tmp.path(),
    ));
    assert!(
        out.contains("done; the interrupted attempt's recording is kept as")
            && out.contains("run.partial-1.mcap")
            && !out.contains("resumed"),
        "{out}"
    );
    assert_eq!(probe_bytes(&recording), probe_bytes(&whole));

    // Killed during the probe: every stage's checkpoint is there, no /probe message. The last
    // stage (the probe hold) runs again from the checkpoint before it, then the probe.
    std::fs::remove_file(cut_dir.join("done.json")).expect("rm");
    cut(&whole, &recording, &|p| checkpoints(p).len() == stages);
    let rec = Recording::open(&recording).expect("open");
    assert_eq!(rec.messages::<proto::ProbeState>(topic::PROBE).count(), 0);
    drop(rec);
    let out = ok(&polypack(
        &["study", "task", "cut", "--index", &index],
        tmp.path(),
    ));
    assert!(
        out.contains(&format!(
            "resumed from the checkpoint before stage {}",
            stages - 1
        )) && out.contains("run.partial-2.mcap"),
        "{out}"
    );
    assert!(cut_dir.join("run.partial-1.mcap").is_file());
    assert_eq!(probe_bytes(&recording), probe_bytes(&whole));
    for dir in ["whole", "cut"] {
        ok(&polypack(&["--quiet", "study", "merge", dir], tmp.path()));
    }
    assert_eq!(
        common::study_report(&tmp.path().join("cut")),
        common::study_report(&tmp.path().join("whole"))
    );

    // Done now: nothing runs.
    let out = ok(&polypack(
        &["study", "task", "cut", "--index", &index],
        tmp.path(),
    ));
    assert!(out.contains("already done"), "{out}");
}

#[test]
fn bad_indices_other_manifests_and_missing_recordings_are_clear_errors() {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), study()).expect("write");
    ok(&polypack(
        &["--quiet", "study", "plan", "study.toml", "--out", "s"],
        tmp.path(),
    ));
    let err = |out: Output| {
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };

    let msg = err(polypack(
        &["study", "task", "s", "--index", "4"],
        tmp.path(),
    ));
    assert!(
        msg.contains("task index 4 is out of range: the plan has 4 tasks (0..4)"),
        "{msg}"
    );

    // A task marked done whose recording is gone: the merge names it and says what to do.
    let name = "0003-failure-seed1-p0.5000";
    let dir = tmp.path().join("s/tasks").join(name);
    std::fs::create_dir_all(&dir).expect("mkdir");
    std::fs::write(dir.join("done.json"), "{}").expect("write");
    let msg = err(polypack(&["study", "merge", "s"], tmp.path()));
    assert!(
        msg.contains("a task is marked done (done.json) but the recording is missing: task 3 (")
            && msg.contains(&format!("{name}/run.mcap"))
            && msg.contains("polypack study task s --index 3"),
        "{msg}"
    );
    let msg = err(polypack(&["analyze", "s"], tmp.path()));
    assert!(msg.contains("the recording is missing: task 3"), "{msg}");

    let manifest = std::fs::read_to_string(tmp.path().join("s/manifest.json")).expect("read");
    std::fs::write(
        tmp.path().join("s/manifest.json"),
        manifest.replacen("\"version\": 1", "\"version\": 2", 1),
    )
    .expect("write");
    for args in [
        &["study", "task", "s", "--index", "0"][..],
        &["study", "merge", "s"],
        &["study", "slurm", "s"],
    ] {
        let msg = err(polypack(args, tmp.path()));
        assert!(
            msg.contains("manifest version 2, this program reads version 1")
                && msg.contains("plan the study again"),
            "{args:?}: {msg}"
        );
    }
}
