//! A probe task whose drive blows up numerically (issue 14): the state is unstable, which is an
//! outcome of the task, not an error — "probe skipped: the drive failed", as the failure search
//! counts a blow-up as not stable. The task ends done, its recording says why (a PROBE_SKIPPED
//! event after the error event), and the study report counts the probe as skipped.

mod common;

use polypack::record::{Recording, proto, topic};

use common::{ok, polypack};

/// One 5 × 5 sample, one probe task at q = 0, with a time step of 5 λ: far beyond the stability
/// limit (tests/unstable_time_step.rs), so the isotropic compression blows up at once.
fn study() -> String {
    let s = common::SMALL_STUDY
        .replace("seeds = [1, 2]", "seeds = [1]")
        .replace("q_over_p = [0.0, 0.3]", "q_over_p = [0.0]")
        .replace("failure_pressures = [0.25, 0.5, 0.75]\n", "");
    s.replace(
        "[numerics.relaxation]",
        "[numerics]\nsteps_per_period = 0.2\n\n[numerics.relaxation]",
    )
}

#[test]
fn a_blown_up_drive_skips_the_probe_and_the_task_is_done() {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), study()).expect("write");
    let out = polypack(&["study", "run", "study.toml", "--out", "s"], tmp.path());
    let stdout = ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("probe skipped: the drive failed: numerical blow-up"),
        "{stderr}"
    );
    assert!(stdout.contains("0 probes (1 skipped)"), "{stdout}");

    let dir = tmp.path().join("s");
    let plan = polypack::study::Plan::read(&dir).expect("manifest");
    let task = &plan.tasks[0];
    let tdir = polypack::study::task_dir(&dir, task);
    let done: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tdir.join("done.json")).expect("done"))
            .expect("json");
    let why = done["probe_skipped"].as_str().expect("probe_skipped");
    assert!(
        why.starts_with("the drive failed: numerical blow-up"),
        "{why}"
    );
    // The engine's own message, with its remedy, is kept.
    assert!(why.contains("steps_per_period"), "{why}");

    // The recording is complete and says it: the error, then the skip, then the end.
    let rec = Recording::open(tdir.join("run.mcap")).expect("recording");
    assert!(rec.is_complete());
    let kinds: Vec<proto::EventKind> = rec
        .messages::<proto::Event>(topic::EVENTS)
        .map(|m| m.expect("event").1.kind())
        .collect();
    let n = kinds.len();
    assert_eq!(
        kinds[n - 3..],
        [
            proto::EventKind::Error,
            proto::EventKind::ProbeSkipped,
            proto::EventKind::RunEnd
        ],
        "{kinds:?}"
    );
    assert_eq!(rec.messages::<proto::ProbeState>(topic::PROBE).count(), 0);

    // The report counts it as skipped, with the reason from the recording.
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    assert!(md.contains("0 probes (1 skipped)"), "{md}");
    assert!(md.contains("## Skipped probes"), "{md}");
    assert!(
        md.contains(&task.name) && md.contains("the drive failed"),
        "{md}"
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("report/study.json")).expect("study.json"),
    )
    .expect("json");
    assert_eq!(json["probes_skipped"].as_array().map(Vec::len), Some(1));

    // Run again: the task is done, nothing runs.
    let again = ok(&polypack(
        &["study", "task", "s", "--index", "0"],
        tmp.path(),
    ));
    assert!(again.contains("already done"), "{again}");
}
