//! A write error in the middle of a run (here: the file-size limit, standing in for a full disk)
//! comes back from the next `log` or from `finish` with the path and the OS message, and what
//! was written before stays readable.
//!
//! The limit is set with `ulimit -f` for a child copy of this test binary only, with SIGXFSZ
//! ignored so that the write fails with EFBIG instead of killing the process.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use polypack::record::proto;
use polypack::record::synthetic::Synthetic;
use polypack::record::{Recorder, Recording, RecordingInfo, WriterOptions, topic};

const PATH_VAR: &str = "POLYPACK_WRITE_ERROR_PATH";
/// `ulimit -f` in bash counts 1024-byte blocks.
const LIMIT_KIB: u64 = 256;
const FRAMES: u64 = 400;

fn frames() -> impl Iterator<Item = (f64, proto::Particles)> {
    let mut synthetic = Synthetic::new(10, 10, 4);
    (0..FRAMES).map(move |k| {
        let t = k as f64 * 1e-2;
        (t, synthetic.particles(k, t))
    })
}

/// Runs in the child, under the file-size limit.
#[test]
#[ignore = "run by write_error_surfaces_with_the_path_and_the_os_message"]
fn child_writes_past_the_file_size_limit() {
    let Some(path) = std::env::var_os(PATH_VAR) else {
        return;
    };
    let path = Path::new(&path);
    let info = RecordingInfo {
        scene_name: "full-disk.toml".to_owned(),
        seed: 1,
        extra: BTreeMap::new(),
        ..RecordingInfo::default()
    };
    let mut recorder = Recorder::create(path, &info, WriterOptions::default()).expect("create");
    let mut error = None;
    for (k, (t, frame)) in frames().enumerate() {
        let logged = recorder.log(topic::PARTICLES, t, frame);
        let logged = logged.and_then(|()| {
            if k % 5 == 4 {
                recorder.end_chunk()
            } else {
                Ok(())
            }
        });
        if let Err(err) = logged {
            error = Some(err);
            break;
        }
    }
    let err = match error {
        Some(err) => {
            // Once failed, the recorder stays failed.
            let (t, frame) = frames().last().expect("frames");
            assert!(recorder.log(topic::PARTICLES, t + 1.0, frame).is_err());
            err
        }
        None => recorder
            .finish()
            .expect_err("the file cannot fit under the limit"),
    };
    let text = err.to_string();
    assert!(text.contains(&path.display().to_string()), "{text}");
    assert!(text.contains("File too large"), "{text}");
    println!("CHILD-ERROR: {text}");
}

#[test]
fn write_error_surfaces_with_the_path_and_the_os_message() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("limited.mcap");
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f {LIMIT_KIB}; exec \"$0\" \"$@\""
        ))
        .arg(std::env::current_exe().expect("this test binary"))
        .args([
            "child_writes_past_the_file_size_limit",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(PATH_VAR, &path)
        .output()
        .expect("bash runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed:\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("CHILD-ERROR"),
        "the child test did not run:\n{stdout}"
    );

    // What was written is readable: a prefix of the frames, and the truncation is reported.
    let written = std::fs::metadata(&path).expect("the file").len();
    assert!(written <= LIMIT_KIB * 1024);
    let rec = Recording::open(&path).expect("open the cut file");
    assert!(
        rec.truncation().is_some(),
        "{written} bytes, no truncation reported"
    );
    let read: Vec<(u64, proto::Particles)> = rec
        .messages(topic::PARTICLES)
        .collect::<Result<_, _>>()
        .expect("every complete chunk reads");
    assert!(read.len() >= 5, "only {} frames survived", read.len());
    assert!(read.len() < FRAMES as usize);
    for ((_, got), (_, want)) in read.iter().zip(frames()) {
        assert_eq!(*got, want);
    }
}
