//! A step keeps of each contact only what the step needs; `Engine::contacts` computes the full
//! contacts again from the evaluation's state when that evaluation did not keep them. The two
//! must be the same to the last bit: an engine asked for its contacts at every step (so that it
//! keeps them) and one asked only now and then (so that it computes them again) give the same
//! contacts, bit for bit, with friction (tangential springs carried over steps) and through
//! neighbour-list rebuilds; and being asked does not change the trajectory.

mod common;

use common::{Confinement, compressed_sample, config, state_bits};
use polypack::dynamics::{Engine, IntegratorKind};
use polypack::math::{Point, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn engine(integrator: IntegratorKind) -> (Engine, Confinement) {
    let side = 12;
    let mut p = compressed_sample(side, side, 3, 0.997);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for v in &mut p.velocity {
        *v = Vector::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
    }
    let confine = Confinement {
        centre: Point::new(side as f64 / 2.0, side as f64 / 2.0),
        g: 1e-3,
    };
    (Engine::new(p, config(integrator, 20.0)), confine)
}

#[test]
fn contacts_computed_again_are_the_kept_ones_bit_for_bit() {
    for integrator in IntegratorKind::ALL {
        let (mut every, mut confine_every) = engine(integrator);
        let (mut sometimes, mut confine_sometimes) = engine(integrator);
        assert!(
            every.config.contact.has_friction(),
            "the springs' history must be part of what is computed again"
        );
        let mut compared = 0;
        for step in 1..=600u64 {
            every.step(&mut confine_every).expect("a stable run");
            sometimes
                .step(&mut confine_sometimes)
                .expect("a stable run");
            let kept = format!("{:?}", every.contacts());
            if step % 37 == 0 {
                let again = format!("{:?}", sometimes.contacts());
                assert_eq!(kept, again, "{integrator}: contacts differ at step {step}");
                assert!(!every.contacts().is_empty());
                compared += 1;
            }
        }
        assert!(compared >= 16);
        assert!(
            every.neighbour_rebuilds() > 2,
            "{integrator}: the run should rebuild its neighbour list ({} rebuilds)",
            every.neighbour_rebuilds()
        );
        assert_eq!(
            state_bits(&every),
            state_bits(&sometimes),
            "{integrator}: asking for the contacts changed the trajectory"
        );
        assert_eq!(
            format!("{:?}", every.snapshot()),
            format!("{:?}", sometimes.snapshot()),
            "{integrator}: the snapshots' histories differ"
        );
    }
}
