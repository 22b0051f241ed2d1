//! Without external forces the contact forces are equal and opposite and act at one point, so
//! total linear momentum is conserved to round-off and angular momentum to the integrator's
//! accuracy.

mod common;

use common::{compressed_sample, config};
use polypack::dynamics::{Engine, IntegratorKind, Particles, Unloaded};
use polypack::math::{Real, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn shaken(seed: u64) -> Particles {
    let mut p = compressed_sample(6, 6, seed, 0.995);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for k in 0..p.len() {
        p.velocity[k] = Vector::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
        p.omega[k] = rng.random_range(-0.1..0.1);
    }
    p
}

/// Relative drift of (linear, angular) momentum after `steps` steps.
fn drift(integrator: IntegratorKind, spp: Real, duration: Real) -> (Real, Real) {
    let p = shaken(3);
    let (l0, a0) = (p.linear_momentum(), p.angular_momentum());
    let scale_l: Real = (0..p.len()).map(|k| p.mass[k] * p.velocity[k].norm()).sum();
    let scale_a: Real = (0..p.len())
        .map(|k| {
            p.mass[k] * p.position[k].coords.norm() * p.velocity[k].norm()
                + p.inertia[k] * p.omega[k].abs()
        })
        .sum();
    // γ = 0: the dashpot's force jumps when a contact opens with v_n ≠ 0, a first-order event
    // for any integrator that would hide the method's order (with γ = 0.1 Gear shows 1.4).
    let mut cfg = config(integrator, spp);
    cfg.contact.gamma = 0.0;
    let mut e = Engine::new(p, cfg);
    let steps = (duration / e.dt()).round() as u64;
    e.run(steps, &mut Unloaded).expect("a stable run");
    assert!(
        e.contacts().len() > 30,
        "the packing fell apart: {} contacts",
        e.contacts().len()
    );
    let (l1, a1) = (
        e.particles.linear_momentum(),
        e.particles.angular_momentum(),
    );
    ((l1 - l0).norm() / scale_l, (a1 - a0).abs() / scale_a)
}

#[test]
fn linear_momentum_to_round_off_and_angular_momentum_at_the_integrators_order() {
    // Two characteristic periods: long enough for many collisions, short enough that the
    // unconfined packing has not flown apart.
    let duration = 2.0 * polypack::contact::law::ContactParameters::default().lambda;
    for integrator in IntegratorKind::ALL {
        let (dl, da1) = drift(integrator, 10.0, duration);
        let (dl2, da2) = drift(integrator, 20.0, duration);
        let (_, da3) = drift(integrator, 40.0, duration);
        eprintln!(
            "{integrator}: linear drift {dl:.2e} / {dl2:.2e}; angular drift at spp 10, 20, 40: \
             {da1:.2e}, {da2:.2e}, {da3:.2e}"
        );
        assert!(
            dl < 1e-13 && dl2 < 1e-13,
            "{integrator}: linear momentum drifted by {dl:e}"
        );
        if da1.max(da2).max(da3) < 1e-12 {
            // Velocity Verlet conserves the angular momentum of pair forces exactly (it updates
            // every momentum with the same equal-and-opposite impulses): round-off is all.
            continue;
        }
        assert!(
            da2 < da1 && da3 < da2,
            "{integrator}: angular momentum error does not shrink"
        );
        let order = (da1 / da3).log2() / 2.0;
        assert!(
            order > 1.5,
            "{integrator}: angular momentum converges at order {order:.2}"
        );
    }
}
