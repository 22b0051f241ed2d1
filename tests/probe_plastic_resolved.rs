//! The paper's plastic response at |dσ| = 10⁻⁴ p, resolved once nothing rings the packing between
//! the drive and the probe (issue 15, `docs/probe.md`): smooth ramps, a 4 t0 drive, the membrane
//! kept across stage starts and rebuilt only when it has moved. Seed 3 at p = 1 MPa, q = 0.1 p,
//! where the held base is at rest (the noise probe moves 3·10⁻¹⁰; at q = 0.5 p the same protocol
//! leaves a creeping base, see `docs/probe.md`). Measured: the plastic strain in the yield
//! direction (90°) is 250 × the noise probe's |dε|, its opposite 30 × smaller, and twice the
//! increment gives 2.01 × the plastic strain (Eq. (8): homogeneous of degree 1). The control is
//! the same scene with the membrane rebuilt at every stage start, as every run before
//! 2026-12-17 did: the rebuild at the hold's start rings the base, none of the 32 contacts within
//! 10⁻⁵ of the cap is left there, and the plastic part falls to 0.29 of the kept one (it does not
//! vanish: margins just above 10⁻⁵ are still within a 10⁻⁴ p probe's reach).

use std::f64::consts::PI;

use polypack::analysis::friction::friction_counts;
use polypack::math::Real;
use polypack::protocol::probe::{Base, Direction, run_directions};
use polypack::protocol::{Observer, Run};
use polypack::record::proto::ProbeState;
use polypack::scene::Scene;

struct Quiet;
impl Observer for Quiet {}

fn scene(at_stage_start: &str) -> Scene {
    let text = format!(
        r#"
[sample]
nx = 10
ny = 10
seed = 3

[numerics]
ramp = "smooth"
membrane_interval = 1000000
membrane_at_stage_start = "{at_stage_start}"

[[stages]]
kind = "isotropic"
pressure = 0.9
ramp_time = 4.0

[[stages]]
kind = "axial"
sigma1 = 1.1
ramp_time = 4.0

[probe]
directions = 16
magnitude = 1e-4
ramp_time = 0.25
hold_time = 1.0
"#
    );
    Scene::from_toml_str(&text, "<test>").expect("a valid scene")
}

/// The held base's contacts within 10⁻⁵ of the Coulomb cap, and (dε1, dε3) of the unloaded
/// state of each direction (θ, |dσ|/p).
fn probe(at_stage_start: &str, dirs: &[(Real, Real)]) -> (usize, Vec<(Real, Real)>) {
    let s = scene(at_stage_start).with_probe_hold();
    let mut run = Run::new(&s).expect("a run");
    let summary = run.run_all(&mut Quiet).expect("the drive");
    let last = summary.stages.last().expect("stages");
    let base = Base::capture(&run, last, 16).expect("a relaxed base");
    let law = s.engine_config().contact;
    let counts = friction_counts(base.state.contacts.as_ref().expect("contacts"), &law);
    eprintln!("{at_stage_start}: base friction {counts:?}");
    // MARGIN_THRESHOLDS[2] = 10⁻⁵.
    let on_cap = counts.below[2];
    let (p, _) = base.pq();
    let dirs: Vec<Direction> = dirs
        .iter()
        .enumerate()
        .map(|(k, &(theta, m))| Direction {
            index: k as u32,
            theta,
            magnitude: m * p,
        })
        .collect();
    let states = run_directions(&s, &base, &dirs, 0.25, &|_| {}).expect("the probes");
    let plastic = states
        .iter()
        .map(|st: &Vec<ProbeState>| {
            let u = &st[1];
            assert_eq!(
                u.outcome, "relaxed",
                "direction {}: {}",
                u.direction, u.outcome
            );
            (u.d_eps1, u.d_eps3)
        })
        .collect();
    (on_cap, plastic)
}

fn norm(a: (Real, Real)) -> Real {
    a.0.hypot(a.1)
}

fn minus(a: (Real, Real), b: (Real, Real)) -> (Real, Real) {
    (a.0 - b.0, a.1 - b.1)
}

#[test]
fn a_small_probe_is_plastic_from_a_base_nothing_has_rung() {
    let up = PI / 2.0;
    let (on_cap, r) = probe(
        "keep",
        &[(up, 1e-4), (up + PI, 1e-4), (up, 2e-4), (0.0, 0.0)],
    );
    let creep = r[3];
    let (yield_dir, opposite, double) =
        (minus(r[0], creep), minus(r[1], creep), minus(r[2], creep));
    eprintln!("creep {creep:?}; 90°: {yield_dir:?}; 270°: {opposite:?}; 90° at 2e-4: {double:?}");
    // At rest: the noise probe barely moves.
    assert!(norm(creep) < 1e-8, "the base creeps {creep:?}");
    // Plastic, one-sided, and far above the noise (the check of issue 15: ≥ 20 ×).
    assert!(
        norm(yield_dir) > 20.0 * norm(creep).max(1e-10),
        "{yield_dir:?}"
    );
    assert!(
        norm(opposite) < norm(yield_dir) / 10.0,
        "{opposite:?} vs {yield_dir:?}"
    );
    // Eq. (8): twice the increment, twice the plastic strain (within 20 %).
    let ratio = norm(double) / norm(yield_dir);
    assert!((ratio - 2.0).abs() < 0.4, "2 × |dσ| gives {ratio} × dε^p");

    // The held base keeps contacts on the cap (measured 32 within 10⁻⁵).
    assert!(on_cap >= 10, "{on_cap} contacts within 1e-5 of the cap");

    // The control: the rebuild at the hold's start takes the contacts off the cap, and with them
    // most of the plastic part (measured 0 within 10⁻⁵, and 0.29 of it).
    let (rung_on_cap, c) = probe("rebuild", &[(up, 1e-4), (0.0, 0.0)]);
    let rung = minus(c[0], c[1]);
    eprintln!("rebuild: 90°: {rung:?}");
    assert_eq!(
        rung_on_cap, 0,
        "the stage-start rebuild leaves contacts on the cap"
    );
    assert!(
        norm(rung) < 0.5 * norm(yield_dir),
        "with the stage-start rebuild the plastic part is {rung:?}, without {yield_dir:?}"
    );
}
