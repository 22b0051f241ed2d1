//! `polypack run --resume REC.mcap --at STAGE` continues from a checkpoint into a new recording
//! whose states are bit-identical to the same run done in one go (model: rapier's
//! snapshot_roundtrip; the per-part digests name the part that differs).

use std::path::Path;
use std::process::Command;

use polypack::record::{Recording, proto, topic};

fn polypack(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn particles(path: &Path) -> Vec<(u64, proto::Particles)> {
    Recording::open(path)
        .unwrap()
        .messages::<proto::Particles>(topic::PARTICLES)
        .map(|m| m.unwrap())
        .collect()
}

fn digest(xs: &[f64]) -> u64 {
    xs.iter().fold(0xcbf29ce484222325u64, |h, x| {
        (h ^ x.to_bits()).wrapping_mul(0x100000001b3)
    })
}

#[test]
fn resumed_run_is_bit_identical_to_the_run_in_one_go() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/small_biaxial.toml");
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let resumed = dir.path().join("resumed");
    polypack(&[
        "--quiet",
        "run",
        scene.to_str().unwrap(),
        "--out",
        whole.to_str().unwrap(),
    ]);
    let rec = whole.join("run.mcap");
    polypack(&[
        "--quiet",
        "run",
        "--resume",
        rec.to_str().unwrap(),
        "--at",
        "shear",
        "--out",
        resumed.to_str().unwrap(),
    ]);

    let checkpoint_time = Recording::open(&rec)
        .unwrap()
        .messages::<proto::Checkpoint>(topic::CHECKPOINT)
        .map(|m| m.unwrap().1)
        .find(|c| c.stage == 1)
        .expect("a checkpoint before stage 1")
        .time;
    let a: Vec<_> = particles(&rec)
        .into_iter()
        .filter(|(_, p)| p.time > checkpoint_time)
        .collect();
    let b: Vec<_> = particles(&resumed.join("run.mcap"))
        .into_iter()
        .filter(|(_, p)| p.time > checkpoint_time)
        .collect();
    assert!(
        a.len() > 5,
        "too few frames after the checkpoint to compare"
    );
    assert_eq!(a.len(), b.len(), "frame counts after the checkpoint differ");
    for ((ta, pa), (tb, pb)) in a.iter().zip(&b) {
        assert_eq!(ta, tb);
        let parts = [
            ("x", digest(&pa.x), digest(&pb.x)),
            ("y", digest(&pa.y), digest(&pb.y)),
            ("angle", digest(&pa.angle), digest(&pb.angle)),
            ("vx", digest(&pa.vx), digest(&pb.vx)),
            ("vy", digest(&pa.vy), digest(&pb.vy)),
            ("omega", digest(&pa.omega), digest(&pb.omega)),
        ];
        let differing: Vec<&str> = parts.iter().filter(|p| p.1 != p.2).map(|p| p.0).collect();
        assert!(
            differing.is_empty(),
            "step {}: resumed run differs in {differing:?}",
            pa.step
        );
    }
}

#[test]
fn resume_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let bogus = dir.path().join("not.mcap");
    std::fs::write(&bogus, "hello").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["run", "--resume", bogus.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("not.mcap") && !err.contains("panicked"),
        "{err}"
    );
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/small_biaxial.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args([
            "run",
            "--resume",
            golden.to_str().unwrap(),
            "--at",
            "no-such-stage",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("no-such-stage") && err.contains("compress"),
        "{err}"
    );
}
