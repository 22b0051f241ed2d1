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
}
