//! Where the plastic strain of a small probe goes (issue 15, `docs/probe.md`). On the bundled
//! probe scene's stress state (seed 3, p = 1 MPa, q = 0.5 p) driven by the protocol of every
//! result before 2026-12-17 — linear 1 t0 ramps, the default `[numerics]`: the membrane rebuilt
//! every 200 steps and at every stage start, its deviatoric load on the shape of the last build —
//! the relaxed, held base state has no contact within
//! 10⁻⁴ of the Coulomb cap, so a probe of |dσ| = 10⁻⁴ p (the paper's) slides nothing and its
//! load–unload cycle is linear: the remaining strain dε^p(θ) is odd in dσ (dε^p(θ + π) =
//! −dε^p(θ), a residue of the relaxation, not plasticity). A probe of 10⁻² p reaches contacts
//! that were within 10⁻² of the cap, and its plastic strain is one-sided: large in the loading
//! directions, near zero in the opposite ones, as Eq. (8) and the paper's Fig. 6 have it.

use std::path::Path;

use polypack::analysis::friction::friction_counts;
use polypack::math::Real;
use polypack::protocol::probe::{Base, directions, run_directions};
use polypack::protocol::{Observer, Run};
use polypack::scene::Scene;

struct Quiet;
impl Observer for Quiet {}

/// dε^p of direction k, from its unloaded state.
fn plastic(states: &[Vec<polypack::record::proto::ProbeState>], k: usize) -> (Real, Real) {
    let u = &states[k][1];
    assert_eq!(
        u.outcome, "relaxed",
        "direction {k} unloaded: {}",
        u.outcome
    );
    (u.d_eps1, u.d_eps3)
}

#[test]
fn small_probes_are_elastic_from_a_relaxed_base_and_larger_ones_plastic() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/probe.toml");
    let mut scene = Scene::from_path(&path).expect("the bundled probe scene");
    // The earlier protocol (the bundled scene's own resolves the plastic part:
    // tests/probe_plastic_resolved.rs).
    scene.numerics = polypack::scene::Numerics::default();
    for stage in &mut scene.stages {
        stage.ramp_time = 1.0;
    }
    let probe = scene.probe.as_mut().expect("a probe");
    // 8 directions 45° apart (the bundled scene has 16): opposite pairs k, k + 4.
    probe.directions = 8;
    let probe = probe.clone();
    let s = scene.with_probe_hold();
    let mut run = Run::new(&s).expect("a run");
    let summary = run.run_all(&mut Quiet).expect("the drive");
    let last = summary.stages.last().expect("stages");
    let base = Base::capture(&run, last, probe.directions).expect("a relaxed base");
    let law = s.engine_config().contact;
    let counts = friction_counts(base.state.contacts.as_ref().expect("contacts"), &law);
    eprintln!("base friction: {counts:?}");
    // The friction gap: nothing within the probe's reach of the cap, something within 10⁻².
    assert_eq!(counts.near_cap, 0, "{counts:?}");
    assert!(counts.below[5] > 10, "{counts:?}");

    let (p, _) = base.pq();
    let mut response = Vec::new();
    for magnitude in [1e-4, 1e-2] {
        let dirs = directions(
            &polypack::scene::Probe {
                magnitude,
                ..probe.clone()
            },
            p,
        );
        let states = run_directions(&s, &base, &dirs, probe.ramp_time, &|_| {}).expect("probes");
        response.push(states);
    }
    let norm = |(a, b): (Real, Real)| a.hypot(b);
    // 10⁻⁴ p: dε^p(θ) + dε^p(θ + π) vanishes against either (linear), for every pair.
    let small = &response[0];
    for k in 0..4 {
        let (a, b) = (plastic(small, k), plastic(small, k + 4));
        let even = norm((a.0 + b.0, a.1 + b.1)) / 2.0;
        let odd = norm((a.0 - b.0, a.1 - b.1)) / 2.0;
        eprintln!("1e-4 p, θ = {}°: even {even:.3e}, odd {odd:.3e}", 45 * k);
        assert!(
            odd > 0.0 && even < 1e-3 * odd,
            "pair {k}: even {even:e}, odd {odd:e}"
        );
    }
    // 10⁻² p: the largest plastic strain is one-sided, ≥ 20 times that of the opposite
    // direction, and ≥ 20 times the 10⁻⁴ p residue scaled up linearly (× 100): not linear.
    let large = &response[1];
    let (k, top) = (0..8)
        .map(|k| (k, norm(plastic(large, k))))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("directions");
    let opposite = norm(plastic(large, (k + 4) % 8));
    let residue = norm(plastic(small, k)) * 100.0;
    eprintln!(
        "1e-2 p: largest |dε^p| {top:.3e} at θ = {}°, opposite {opposite:.3e}, 1e-4 residue ×100 {residue:.3e}",
        45 * k
    );
    assert!(top >= 20.0 * opposite, "{top:e} vs opposite {opposite:e}");
    assert!(
        top >= 20.0 * residue,
        "{top:e} vs scaled residue {residue:e}"
    );
}
