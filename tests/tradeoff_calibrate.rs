//! `polypack tradeoff` and `polypack calibrate` on a small scene (issue 8).
//!
//! - The tradeoff table: every file written; the reference row has zero error; errors in the
//!   CSV agree with the E it lists (recomputed here); costs behave as the knobs say (the
//!   membrane interval does not change the steps, doubling the steps per period doubles them);
//!   the Love stress equals the applied stress in every completed run (Eq. (7) at equilibrium);
//!   the fastest compared run is on the Pareto front.
//! - Calibration: the settings it returns are run again through `polypack run`, with λ halved
//!   and with the steps per period doubled, and the strain responses recomputed from the
//!   recordings (replayed from the recorded poses, not the engine's live values) change by
//!   less than the tolerance.

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{ok, polypack};
use polypack::analysis::envelope::Envelope;
use polypack::analysis::recording::analyse;

/// 5 × 5, a short stress path to p = 0.625 MPa, q = 0.2 p, and a 4-direction probe with short
/// ramps: each run takes well under a second.
const SMALL: &str = r#"
[sample]
nx = 5
ny = 5
seed = 3

[[stages]]
kind = "isotropic"
pressure = 0.5
ramp_time = 0.25

[[stages]]
kind = "axial"
sigma1 = 0.75
ramp_time = 0.25

[probe]
directions = 4
ramp_time = 0.1
hold_time = 0.25

[recording]
particles = "relaxed"
membrane = "relaxed"
state = "relaxed"
contacts = "off"
"#;

fn table(csv: &str) -> Vec<HashMap<String, String>> {
    let mut lines = csv.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    lines
        .map(|l| {
            // The small scene's rows have no quoted fields with commas except the outcome,
            // which is the sixth column; split the rest from both ends.
            let cells: Vec<&str> = l.split(',').collect();
            let n = header.len();
            let extra = cells.len() - n;
            let mut row = Vec::with_capacity(n);
            row.extend(cells[..5].iter().map(|s| s.to_string()));
            row.push(cells[5..=5 + extra].join(","));
            row.extend(cells[6 + extra..].iter().map(|s| s.to_string()));
            header.iter().cloned().zip(row).collect()
        })
        .collect()
}

fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?} in {row:?}", row[key]))
}

#[test]
fn tradeoff_table_is_consistent_and_physical() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path();
    std::fs::write(dir.join("small.toml"), SMALL).unwrap();
    let out = polypack(
        &[
            "tradeoff",
            "small.toml",
            "--knobs",
            "steps,membrane",
            "--out",
            "t",
        ],
        dir,
    );
    let stdout = ok(&out);
    assert!(stdout.contains("| **reference** |"), "{stdout}");
    for f in [
        "tradeoff.csv",
        "tradeoff.md",
        "tradeoff.json",
        "pareto.svg",
        "pareto.png",
        "pareto-steps.svg",
        "pareto-steps.png",
    ] {
        let p = dir.join("t").join(f);
        assert!(
            std::fs::metadata(&p).is_ok_and(|m| m.len() > 0),
            "{} missing",
            p.display()
        );
    }
    let rows = table(&std::fs::read_to_string(dir.join("t/tradeoff.csv")).unwrap());
    // reference + steps ×0.5, base, ×2 + membrane ×4, base, every step.
    assert_eq!(rows.len(), 7, "{rows:?}");
    let reference = &rows[0];
    assert_eq!(reference["knob"], "reference");
    assert_eq!(num(reference, "err_envelope"), 0.0);
    assert_eq!(num(reference, "err_E"), 0.0);
    let e_ref = num(reference, "E_MPa");
    for r in &rows {
        assert_eq!(r["outcome"], "ok", "{r:?}");
        // Eq. (7) at equilibrium: the Love stress carries the applied stress. The relaxation
        // criterion (unbalanced force < 1 % of the mean contact force) bounds the residual.
        assert!(num(r, "love_residual") < 1e-2, "{r:?}");
        // The error column is what the E column says, recomputed here (E is printed to 7
        // digits, which leaves the difference good to ~1e-6 E).
        let e = num(r, "E_MPa");
        let err = (e - e_ref).abs() / e_ref;
        assert!(
            (num(r, "err_E") - err).abs() <= 1e-2 * err + 1e-5,
            "err_E {} vs recomputed {err}: {r:?}",
            num(r, "err_E")
        );
        assert!(num(r, "wall_s") > 0.0);
    }
    let by = |knob: &str, setting: &str| {
        rows.iter()
            .find(|r| r["knob"] == knob && r["setting"] == setting)
            .unwrap_or_else(|| panic!("no row {knob} {setting}"))
    };
    let steps = |r: &HashMap<String, String>| num(r, "particle_steps");
    // The membrane interval changes how often the contour is rebuilt, not the time step: the
    // same steps, to the step (the relaxation checks see the same state).
    let base = steps(by("membrane", "base"));
    for s in ["×4", "every step"] {
        let r = by("membrane", s);
        let ratio = steps(r) / base;
        assert!((ratio - 1.0).abs() < 0.05, "membrane {s}: {ratio}");
    }
    // Twice the steps per period is twice the steps per t0: the ramps and holds cost exactly
    // twice, only the relaxation's length varies.
    let ratio = steps(by("steps", "×2")) / steps(by("steps", "base"));
    assert!((1.7..2.3).contains(&ratio), "{ratio}");
    // The fastest compared run is always on the front.
    let fastest = rows
        .iter()
        .filter(|r| r["against"] == "reference" && num(r, "err_envelope") > 0.0)
        .min_by(|a, b| num(a, "wall_s").total_cmp(&num(b, "wall_s")))
        .unwrap();
    assert_eq!(fastest["pareto"], "true", "{fastest:?}");
    // And the cheapest in particle-steps is on the front of particle-steps against error; no
    // row on that front is beaten in both by another row.
    let compared: Vec<&HashMap<String, String>> = rows
        .iter()
        .filter(|r| r["against"] == "reference" && num(r, "err_envelope") > 0.0)
        .collect();
    // The plotted error is the larger of the envelope and strain errors.
    let err = |r: &HashMap<String, String>| num(r, "err_envelope").max(num(r, "err_strain"));
    let cheapest = compared
        .iter()
        .min_by(|a, b| {
            steps(a)
                .total_cmp(&steps(b))
                .then(err(a).total_cmp(&err(b)))
        })
        .unwrap();
    assert_eq!(cheapest["pareto_steps"], "true", "{cheapest:?}");
    for a in compared.iter().filter(|r| r["pareto_steps"] == "true") {
        for b in &compared {
            let beaten = steps(b) <= steps(a)
                && err(b) <= err(a)
                && (steps(b), err(b)) != (steps(a), err(a));
            assert!(!beaten, "{a:?} is on the front but {b:?} beats it");
        }
    }

    let bad = polypack(&["tradeoff", "small.toml", "--knobs", "speed"], dir);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("unknown knob \"speed\"") && err.contains("lambda, steps"),
        "{err}"
    );
}

/// max_k |c_k − c_ref,k| / max_k |c_ref,k| for the compliances c = dε/|dσ| of two envelopes
/// replayed from recordings.
fn envelope_change(a: &Envelope, reference: &Envelope) -> f64 {
    assert_eq!(a.responses.len(), reference.responses.len());
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for (x, y) in a.responses.iter().zip(&reference.responses) {
        let cx = x.d_eps.expect("relaxed") / x.d_sigma.norm();
        let cy = y.d_eps.expect("relaxed") / y.d_sigma.norm();
        worst = worst.max((cx - cy).norm());
        scale = scale.max(cy.norm());
    }
    worst / scale
}

/// The strain response of a recording: its replayed envelope and the replayed strain at each
/// relaxed stage end (ε1, ε3).
fn response(path: &Path) -> (Envelope, Vec<(f64, f64)>) {
    let a = analyse(path).expect("the recording analyses");
    let mut ends: Vec<(u32, (f64, f64))> = Vec::new();
    for s in a.states.iter().filter(|s| s.relaxed) {
        match ends.last_mut() {
            Some((stage, e)) if *stage == s.stage => *e = (s.eps1, s.eps3),
            _ => ends.push((s.stage, (s.eps1, s.eps3))),
        }
    }
    (
        a.envelope.expect("a probe"),
        ends.into_iter().map(|(_, e)| e).collect(),
    )
}

fn change(a: &(Envelope, Vec<(f64, f64)>), b: &(Envelope, Vec<(f64, f64)>)) -> f64 {
    assert_eq!(a.1.len(), b.1.len(), "the same stages relaxed");
    let strain =
        a.1.iter()
            .zip(&b.1)
            .map(|(x, y)| ((x.0 - y.0).hypot(x.1 - y.1)) / y.0.hypot(y.1))
            .fold(0.0, f64::max);
    envelope_change(&a.0, &b.0).max(strain)
}

#[test]
fn calibrated_settings_change_by_less_than_the_tolerance_when_refined() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path();
    std::fs::write(dir.join("small.toml"), SMALL).unwrap();
    let out = polypack(
        &[
            "calibrate",
            "small.toml",
            "--tolerance",
            "0.05",
            "--out",
            "cal",
        ],
        dir,
    );
    let stdout = ok(&out);
    assert!(stdout.contains("criterion met"), "{stdout}");
    let fragment = std::fs::read_to_string(dir.join("cal/calibrated.toml")).unwrap();
    let value = |key: &str| -> f64 {
        let line = fragment
            .lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("{key} in {fragment}"));
        line.split('=').nth(1).unwrap().trim().parse().unwrap()
    };
    let (lambda, steps) = (value("lambda"), value("steps_per_period"));
    // The fragment is valid scene TOML on its own (with one stage added).
    let merged = format!("{fragment}\n[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n");
    polypack::scene::Scene::from_toml_str(&merged, "<fragment>").expect("a valid fragment");

    let whole = std::fs::read_to_string(dir.join("cal/scene.toml")).unwrap();
    let scene = polypack::scene::Scene::from_toml_str(&whole, "scene.toml").unwrap();
    assert_eq!(scene.material.lambda, lambda);
    assert_eq!(scene.numerics.steps_per_period, steps);
    // The membrane is rebuilt as often per contact period as in the scene (the default interval
    // at the default steps per period).
    let interval = value("membrane_interval");
    assert_eq!(f64::from(scene.numerics.membrane_interval), interval);
    let default = polypack::scene::Numerics::default();
    assert_eq!(
        interval,
        (f64::from(default.membrane_interval) * steps / default.steps_per_period)
            .round()
            .max(1.0)
    );

    // Run the calibrated settings, λ/2 and twice the steps per period, each into a recording.
    let variants = [
        ("found", lambda, steps),
        ("half_lambda", lambda / 2.0, steps),
        ("double_steps", lambda, 2.0 * steps),
    ];
    let mut responses = Vec::new();
    for (name, l, s) in variants {
        let mut sc = scene.clone();
        sc.material.lambda = l;
        sc.numerics.steps_per_period = s;
        let file = format!("{name}.toml");
        std::fs::write(dir.join(&file), sc.resolved_toml()).unwrap();
        ok(&polypack(&["run", &file, "--out", name], dir));
        responses.push(response(&dir.join(name).join("run.mcap")));
    }
    let by_lambda = change(&responses[0], &responses[1]);
    let by_steps = change(&responses[0], &responses[2]);
    eprintln!(
        "λ = {lambda:e}, steps = {steps}: λ/2 changes {by_lambda:.4}, 2× steps {by_steps:.4}"
    );
    assert!(
        by_lambda < 0.05,
        "halving λ changes the response by {by_lambda}"
    );
    assert!(
        by_steps < 0.05,
        "doubling the steps changes it by {by_steps}"
    );

    // The speed-up against the scene's own settings is reported.
    assert!(fragment.contains("fewer particle-steps"), "{fragment}");
}
