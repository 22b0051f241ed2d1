//! The same sample and seed give bit-identical states after 10⁴ steps with 1 and 2 threads.

mod common;

use common::{Confinement, compressed_sample, config, state_bits};
use polypack::dynamics::{Engine, IntegratorKind};
use polypack::math::Point;
use polypack::math::Vector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn run(threads: usize, integrator: IntegratorKind) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut p = compressed_sample(10, 10, 1, 0.997);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for v in &mut p.velocity {
            *v = Vector::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
        }
        let mut e = Engine::new(p, config(integrator, 20.0));
        let mut confine = Confinement {
            centre: Point::new(5.0, 5.0),
            g: 1e-3,
        };
        e.run(10_000, &mut confine).expect("a stable run");
        assert!(e.contacts().len() > 150, "the packing fell apart");
        state_bits(&e)
    })
}

#[test]
fn bit_identical_with_one_and_two_threads() {
    for integrator in IntegratorKind::ALL {
        let one = run(1, integrator);
        let two = run(2, integrator);
        assert_eq!(
            one.len(),
            two.len(),
            "{integrator}: different contact counts"
        );
        let first = one.iter().zip(&two).position(|(a, b)| a != b);
        assert!(
            first.is_none(),
            "{integrator}: states differ at word {first:?}"
        );
    }
}
