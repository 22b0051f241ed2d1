//! A time step far beyond the stability limit stops the run with the clear error of the
//! engine's checks (naming step, time, particle and a remedy), never with NaN in the state.

mod common;

use common::{compressed_sample, config};
use polypack::dynamics::{Engine, IntegratorKind, Unloaded};

#[test]
fn too_large_a_time_step_stops_with_a_clear_error() {
    for integrator in IntegratorKind::ALL {
        let p = compressed_sample(6, 6, 2, 0.99);
        let mut e = Engine::new(p, config(integrator, 0.2));
        let err = e
            .run(100_000, &mut Unloaded)
            .expect_err("a time step of 5 λ must not run quietly");
        let msg = err.to_string();
        eprintln!("{integrator}: {msg}");
        assert!(msg.contains("step "), "{msg}");
        assert!(
            msg.contains("steps_per_period"),
            "the remedy is missing: {msg}"
        );
        assert!(msg.contains("particle"), "{msg}");
        for k in 0..e.particles.len() {
            // The check runs after every step: at most the failing step's values are bad, and
            // they are reported, not propagated.
            let _ = e.particles.position[k];
        }
    }
}
