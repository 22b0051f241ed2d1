//! The energy-growth check does not fire on the bookkeeping of a run's first steps, while an
//! unstable time step is still stopped with the engine's clear message.
//!
//! Seed 1's 10 × 10 tiling, compressed to 0.2 MPa with Table I's defaults, once stopped at
//! step 4 with "energy grew by 2.187e-12 (1.00 of the energy scale 2.193e-12)": one needle-shaped
//! contact at the chord floor held ½δ² = 8a for one step while the packing held 2e-15.

use polypack::dynamics::engine::ENERGY_GROWTH_STEPS;
use polypack::protocol::{Observer, Run, StageOutcome};
use polypack::scene::Scene;

/// Remembers the largest relative residual of the ledger over the first steps.
#[derive(Default)]
struct FirstSteps {
    worst: f64,
    worst_step: u64,
}

impl Observer for FirstSteps {
    fn step(&mut self, run: &Run<'_>) {
        let step = run.engine.step_count();
        let rel = run.engine.ledger().relative_residual();
        if step <= 20 && rel > self.worst {
            self.worst = rel;
            self.worst_step = step;
        }
    }
}

#[test]
fn seed_1_isotropic_compression_passes_its_first_steps() {
    // The stage is cut short (relaxation max_time 0.2 t0): the false alarm came at step 4 of
    // the ramp of 1 t0 (1250 steps), and the ramp is what the test needs.
    let scene = Scene::from_toml_str(
        "[sample]\nseed = 1\n[numerics.relaxation]\nmax_time = 0.2\n\
         [[stages]]\nkind = \"isotropic\"\npressure = 0.2\n",
        "<seed 1>",
    )
    .expect("a valid scene");
    let mut run = Run::new(&scene).expect("a sample");
    let mut seen = FirstSteps::default();
    let summary = run
        .run_all(&mut seen)
        .unwrap_or_else(|e| panic!("no numerical trouble: {e:#}"));
    eprintln!(
        "largest relative residual in the first 20 steps: {:.3} at step {}; outcome {:?}",
        seen.worst, seen.worst_step, summary.stages[0].outcome
    );
    // The first steps still read above the bound of ½ (the ledger is unchanged): what changed
    // is that a step or two of it does not stop the run.
    assert!(
        seen.worst > 0.5,
        "the first steps this test guards read {}",
        seen.worst
    );
    assert!(!matches!(
        summary.stages[0].outcome,
        StageOutcome::Failed { .. }
    ));
    let l = &summary.stages[0].end.ledger;
    assert!(
        l.relative_residual().abs() < 0.1,
        "ledger at the end: {}",
        l.relative_residual()
    );
}

#[test]
fn an_unstable_time_step_under_load_is_stopped_within_a_few_steps_of_growth() {
    // Four times Verlet's rough limit: the energy check (or the NaN / overlap checks) must stop
    // the run early, with the clear message, not at the stage's end.
    for integrator in ["gear5", "verlet"] {
        let scene = Scene::from_toml_str(
            &format!(
                "[sample]\nnx = 5\nny = 5\nseed = 1\n[numerics]\nintegrator = \"{integrator}\"\n\
                 steps_per_period = 0.5\n[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n\
                 ramp_time = 0.2\n"
            ),
            "<unstable>",
        )
        .expect("a valid scene");
        let mut run = Run::new(&scene).expect("a sample");
        struct Quiet;
        impl Observer for Quiet {}
        let err = run
            .run_all(&mut Quiet)
            .expect_err("a time step of 2λ must not run quietly");
        let msg = format!("{:#}", anyhow::Error::from(err));
        eprintln!("{integrator}: {msg}");
        assert!(msg.contains("steps_per_period"), "{msg}");
        let step = run.engine.step_count();
        assert!(
            step < 200,
            "stopped only at step {step} (the check waits {ENERGY_GROWTH_STEPS} steps)"
        );
    }
}
