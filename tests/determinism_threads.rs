//! The same sample and seed give bit-identical states after 10⁴ steps with 1 and 2 threads, and
//! a sample large enough to split into many work items of each parallel phase (contacts, force
//! sums, world vertices) gives the same bits with 1, 2 and 3 threads.

mod common;

use common::{Confinement, compressed_sample, config, state_bits};
use polypack::dynamics::{Engine, IntegratorKind};
use polypack::math::Point;
use polypack::math::Vector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn run(threads: usize, integrator: IntegratorKind) -> Vec<u64> {
    run_sample(threads, integrator, 10, 10_000)
}

fn run_sample(threads: usize, integrator: IntegratorKind, side: u32, steps: u64) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut p = compressed_sample(side, side, 1, 0.997);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for v in &mut p.velocity {
            *v = Vector::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
        }
        let mut e = Engine::new(p, config(integrator, 20.0));
        let mut confine = Confinement {
            centre: Point::new(side as f64 / 2.0, side as f64 / 2.0),
            g: 1e-3,
        };
        e.run(steps, &mut confine).expect("a stable run");
        assert!(
            e.contacts().len() as u32 > 3 * side * side / 2,
            "the packing fell apart"
        );
        let (forces, torques) = e.net_forces();
        let mut bits = state_bits(&e);
        for (f, t) in forces.iter().zip(torques) {
            bits.extend([f.x.to_bits(), f.y.to_bits(), t.to_bits()]);
        }
        bits
    })
}

#[test]
fn bit_identical_with_one_and_two_threads() {
    for integrator in IntegratorKind::ALL {
        assert_same_bits(&run(1, integrator), &run(2, integrator), integrator.name());
    }
}

fn assert_same_bits(one: &[u64], other: &[u64], what: &str) {
    assert_eq!(one.len(), other.len(), "{what}: different lengths");
    let first = one.iter().zip(other).position(|(a, b)| a != b);
    assert!(first.is_none(), "{what}: states differ at word {first:?}");
}

#[test]
fn bit_identical_with_one_two_and_three_threads_on_a_large_sample() {
    // 40 × 40: 1600 particles in 7 blocks of the per-particle loops, ~4800 candidate pairs in
    // ~19 chunks of the contact phase.
    let one = run_sample(1, IntegratorKind::Gear5, 40, 300);
    for threads in [2, 3] {
        let other = run_sample(threads, IntegratorKind::Gear5, 40, 300);
        assert_same_bits(&one, &other, &format!("{threads} threads"));
    }
}
