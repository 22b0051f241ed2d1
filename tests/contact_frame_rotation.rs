//! The tangential spring lives in the contact frame: when the pair turns rigidly, the contact
//! frame turns with it, ξ keeps its value and the spring force turns with t̂.

mod common;

use common::rectangle;
use polypack::contact::law::ContactParameters;
use polypack::dynamics::{Engine, EngineConfig, Particles, Unloaded};
use polypack::math::{Point, Real, Vector};

#[test]
fn xi_follows_a_rotating_contact_frame() {
    let mut p = Particles::new();
    let a = p.push(rectangle(1.0, 1.0), Point::new(0.0, 0.0), 0.0);
    let b = p.push(rectangle(1.0, 2.0), Point::new(1.0 - 0.004, 0.0), 0.0);
    // Both kinematic: the test prescribes their motion.
    p.fix(a);
    p.fix(b);
    let config = EngineConfig {
        contact: ContactParameters {
            mu: 10.0,
            ..ContactParameters::default()
        },
        // Prescribed motion does work the ledger cannot see: no energy check here.
        max_energy_residual: Real::INFINITY,
        ..EngineConfig::default()
    };
    let mut e = Engine::new(p, config);
    let dt = e.dt();
    // 1. Shear: b slides along +y relative to a, loading the spring (far below the cap).
    let shear_speed = 0.2;
    e.particles.velocity[b] = Vector::new(0.0, shear_speed);
    for _ in 0..50 {
        e.step(&mut Unloaded).unwrap();
    }
    e.particles.velocity[b] = Vector::zeros();
    e.step(&mut Unloaded).unwrap();
    let c0 = e.contacts()[0];
    let xi0 = c0.history.xi;
    assert!(xi0.abs() > 1e-6, "the shear did not load the spring");
    let tangential0 = c0.overlap.tangent * c0.force.tangential;

    // 2. Turn the pair rigidly by a quarter turn about a's centroid.
    let omega = 20.0;
    let centre = e.particles.position[a];
    let steps = ((std::f64::consts::FRAC_PI_2 / omega) / dt).round() as usize;
    for _ in 0..steps {
        for k in [a, b] {
            let r = e.particles.position[k] - centre;
            e.particles.velocity[k] = Vector::new(-omega * r.y, omega * r.x);
            e.particles.omega[k] = omega;
        }
        e.step(&mut Unloaded).unwrap();
    }
    let turned: Real = e.particles.angle[a];
    let c1 = e.contacts()[0];
    let xi1 = c1.history.xi;
    eprintln!("turned by {turned:.4} rad: ξ {xi0:.6e} → {xi1:.6e}");
    assert!((turned - std::f64::consts::FRAC_PI_2).abs() < omega * dt);
    // The driver sets velocities from the positions at the start of each step while the law
    // sees the predicted ones, which leaves a relative velocity ω²(x_a − x_b)dt per step; its
    // tangential part is ω² |(x_a − x_b)·t̂| dt. Over the quarter turn that bounds the change
    // of ξ (measured: 5.0e-7 against a bound of 1.0e-6); a spring that did not follow the frame
    // would instead lose its tangential force direction, checked below.
    let sep = e.particles.position[a] - e.particles.position[b];
    let driver_bound =
        2.0 * omega * omega * sep.dot(&c1.overlap.tangent).abs() * dt * (steps as Real * dt);
    eprintln!(
        "|Δξ| = {:.3e}, driver bound {driver_bound:.3e}",
        (xi1 - xi0).abs()
    );
    assert!(
        (xi1 - xi0).abs() <= driver_bound,
        "ξ changed under a rigid rotation: {xi0} → {xi1}"
    );
    // The spring force turned with the frame: rotate the initial one by the angle turned.
    let tangential1 = c1.overlap.tangent * c1.force.tangential;
    let (s, co) = turned.sin_cos();
    let rotated0 = Vector::new(
        co * tangential0.x - s * tangential0.y,
        s * tangential0.x + co * tangential0.y,
    );
    let misalignment =
        (rotated0.x * tangential1.y - rotated0.y * tangential1.x).atan2(rotated0.dot(&tangential1));
    eprintln!("tangential force turned with the frame to within {misalignment:.2e} rad");
    assert!(
        misalignment.abs() < 1e-3,
        "tangential force {tangential1} is not the initial {tangential0} turned by {turned}"
    );
    assert!(c1.overlap.normal.dot(&tangential1).abs() < 1e-12 * tangential1.norm());
}
