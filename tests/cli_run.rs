//! `polypack run` as a user meets it: bad scenes give a clear error naming the key and a
//! non-zero exit, never a panic; a good one prints the stage table and writes its results.

use std::path::Path;
use std::process::Command;

fn polypack(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `polypack --quiet run SCENE --out OUT`.
fn run_into(scene: &Path, out: &Path) -> (bool, String, String) {
    polypack(&[
        "--quiet",
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

const STAGE: &str = "[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n";

#[test]
fn bad_scenes_are_refused_with_the_key_named() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "unknown key",
            format!("colour = \"blue\"\n{STAGE}"),
            &["colour"],
        ),
        (
            "unknown material key",
            format!("[material]\nfriction = 0.3\n{STAGE}"),
            &["friction"],
        ),
        (
            "wrong type",
            format!("[material]\nmu = \"a lot\"\n{STAGE}"),
            &["mu"],
        ),
        (
            "zero stiffness",
            format!("[material]\nk_n = 0.0\n{STAGE}"),
            &["material.k_n"],
        ),
        (
            "negative stiffness",
            format!("[material]\nk_n = -5.0\n{STAGE}"),
            &["material.k_n"],
        ),
        (
            "negative friction",
            format!("[material]\nmu = -0.1\n{STAGE}"),
            &["material.mu"],
        ),
        (
            "zero bending threshold",
            format!("[material]\ntheta_th_over_pi = 0.0\n{STAGE}"),
            &["theta_th_over_pi"],
        ),
        (
            "bending threshold above π",
            format!("[material]\ntheta_th_over_pi = 1.5\n{STAGE}"),
            &["theta_th_over_pi"],
        ),
        (
            "stress above 1 % of k_n",
            "[[stages]]\nkind = \"axial\"\nsigma1 = 2.0\n".to_string(),
            &["stages[0].sigma1", "1 %"],
        ),
        (
            "stress too small against k_n (it used to run silently for ever)",
            format!("[material]\nk_n = 1e308\n{STAGE}"),
            &["stages[0].pressure", "1e-7 k_n"],
        ),
        ("no stages", "[sample]\nnx = 4\n".to_string(), &["stages"]),
        ("empty file", String::new(), &["empty"]),
    ];
    for (what, text, needles) in &cases {
        let file: String = what
            .chars()
            .map(|c| if c.is_alphanumeric() { c } else { '_' })
            .collect();
        let path = dir.path().join(format!("{file}.toml"));
        std::fs::write(&path, text).unwrap();
        let (ok, _, err) = polypack(&["--quiet", "run", path.to_str().unwrap()]);
        assert!(!ok, "{what}: accepted");
        assert!(!err.contains("panicked"), "{what}: panicked: {err}");
        for needle in *needles {
            assert!(
                err.contains(needle),
                "{what}: the message does not name {needle:?}: {err}"
            );
        }
    }
    let (ok, _, err) = polypack(&["run", "/nonexistent/scene.toml"]);
    assert!(
        !ok && err.contains("/nonexistent/scene.toml") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn a_small_scene_runs_and_writes_its_results() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("small.toml");
    std::fs::write(
        &scene,
        "[sample]\nnx = 4\nny = 4\n[[stages]]\nname = \"squeeze\"\nkind = \"isotropic\"\npressure = 0.5\nramp_time = 0.2\n",
    )
    .unwrap();
    let out = dir.path().join("results");
    let (ok, stdout, stderr) = run_into(&scene, &out);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("squeeze") && stdout.contains("relaxed"),
        "{stdout}"
    );
    for file in ["summary.txt", "stages.csv"] {
        assert!(Path::new(&out.join(file)).exists(), "{file} missing");
    }
    let csv = std::fs::read_to_string(out.join("stages.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
}

/// A stage called relaxed while its Love stress is further from the applied one than
/// √kinetic_tolerance gets a note in the table and in summary.txt (docs/relaxation.md); with
/// `stress_tolerance` set the check waits for the stress, and there is no note.
#[test]
fn a_relaxed_stage_with_its_stress_off_the_applied_one_gets_a_note() {
    let dir = tempfile::tempdir().unwrap();
    // 16 × 16 after a 0.1 t0 ramp: the default check ends the stage at a turning point of the
    // breathing oscillation, with the stress 0.2–0.3 % off (measured).
    let run = |stress: &str, name: &str| {
        let scene = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &scene,
            format!(
                "[sample]\nnx = 16\nny = 16\n[numerics.relaxation]\n{stress}\n[[stages]]\n\
                 kind = \"isotropic\"\npressure = 0.5\nramp_time = 0.1\n"
            ),
        )
        .unwrap();
        let out = dir.path().join(name);
        let (ok, stdout, stderr) = run_into(&scene, &out);
        assert!(ok && stdout.contains("relaxed"), "{stdout}{stderr}");
        let summary = std::fs::read_to_string(out.join("summary.txt")).unwrap();
        (stdout, summary)
    };
    let (stdout, summary) = run("", "default");
    for text in [&stdout, &summary] {
        assert!(
            text.contains("note: relaxed with the Love stress")
                && text.contains("numerics.relaxation.stress_tolerance = 1e-3"),
            "{text}"
        );
    }
    let (stdout, _) = run("stress_tolerance = 1e-3", "checked");
    assert!(!stdout.contains("note:"), "{stdout}");
}

/// In a log (stderr not a terminal, as here: the test captures it) the spinner draws nothing, so
/// `run` prints a plain progress line at a steady interval: time, stage, step, steps/s.
#[test]
fn a_run_logging_to_a_file_prints_progress_lines_at_a_steady_interval() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("iso.toml");
    std::fs::write(
        &scene,
        format!(
            "{STAGE}[output]\npath = \"{}\"\n",
            dir.path().join("out").display()
        ),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["run", scene.to_str().unwrap()])
        .env("POLYPACK_PROGRESS_INTERVAL", "0.1")
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with('[') && l.contains("] stage 1/1 stage 0: isotropic ("))
        .collect();
    assert!(
        lines.len() >= 3,
        "progress lines: {lines:?}\nstderr:\n{err}"
    );
    let mut last_step = 0;
    for line in &lines {
        assert!(
            line.contains(" t0, step ") && line.ends_with(" steps/s"),
            "{line}"
        );
        let step: u64 = line
            .split(", step ")
            .nth(1)
            .and_then(|r| r.split(',').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no step in {line}"));
        assert!(step >= last_step, "steps go backwards: {lines:?}");
        last_step = step;
    }
    // --quiet prints none.
    let quiet = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["--quiet", "run", scene.to_str().unwrap()])
        .env("POLYPACK_PROGRESS_INTERVAL", "0.1")
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&quiet.stderr);
    assert!(!err.contains("] stage 1/1"), "{err}");
}
