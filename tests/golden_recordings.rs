//! Golden recordings (recordings/*.mcap, made by recordings/make.sh): re-simulating each one's
//! attached scene reproduces every decoded message exactly, with 1 and with 2 threads.

use std::path::{Path, PathBuf};
use std::process::Command;

use polypack::record::{Frame, Recording, topic};

fn all_frames(path: &Path) -> Vec<(u64, usize, Frame)> {
    let rec = Recording::open(path).unwrap_or_else(|e| panic!("{e}"));
    let topics: Vec<&str> = topic::ALL.iter().map(|(t, _)| *t).collect();
    rec.frames(&topics)
        .map(|f| {
            let f = f.unwrap_or_else(|e| panic!("{e}"));
            (f.log_time, f.topic, f.frame)
        })
        .collect()
}

fn goldens() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no golden recordings in {}", dir.display());
    v
}

#[test]
fn resimulating_each_golden_scene_reproduces_it_exactly() {
    for golden in goldens() {
        let size = std::fs::metadata(&golden).unwrap().len();
        assert!(
            size < 1_000_000,
            "{} is {size} bytes: goldens stay well under 1 MB",
            golden.display()
        );
        let rec = Recording::open(&golden).unwrap();
        let scene = rec
            .attachments()
            .iter()
            .find(|a| a.name.ends_with(".toml"))
            .expect("the scene is attached")
            .clone();
        let expected = all_frames(&golden);
        assert!(expected.len() > 10);
        for threads in ["1", "2"] {
            let dir = tempfile::tempdir().unwrap();
            let scene_path = dir.path().join(&scene.name);
            std::fs::write(&scene_path, &scene.data).unwrap();
            let out = dir.path().join("out");
            let status = Command::new(env!("CARGO_BIN_EXE_polypack"))
                .args([
                    "--quiet",
                    "run",
                    scene_path.to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                ])
                .env("RAYON_NUM_THREADS", threads)
                .output()
                .unwrap();
            assert!(
                status.status.success(),
                "{}",
                String::from_utf8_lossy(&status.stderr)
            );
            let got = all_frames(&out.join("run.mcap"));
            assert_eq!(
                got.len(),
                expected.len(),
                "{}: message count with {threads} thread(s)",
                golden.display()
            );
            for (k, (g, e)) in got.iter().zip(&expected).enumerate() {
                assert!(
                    g == e,
                    "{}: message {k} ({} at log_time {}) differs with {threads} thread(s)",
                    golden.display(),
                    topic::ALL[e.1].0,
                    e.0
                );
            }
        }
    }
}
