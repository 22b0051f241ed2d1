//! Two rectangles in a frictionless head-on collision: the contact law of Eq. (4) reduces to a
//! linear spring–dashpot (δ is the overlap depth, k_n = 1), so the restitution coefficient has a
//! closed form; without damping the kinetic energy must come back, up to the integrator's error.

mod common;

use common::rectangle;
use polypack::contact::law::ContactParameters;
use polypack::dynamics::{Engine, EngineConfig, IntegratorKind, Particles, Unloaded};
use polypack::math::{Point, Real, Vector};

/// Restitution of λ² m* ÿ + λγ m* ẏ + y = 0 over one contact (from y = 0 back to y = 0):
/// e = exp(−π ζ/√(1 − ζ²)) with damping ratio ζ = γ √m* / 2.
fn closed_form_restitution(gamma: Real, m_eff: Real) -> Real {
    let z = gamma * m_eff.sqrt() / 2.0;
    (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp()
}

/// A unit square hits a 1 × 2 rectangle (taller, so the contact line is the square's full
/// side and δ equals the overlap depth exactly). Returns (relative speed after / before,
/// kinetic energy after / before, reduced mass).
fn collide(
    gamma: Real,
    integrator: IntegratorKind,
    steps_per_period: Real,
    gap: Real,
) -> (Real, Real, Real) {
    let mut p = Particles::new();
    let a = p.push(rectangle(1.0, 1.0), Point::new(0.0, 0.0), 0.0);
    let b = p.push(rectangle(1.0, 2.0), Point::new(1.0 + gap, 0.0), 0.0);
    let v0 = 1.0;
    p.velocity[a] = Vector::new(v0, 0.0);
    let m_eff = 1.0 / (1.0 / p.mass[a] + 1.0 / p.mass[b]);
    let config = EngineConfig {
        contact: ContactParameters {
            gamma,
            mu: 0.0,
            ..ContactParameters::default()
        },
        integrator,
        steps_per_period,
        ..EngineConfig::default()
    };
    let ke = |p: &Particles| {
        (0..2)
            .map(|k| 0.5 * p.mass[k] * p.velocity[k].norm_squared())
            .sum::<Real>()
    };
    let ke0 = ke(&p);
    let mut e = Engine::new(p, config);
    let mut touched = false;
    for _ in 0..1_000_000 {
        e.step(&mut Unloaded).expect("a stable collision");
        let in_contact = !e.contacts().is_empty();
        touched |= in_contact;
        if touched && !in_contact {
            break;
        }
    }
    assert!(touched, "the bodies never met");
    assert!(e.contacts().is_empty(), "the bodies never separated");
    let p = &e.particles;
    let v_rel = p.velocity[a].x - p.velocity[b].x;
    (-v_rel / v0, ke(p) / ke0, m_eff)
}

#[test]
fn restitution_matches_linear_spring_dashpot_within_one_percent() {
    for integrator in IntegratorKind::ALL {
        for gamma in [0.1, 0.5, 1.0, 2.0] {
            let (e, _, m_eff) = collide(gamma, integrator, 100.0, 1e-4);
            let expected = closed_form_restitution(gamma, m_eff);
            let rel = (e - expected).abs() / expected;
            eprintln!(
                "{integrator} γ = {gamma}: e = {e:.6}, closed form {expected:.6}, rel. error {rel:.2e}"
            );
            assert!(
                rel < 0.01,
                "{integrator} γ = {gamma}: e = {e} vs {expected}"
            );
        }
    }
}

/// Mean of |ΔE/E| over contact onsets spread across one time step: where in its step the
/// contact starts changes the error of that step (the force has a kink there), and the mean over
/// the phase is the quantity that converges at the method's order.
fn mean_energy_error(integrator: IntegratorKind, steps_per_period: Real) -> Real {
    let lambda = ContactParameters::default().lambda;
    let dt = lambda / steps_per_period;
    let phases = 16;
    (0..phases)
        .map(|k| {
            let gap = 1e-4 + dt * (k as Real + 0.5) / phases as Real;
            (collide(0.0, integrator, steps_per_period, gap).1 - 1.0).abs()
        })
        .sum::<Real>()
        / phases as Real
}

#[test]
fn elastic_collision_returns_the_energy_at_the_integrators_order() {
    let spps = [10.0, 20.0, 40.0, 80.0];
    for integrator in IntegratorKind::ALL {
        let errors: Vec<Real> = spps
            .iter()
            .map(|&spp| mean_energy_error(integrator, spp))
            .collect();
        let orders: Vec<Real> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        let shown: Vec<String> = errors.iter().map(|e| format!("{e:.3e}")).collect();
        eprintln!(
            "{integrator}: mean |ΔE/E| at steps_per_period {spps:?} = {shown:?}, observed orders {orders:.2?}"
        );
        for (k, w) in errors.windows(2).enumerate() {
            assert!(
                w[1] < w[0],
                "{integrator}: energy error did not shrink from spp {} to {}",
                spps[k],
                spps[k + 1]
            );
        }
        let mean_order = orders.iter().sum::<Real>() / orders.len() as Real;
        // The force switches on with a kink (δ = 0 at the first touch, slope 1 after it), which
        // bounds any method's observed order over a collision; Verlet must show its 2.
        assert!(
            mean_order > 1.7,
            "{integrator}: observed order {mean_order:.2}"
        );
    }
}
