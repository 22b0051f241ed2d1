//! A relaxed state is at rest, not at a turning point of an oscillation (docs/membrane.md, "The
//! relaxed check at a turning point").
//!
//! A fast ramp rings the sample in its breathing mode, whose period grows with the sample's
//! size. The kinetic energy of a standing oscillation vanishes twice a period, when every
//! particle turns, and the relaxation check, which samples it every `check_interval` steps, can
//! land there: the kinetic energy is below its tolerance while the oscillation's energy, all
//! elastic for that moment, is far above it. The Love–Weber stress sees that other half: at the
//! turning point it is off the applied stress by the oscillation's amplitude. With
//! `numerics.relaxation.stress_tolerance` the check also asks the stress to agree, and a state it
//! calls relaxed stays at rest over the periods that follow. Without it (the default) the same run
//! is called relaxed at a turning point, and the periods after it carry far more kinetic energy
//! than the tolerance.

use polypack::math::Real;
use polypack::protocol::{Observer, Run, StageOutcome};
use polypack::scene::Scene;

/// A 24 × 24 sample compressed isotropically to 0.5 MPa over 0.1 t0 (a ramp shorter than a few
/// breathing periods, which rings it), relaxed; then the same stress held for `hold` t0 with the
/// membrane kept, so that the hold is no event for the packing.
fn scene(stress_tolerance: Option<Real>, hold: Real) -> Scene {
    let stress = stress_tolerance.map_or(String::new(), |x| format!("stress_tolerance = {x:e}"));
    let text = format!(
        r#"
[sample]
nx = 24
ny = 24
seed = 1

[numerics]
membrane_at_stage_start = "keep"

[numerics.relaxation]
{stress}

[[stages]]
name = "compression"
kind = "isotropic"
pressure = 0.5
ramp_time = 0.1

[[stages]]
name = "hold"
kind = "isotropic"
pressure = 0.5
ramp_time = {hold}
relax = false
"#
    );
    Scene::from_toml_str(&text, "<test>").expect("a valid scene")
}

/// The largest kinetic over elastic energy over the steps of the hold (stage 1).
#[derive(Default)]
struct HoldKinetic {
    largest: Real,
    steps: usize,
}

impl Observer for HoldKinetic {
    fn step(&mut self, run: &Run<'_>) {
        if run.cursor().is_some_and(|c| c.stage == 1) {
            let ledger = run.engine.ledger();
            self.largest = self.largest.max(ledger.kinetic() / ledger.elastic());
            self.steps += 1;
        }
    }
}

/// The relaxed state's K/E and stress deviation, and the largest K/E over the hold after it.
fn relaxed_then_held(stress_tolerance: Option<Real>) -> (Real, Real, Real) {
    // About two breathing periods of a 24-cell sample (0.03 t0 each, ≈ 1.6 λ per cell).
    let scene = scene(stress_tolerance, 0.06);
    let mut run = Run::new(&scene).expect("a sample");
    let mut hold = HoldKinetic::default();
    let summary = run.run_all(&mut hold).expect("no numerical trouble");
    let relaxed = &summary.stages[0];
    assert_eq!(relaxed.outcome, StageOutcome::Relaxed, "{relaxed:?}");
    assert!(hold.steps >= 1000, "{} steps of hold", hold.steps);
    let m = &relaxed.end;
    (m.kinetic_ratio(), m.stress_deviation(), hold.largest)
}

#[test]
fn a_relaxed_state_stays_at_rest_over_the_period_after_it() {
    let tolerance = scene(None, 0.06).numerics.relaxation;
    assert_eq!(
        tolerance.stress_tolerance, None,
        "the default leaves the stress unchecked"
    );
    // √ of the kinetic tolerance: the oscillation's elastic half judged as its kinetic half is.
    let stress_tolerance = tolerance.kinetic_tolerance.sqrt();
    let (kinetic, deviation, held) = relaxed_then_held(Some(stress_tolerance));
    eprintln!(
        "stress checked: K/E {kinetic:.2e}, stress off by {deviation:.2e}, held K/E ≤ {held:.2e}"
    );
    assert!(kinetic < tolerance.kinetic_tolerance && deviation < stress_tolerance);
    // Kinetic and elastic halves of the oscillation each below their tolerance: its energy is
    // at most about twice the kinetic tolerance, whatever its phase at the check, and the
    // kinetic energy of the periods after it no more (a factor 2 for the other modes' noise).
    let bound = 4.0 * tolerance.kinetic_tolerance;
    assert!(
        held < bound,
        "relaxed with K/E {kinetic:.2e} and the stress off by {deviation:.2e}, then K/E up to \
         {held:.2e} over the hold"
    );

    // The control, the default: the kinetic energy alone calls the ringing sample relaxed at a
    // turning point, with its stress off the applied one by several times √kinetic_tolerance.
    let (kinetic, deviation, held) = relaxed_then_held(None);
    eprintln!(
        "stress unchecked: K/E {kinetic:.2e}, stress off by {deviation:.2e}, held K/E ≤ {held:.2e}"
    );
    assert!(kinetic < tolerance.kinetic_tolerance);
    assert!(
        deviation > 2.0 * stress_tolerance && held > bound,
        "without the stress criterion: relaxed with K/E {kinetic:.2e} and the stress off by \
         {deviation:.2e}, then K/E up to {held:.2e} over the hold"
    );
}
