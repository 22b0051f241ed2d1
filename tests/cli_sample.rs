//! `polypack sample` run as a user runs it: the real binary, real files, exit codes and messages.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn polypack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_polypack"))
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

#[test]
fn writes_the_svg_and_prints_the_summary() {
    let dir = tempfile::tempdir().expect("temp dir");
    let svg = dir.path().join("s.svg");
    let out = polypack(&[
        "sample",
        "--nx",
        "10",
        "--ny",
        "10",
        "--seed",
        "1",
        "--svg",
        svg.to_str().expect("utf-8 temp path"),
    ]);
    assert_no_panic(&out);
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    let picture = std::fs::read_to_string(&svg).expect("the SVG exists");
    assert_eq!(picture.matches("<polygon").count(), 100);
    assert_eq!(picture.matches("<circle").count(), 100);
    assert!(picture.starts_with("<?xml") && picture.trim_end().ends_with("</svg>"));
    let stdout = text(&out.stdout);
    for line in [
        "polygons",
        "total area",
        "mean coordination, interior",
        "granularity",
    ] {
        assert!(stdout.contains(line), "{line} missing in:\n{stdout}");
    }
    assert!(stdout.contains("100.000000000000"), "{stdout}");
}

#[test]
fn json_summary_is_one_object_and_quiet_is_quiet() {
    let out = polypack(&["--quiet", "sample", "--nx", "7", "--ny", "13", "--json"]);
    assert_no_panic(&out);
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    let json = stdout.trim();
    assert!(json.starts_with('{') && json.ends_with('}'), "{json}");
    assert!(json.contains("\"count\":91,"), "{json}");
    assert!(json.contains("\"mean_coordination_interior\":"), "{json}");
    assert!(out.stderr.is_empty(), "{}", text(&out.stderr));
}

#[test]
fn same_seed_same_picture() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = |name: &str, seed: &str| {
        let path = dir.path().join(name);
        let out = polypack(&[
            "sample",
            "--seed",
            seed,
            "--svg",
            path.to_str().expect("utf-8"),
        ]);
        assert!(out.status.success());
        std::fs::read(path).expect("svg")
    };
    assert_eq!(run("a.svg", "5"), run("b.svg", "5"));
    assert_ne!(run("a.svg", "5"), run("c.svg", "6"));
}

#[test]
fn zero_cells_fail_naming_the_field() {
    for (flag, name) in [("--nx", "nx"), ("--ny", "ny")] {
        let out = polypack(&["sample", flag, "0"]);
        assert_no_panic(&out);
        assert!(!out.status.success());
        let stderr = text(&out.stderr);
        assert!(
            stderr.contains(&format!("{name} must be at least 1")),
            "{stderr}"
        );
    }
}

#[test]
fn huge_sample_fails_quickly_naming_the_limit() {
    let started = Instant::now();
    let out = polypack(&["sample", "--nx", "100000", "--ny", "100000"]);
    assert!(started.elapsed() < Duration::from_secs(10));
    assert_no_panic(&out);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(stderr.contains("limit of 4000000 cells"), "{stderr}");
    assert!(stderr.contains("10000000000 cells"), "{stderr}");
}

#[test]
fn unwritable_svg_path_fails_naming_the_path() {
    let path = "/nonexistent-dir/x.svg";
    assert!(!Path::new("/nonexistent-dir").exists());
    let out = polypack(&["sample", "--svg", path]);
    assert_no_panic(&out);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains(&format!("cannot write SVG to {path}")),
        "{stderr}"
    );
    // Nothing half-done is reported as a result.
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_flag_values_are_usage_errors() {
    for args in [
        &["sample", "--nx", "-3"][..],
        &["sample", "--nx", "ten"],
        &["sample", "--seed", "99999999999999999999999"],
    ] {
        let out = polypack(args);
        assert_no_panic(&out);
        assert!(!out.status.success(), "{args:?}");
    }
}
