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
        ("no stages", "[sample]\nnx = 4\n".to_string(), &["stages"]),
        ("empty file", String::new(), &["empty"]),
    ];
    for (what, text, needles) in &cases {
        let path = dir.path().join(format!("{}.toml", what.replace(' ', "_")));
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
    let (ok, stdout, stderr) = polypack(&[
        "--quiet",
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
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
