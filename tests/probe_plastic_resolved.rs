//! The paper's plastic response at |dσ| = 10⁻⁴ p on the bundled probe scene (issue 15,
//! `docs/probe.md`, "The stage start"): its drive is kept quasistatic and monotonic up to the
//! probe — smooth 4 t0 ramps, the membrane kept across stage starts, its deviatoric load on a
//! shape that follows the sample, rebuilt only when it has moved — so the held base is at rest
//! with contacts within 10⁻⁵ of the Coulomb cap, and a probe of the paper's size slides them.
//! The checks of issue 15, on seed 3 (the scene's) and seed 4: the plastic strain in the yield
//! direction is ≥ 20 × the noise probe's |dε| and one-sided; it changes by < 10 % when the
//! probe's ramps are 4 × slower, and φ, ψ by < 10°; twice the increment gives twice the plastic
//! strain within 20 % (Eq. (8)). Measured on seed 3 with 16 directions: 1.60·10⁻⁶ at 112.5°
//! against a noise probe of 5·10⁻¹⁶, opposite 1.2·10⁻⁹, −0.2 % at 1 t0 ramps, × 2.02 at
//! 2·10⁻⁴ p. The control, the same stress state under the protocol before 2026-12-17, is
//! `tests/probe_friction_gap.rs` (no contact near the cap, a linear response).

use std::f64::consts::PI;
use std::path::Path;

use polypack::analysis::envelope::PlasticFit;
use polypack::analysis::friction::friction_counts;
use polypack::analysis::probe::envelope;
use polypack::math::Real;
use polypack::protocol::probe::{Base, Direction, run_directions};
use polypack::protocol::{Observer, Run};
use polypack::record::proto::ProbeState;
use polypack::scene::Scene;

struct Quiet;
impl Observer for Quiet {}

/// The bundled probe scene with `seed`, driven to its held base.
fn base(seed: u64) -> (Scene, Base) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/probe.toml");
    let mut scene = Scene::from_path(&path).expect("the bundled probe scene");
    scene.sample.seed = seed;
    let s = scene.with_probe_hold();
    let mut run = Run::new(&s).expect("a run");
    let summary = run.run_all(&mut Quiet).expect("the drive");
    let last = summary.stages.last().expect("stages");
    let base = Base::capture(&run, last, 8).expect("a relaxed base");
    let law = s.engine_config().contact;
    let counts = friction_counts(base.state.contacts.as_ref().expect("contacts"), &law);
    eprintln!("seed {seed}: base friction {counts:?}");
    // MARGIN_THRESHOLDS[2] = 10⁻⁵: contacts the probe can slide (measured 54 on seed 3).
    assert!(counts.below[2] >= 10, "seed {seed}: {counts:?}");
    (s, base)
}

/// Runs the directions (θ, |dσ|/p) from the base with the given probe ramp; the states of each.
fn probe(s: &Scene, base: &Base, dirs: &[(Real, Real)], ramp: Real) -> Vec<Vec<ProbeState>> {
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
    let states = run_directions(s, base, &dirs, ramp, &|_| {}).expect("the probes");
    for st in &states {
        for x in st {
            assert_eq!(
                x.outcome, "relaxed",
                "direction {}: {}",
                x.direction, x.outcome
            );
        }
    }
    states
}

/// The envelope of 8 directions 45° apart and the noise probe (index 8), creep subtracted.
fn plastic_law(s: &Scene, base: &Base, ramp: Real) -> (PlasticFit, Vec<(Real, Real)>, Real) {
    let mut dirs: Vec<(Real, Real)> = (0..8).map(|k| (Real::from(k) * PI / 4.0, 1e-4)).collect();
    dirs.push((0.0, 0.0));
    let states = probe(s, base, &dirs, ramp);
    let mut recorded = vec![base.state.clone()];
    recorded.extend(states.iter().flatten().cloned());
    // Direction 8 is the noise probe (index n): `envelope` files it there.
    let (env, _) = envelope(&recorded).expect("an envelope");
    let noise = env
        .noise
        .as_ref()
        .expect("the noise probe")
        .d_eps
        .expect("loaded")
        .norm();
    let a = env.analyse();
    let corrected = env.without_creep();
    let plastic: Vec<(Real, Real)> = corrected
        .responses
        .iter()
        .map(|r| {
            let e = r.d_eps_p.expect("unloaded");
            (r.theta, e.norm())
        })
        .collect();
    (a.plastic.expect("a plastic fit"), plastic, noise)
}

fn degrees(x: Real) -> Real {
    x.to_degrees()
}

fn angle_change(a: Real, b: Real) -> Real {
    let d = (a - b).rem_euclid(2.0 * PI);
    degrees(d.min(2.0 * PI - d))
}

#[test]
fn the_bundled_probe_resolves_a_rate_independent_plastic_part_of_degree_one() {
    for seed in [3, 4] {
        let (s, base) = base(seed);
        let (fast, by_dir, noise) = plastic_law(&s, &base, 0.25);
        let (slow, by_dir_slow, _) = plastic_law(&s, &base, 1.0);
        eprintln!(
            "seed {seed}: noise |dε| {noise:e}; |dε^p| by θ {by_dir:?}; at 1 t0 {by_dir_slow:?}\n  fast φ {:.1}° ψ {:.1}° h {:e}; slow φ {:.1}° ψ {:.1}° h {:e}",
            degrees(fast.phi),
            degrees(fast.psi),
            fast.h,
            degrees(slow.phi),
            degrees(slow.psi),
            slow.h
        );
        // The largest plastic response, its opposite, and the same direction 4 × slower.
        let (k, &(theta, largest)) = by_dir
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
            .expect("directions");
        let opposite = by_dir[(k + 4) % 8].1;
        assert!(
            largest > 20.0 * noise,
            "seed {seed}: {largest:e} against noise {noise:e}"
        );
        assert!(
            opposite < largest / 20.0,
            "seed {seed}: opposite {opposite:e}, {largest:e}"
        );
        let slower = by_dir_slow[k].1;
        assert!(
            (slower / largest - 1.0).abs() < 0.1,
            "seed {seed}: {largest:e} at 0.25 t0, {slower:e} at 1 t0"
        );
        assert!(
            angle_change(fast.phi, slow.phi) < 10.0,
            "seed {seed}: φ moved"
        );
        assert!(
            angle_change(fast.psi, slow.psi) < 10.0,
            "seed {seed}: ψ moved"
        );

        // Eq. (8): twice the increment in the yield direction, twice the plastic strain.
        let st = probe(&s, &base, &[(theta, 1e-4), (theta, 2e-4), (0.0, 0.0)], 0.25);
        let creep = (st[2][1].d_eps1, st[2][1].d_eps3);
        let p = |k: usize| {
            let u = &st[k][1];
            (u.d_eps1 - creep.0).hypot(u.d_eps3 - creep.1)
        };
        let ratio = p(1) / p(0);
        eprintln!(
            "seed {seed}: 2 × |dσ| at θ = {:.1}° gives {ratio} × dε^p",
            degrees(theta)
        );
        assert!(
            (ratio - 2.0).abs() < 0.4,
            "seed {seed}: 2 × |dσ| gives {ratio} ×"
        );
    }
}
