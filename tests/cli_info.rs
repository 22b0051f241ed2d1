//! `polypack info` run as a user runs it: the real binary on a good recording, a truncated one,
//! one cut before its first chunk, a damaged one, an empty file, a text file and a missing path.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{Recorder, RecordingInfo, WriterOptions};

fn polypack(args: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_polypack"))
        .arg("info")
        .args(args)
        .output()
        .expect("the polypack binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn assert_no_panic(out: &Output) {
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
}

fn recording(dir: &Path) -> (PathBuf, Vec<u8>) {
    let path = dir.join("run.mcap");
    let info = RecordingInfo {
        scene_name: "biaxial.toml".to_owned(),
        scene_toml: "[sample]\nnx = 5\nny = 4\n".to_owned(),
        resolved_config: "nx = 5\nny = 4\nsteps_per_period = 20\n".to_owned(),
        seed: 42,
        extra: BTreeMap::new(),
    };
    let mut recorder = Recorder::create(&path, &info, WriterOptions::default()).expect("create");
    write_run(&mut recorder, &mut Synthetic::new(5, 4, 1), 6, 3).expect("log");
    recorder.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    (path, bytes)
}

#[test]
fn a_good_recording_is_described() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (path, _) = recording(dir.path());
    let out = polypack(&[&path]);
    assert_no_panic(&out);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    for expected in [
        "finished, with summary and index",
        "seed         42",
        "biaxial.toml",
        "/particles",
        "polypack.v1.Particles",
        "polypack.v1.Checkpoint",
        "/events",
        "stage start",
        "not relaxed",
        "run end",
        "compress",
        "resolved_config",
        "steps_per_period = 20",
        "time_scale",
        "application/toml",
        "on disk",
    ] {
        assert!(
            stdout.contains(expected),
            "missing {expected:?} in:\n{stdout}"
        );
    }
    // 6 stages × 3 frames of particles.
    let particles = stdout
        .lines()
        .find(|l| l.starts_with("/particles"))
        .expect("a /particles row");
    assert!(
        particles.split_whitespace().nth(2) == Some("18"),
        "{particles}"
    );
    // The synthetic run ends with one gap (dropped frames): listed, and the only warning.
    assert!(stdout.contains("gaps         1 on /gaps"), "{stdout}");
    let stderr = text(&out.stderr);
    assert!(
        stderr.lines().count() == 1 && stderr.contains("frames that the recorder dropped"),
        "{stderr}"
    );
}

#[test]
fn a_truncated_recording_warns_with_the_bytes_lost() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (_, bytes) = recording(dir.path());
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let out = polypack(&[&cut]);
    assert_no_panic(&out);
    let stderr = text(&out.stderr);
    assert!(out.status.success(), "stderr: {stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("bytes") && stderr.contains("lost"),
        "{stderr}"
    );
    assert!(text(&out.stdout).contains("NOT finished"));
    assert!(text(&out.stdout).contains("/particles"));
}

#[test]
fn a_recording_cut_before_its_first_chunk_fails() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (_, bytes) = recording(dir.path());
    let cut = dir.path().join("early.mcap");
    // Past the header, the metadata and the attachment, inside the first chunk.
    std::fs::write(&cut, &bytes[..600.min(bytes.len() / 10)]).expect("write");
    let out = polypack(&[&cut]);
    assert_no_panic(&out);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(stderr.contains("no message"), "{stderr}");
    assert!(stderr.contains("lost"), "{stderr}");
}

#[test]
fn a_damaged_chunk_fails_with_its_byte_offset() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (_, mut bytes) = recording(dir.path());
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("summary");
    let chunk = &summary.chunk_indexes[2];
    let data = chunk.compressed_data_offset().expect("offset");
    bytes[(data + chunk.compressed_size / 2) as usize] ^= 0xFF;
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).expect("write");
    let out = polypack(&[&damaged]);
    assert_no_panic(&out);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    let offset = format!("byte offset {}", chunk.chunk_start_offset);
    assert!(
        stderr.contains("corrupt") && stderr.contains(&offset),
        "{stderr}"
    );
    assert!(text(&out.stdout).contains("DAMAGED"));
}

#[test]
fn empty_text_and_missing_files_get_a_clear_message() {
    let dir = tempfile::tempdir().expect("temp dir");
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").expect("write");
    let notes = dir.path().join("notes.txt");
    std::fs::write(&notes, "stage 1: compress to 1 MPa\n").expect("write");
    let missing = dir.path().join("missing.mcap");
    for (path, expected) in [
        (&empty, "is empty"),
        (&notes, "not an MCAP recording"),
        (&missing, "No such file"),
    ] {
        let out = polypack(&[path]);
        assert_no_panic(&out);
        let stderr = text(&out.stderr);
        assert!(!out.status.success(), "{}: exit 0", path.display());
        assert!(stderr.contains(expected), "{}: {stderr}", path.display());
        assert!(stderr.contains(&path.display().to_string()), "{stderr}");
        assert!(text(&out.stdout).is_empty());
    }
}
