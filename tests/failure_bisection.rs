//! The failure-surface search (Sec. IV A) brackets q_c with real trials: the state just below is
//! relaxed and the one above failed, within the stated tolerance; a recording without contacts
//! gets a message naming the topic and the scene setting.

use std::process::Command;

use polypack::protocol::execute::{Options, execute};
use polypack::record::{Recording, proto, topic};
use polypack::scene::Scene;

const SCENE: &str = r#"
[sample]
nx = 5
ny = 5
seed = 2

[numerics.relaxation]
max_time = 3.0

[failure]
pressures = [0.5]
tolerance = 0.125

[recording]
particles = "off"
membrane = "off"
contacts = "off"
state = "relaxed"
checkpoint = "off"
"#;

#[test]
fn bisection_brackets_the_critical_shear_stress() {
    let scene = Scene::from_toml_str(SCENE, "failure.toml").expect("valid");
    let tmp = tempfile::tempdir().expect("temp dir");
    let path = tmp.path().join("run.mcap");
    let done = execute(
        &scene,
        Options {
            recording: Some(path.clone()),
            ..Options::default()
        },
    )
    .expect("the search runs");
    let b = &done.failure.expect("a failure search")[0];
    let p = scene.failure.as_ref().expect("failure").pressures[0];
    let (lo, hi) = (
        b.q_lo.expect("a stable trial"),
        b.q_hi.expect("a failed trial"),
    );
    assert!(
        lo < hi && hi - lo <= 0.125 * p + 1e-15,
        "[{lo}, {hi}] for p = {p}"
    );

    // From the recording: the trials at the bracket ends say what the bracket claims.
    let trials: Vec<proto::FailureTrial> = Recording::open(&path)
        .expect("readable")
        .messages::<proto::FailureTrial>(topic::FAILURE)
        .map(|m| m.expect("decodes").1)
        .collect();
    assert_eq!(trials.len(), b.trials.len());
    let below = trials.iter().find(|t| t.q == lo).expect("the trial below");
    let above = trials.iter().find(|t| t.q == hi).expect("the trial above");
    assert!(below.stable && below.outcome == "relaxed", "{below:?}");
    assert!(
        below.state.as_ref().is_some_and(|s| s.relaxed),
        "the state just below q_c relaxed"
    );
    assert!(!above.stable && above.outcome != "relaxed", "{above:?}");
    // No stable trial above a failed one.
    for t in &trials {
        assert_eq!(
            t.stable,
            t.q <= lo,
            "trial at q = {} stable = {}",
            t.q,
            t.stable
        );
    }

    // Analysing it works from the recording, and says what it could not compute and why.
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["--quiet", "analyze", "--no-figures"])
        .arg(&path)
        .arg("--out")
        .arg(tmp.path().join("analysis"))
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("/contacts") && text.contains("recording.contacts"),
        "{text}"
    );
    let csv = std::fs::read_to_string(tmp.path().join("analysis/failure.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 2, "{csv}");

    // Every trial carries its failure diagnostic (issue 14), and the analysis writes it as
    // recorded: one row per trial, the recorded verdict in its last column.
    for t in &trials {
        let d = t.diagnostic.as_ref().expect("a diagnostic on every trial");
        eprintln!(
            "q/p = {:.4} {}: rate {:.3} ± {:.3} over {} checks ({}), top {:?} share {:.3}, \
             touching {}, left {}, {:?}",
            t.q / t.p,
            t.outcome,
            d.kinetic_rate,
            d.kinetic_rate_std_error,
            d.rate_checks,
            d.rate_note,
            d.top_particles,
            d.top_share,
            d.top_touching,
            d.top_detached,
            d.localization()
        );
        // 25 particles: the top 1 % is the one fastest particle.
        assert_eq!(d.top_particles.len(), 1, "{d:?}");
        assert_ne!(d.localization(), proto::Localization::Unspecified, "{d:?}");
        assert!(d.kinetic.is_finite() && d.kinetic > 0.0, "{d:?}");
        assert!(
            d.kinetic_rate.is_finite() || !d.rate_note.is_empty(),
            "a missing rate says why: {d:?}"
        );
        // The top particle's energy is part of the whole.
        assert!(d.top_kinetic[0] <= d.kinetic * (1.0 + 1e-12), "{d:?}");
        assert!(
            (d.top_share - d.top_kinetic[0] / d.kinetic).abs() < 1e-12,
            "{d:?}"
        );
    }
    // The stable state just below q_c has the paper's exponentially decaying kinetic energy.
    let d = below.diagnostic.as_ref().expect("diagnostic");
    assert!(d.kinetic_rate < 0.0, "{d:?}");
    let csv = std::fs::read_to_string(tmp.path().join("analysis/failure_trials.csv"))
        .expect("failure_trials.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), trials.len() + 1, "{csv}");
    assert!(
        lines[0].ends_with("top_touching,top_detached,localization"),
        "{csv}"
    );
    for (line, t) in lines[1..].iter().zip(&trials) {
        let label = polypack::analysis::failure::localization_label(
            t.diagnostic.as_ref().unwrap().localization(),
        );
        assert!(line.ends_with(label), "{line} vs {label}");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("analysis/analysis.json")).expect("json"),
    )
    .expect("json");
    assert_eq!(
        json["failure_trials"].as_array().map(Vec::len),
        Some(trials.len())
    );
    assert!(
        text.contains("failure diagnostic (failure_trials.csv):"),
        "{text}"
    );
}
