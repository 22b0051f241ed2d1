//! The study protocol on two small samples with few directions: it finishes, writes every
//! table, resumes without redoing anything, and refuses bad task indices and manifests.

mod common;

use common::polypack;

const STUDY: &str = common::SMALL_STUDY;

#[test]
fn a_two_sample_study_runs_resumes_and_reports() {
    let tmp = tempfile::tempdir().expect("temp dir");
    std::fs::write(tmp.path().join("study.toml"), STUDY).expect("write");
    let out = polypack(
        &["--quiet", "study", "run", "study.toml", "--out", "s"],
        tmp.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = tmp.path().join("s");
    for f in [
        "manifest.json",
        "report.md",
        "report/probes.csv",
        "report/failures.csv",
        "report/fits.csv",
        "report/study.json",
        "report/fig8_failure_surface.png",
        "report/fig9_coordination.png",
        "report/fig10_young_modulus.png",
        "report/fig14_yield_flow.png",
        "report/fig16_regimes.png",
    ] {
        assert!(s.join(f).is_file(), "{f} missing");
    }
    let rows = |f: &str| {
        std::fs::read_to_string(s.join(f))
            .expect("read")
            .lines()
            .count()
            - 1
    };
    assert_eq!(
        rows("report/probes.csv"),
        2 * 2,
        "2 seeds × 2 stress states"
    );
    assert_eq!(rows("report/failures.csv"), 2 * 3, "2 seeds × 3 pressures");
    let fits = std::fs::read_to_string(s.join("report/fits.csv")).expect("fits");
    assert!(fits.contains("Eq. (13)") && fits.contains("mu_star") && fits.contains("beta"));
    let report = std::fs::read_to_string(s.join("report.md")).expect("report");
    assert!(report.contains("## Probes") && report.contains("## Failure surface"));

    // Every task left its recording and its done marker; a second run redoes nothing and
    // reports the same.
    let tasks: Vec<_> = std::fs::read_dir(s.join("tasks")).expect("tasks").collect();
    assert_eq!(tasks.len(), 2 * 2 + 2 * 3);
    for t in &tasks {
        let t = t.as_ref().expect("entry").path();
        assert!(t.join("run.mcap").is_file() && t.join("done.json").is_file());
    }
    let before = std::fs::read_to_string(s.join("report/study.json")).expect("json");
    let mcap = tasks[0].as_ref().expect("entry").path().join("run.mcap");
    let modified = mcap.metadata().expect("meta").modified().expect("mtime");
    let again = polypack(&["study", "run", "study.toml", "--out", "s"], tmp.path());
    assert!(again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("0 to run"));
    assert_eq!(
        mcap.metadata().expect("meta").modified().expect("mtime"),
        modified
    );
    let after = std::fs::read_to_string(s.join("report/study.json")).expect("json");
    assert_eq!(before, after);

    // `polypack analyze` on a study directory writes the same report.
    let analyzed = polypack(&["--quiet", "analyze", "s"], tmp.path());
    assert!(
        analyzed.status.success(),
        "{}",
        String::from_utf8_lossy(&analyzed.stderr)
    );
    assert!(String::from_utf8_lossy(&analyzed.stdout).contains("fitted parameters"));
    assert_eq!(
        std::fs::read_to_string(s.join("report/study.json")).expect("json"),
        before
    );

    // Clear errors.
    let bad = polypack(&["study", "task", "s", "--index", "99"], tmp.path());
    assert!(!bad.status.success());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(
        msg.contains("task index 99 is out of range") && msg.contains("10 tasks"),
        "{msg}"
    );
    let manifest = std::fs::read_to_string(s.join("manifest.json")).expect("manifest");
    std::fs::write(
        s.join("manifest.json"),
        manifest.replacen("\"version\": 1", "\"version\": 7", 1),
    )
    .expect("write");
    let bad = polypack(&["study", "merge", "s"], tmp.path());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && msg.contains("manifest version 7"),
        "{msg}"
    );
}
