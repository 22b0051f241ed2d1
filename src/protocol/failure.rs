//! The failure surface of Sec. IV A: "for each pressure p, there is a critical shear stress
//! q_c(p), below which the sample reaches a stable state with an exponential decay of its
//! kinetic energy. For shear stress values above the critical one, the sample develops an
//! instability and fails."
//!
//! Each trial drives a fresh sample to (p, q) by isotropic compression to p − q and axial loading
//! to p + q ([`drive_stages`]); it is stable when every stage relaxed (a stage that merely ran out
//! of time without relaxing counts as not stable, and says so). Bisection on q keeps a bracket
//! [q_lo, q_hi] with q_lo stable and q_hi not, until q_hi − q_lo ≤ tolerance · p; both ends are
//! trials that were actually run (q = 0 and q = q_max are run when the bisection never moved that
//! end). The pressures are independent and run in parallel; their trials come back in order.

use rayon::prelude::*;

use crate::math::Real;
use crate::record::proto;
use crate::scene::{FailureSearch, Scene, drive_stages};

use super::capture::state_frame_at_end;
use super::runner::{Observer, Run, RunError, StageOutcome, StageReport};

/// The bracket of one pressure.
#[derive(Clone, Debug, PartialEq)]
pub struct Bisection {
    pub pressure_index: u32,
    /// p / k_n.
    pub p: Real,
    /// The largest stable q and the smallest unstable q tried (over k_n). `q_hi` is None when even
    /// q_max was stable.
    pub q_lo: Option<Real>,
    pub q_hi: Option<Real>,
    /// Every trial in the order it was run.
    pub trials: Vec<proto::FailureTrial>,
}

impl Bisection {
    /// q_c: the middle of the final bracket (None when it is open).
    pub fn q_c(&self) -> Option<Real> {
        Some(0.5 * (self.q_lo? + self.q_hi?))
    }
}

/// Keeps the end state of the last stage, and the outcome and failure diagnostic of the first
/// stage that did not relax (of the last stage while every one relaxed).
#[derive(Default)]
struct LastStage {
    state: Option<proto::SampleState>,
    outcome: Option<String>,
    diagnostic: Option<proto::FailureDiagnostic>,
}

impl Observer for LastStage {
    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        self.state = Some(state_frame_at_end(
            run,
            r,
            r.outcome == StageOutcome::Relaxed,
        ));
        if self.outcome.is_none() {
            self.diagnostic = Some(r.diagnostic.clone());
        }
        if self.outcome.is_none() && r.outcome != StageOutcome::Relaxed {
            self.outcome = Some(match &r.outcome {
                StageOutcome::Failed { reason } => format!("failed in {}: {reason}", r.name),
                o => format!("{} in {}", o.label(), r.name),
            });
        }
    }
}

/// Runs one trial: a fresh sample of `scene` driven to (p, q) (over k_n).
pub fn run_trial(
    scene: &Scene,
    p: Real,
    q: Real,
    ramp_time: Real,
) -> Result<proto::FailureTrial, RunError> {
    let mut s = scene.clone();
    s.stages = drive_stages(p, q, ramp_time);
    s.failure = None;
    s.probe = None;
    let mut run = Run::new(&s)?;
    let mut last = LastStage::default();
    let (stable, outcome, steps) = match run.run_all(&mut last) {
        Ok(summary) => (
            summary.relaxed() && summary.stages.len() == s.stages.len(),
            last.outcome.take().unwrap_or_else(|| "relaxed".into()),
            summary.steps,
        ),
        // A packing that collapses can blow up numerically (energy growth, runaway overlap):
        // that state is not stable, which is what the trial asks.
        Err(RunError::Dynamics { name, source, .. }) => {
            // The outcome names the stage that blew up: so does its diagnostic, at the last step.
            last.diagnostic = run.diagnostic_now();
            (
                false,
                format!("failed in {name}: numerical blow-up: {source}"),
                run.engine.step_count(),
            )
        }
        Err(e) => return Err(e),
    };
    Ok(proto::FailureTrial {
        p,
        q,
        stable,
        outcome,
        state: last.state,
        diagnostic: last.diagnostic,
        steps,
        // The bracket after this trial is filled in by `bisect`.
        q_lo: -1.0,
        q_hi: -1.0,
        ..Default::default()
    })
}

/// Bisection on q at one pressure p (over k_n); `trial_done` sees each trial as it ends.
pub fn bisect(
    scene: &Scene,
    search: &FailureSearch,
    pressure_index: usize,
    trial_done: &(dyn Fn(&proto::FailureTrial) + Sync),
) -> Result<Bisection, RunError> {
    let p = search.pressures[pressure_index];
    let q_max = search.q_over_p_max * p;
    let mut trials: Vec<proto::FailureTrial> = Vec::new();
    // The largest stable and the smallest unstable q actually tried.
    let (mut lo, mut hi): (Option<Real>, Option<Real>) = (None, None);
    let mut try_q = |q: Real, lo: &mut Option<Real>, hi: &mut Option<Real>| {
        let mut t = run_trial(scene, p, q, search.ramp_time)?;
        if t.stable {
            *lo = Some(q);
        } else {
            *hi = Some(q);
        }
        t.pressure_index = pressure_index as u32;
        t.trial = trials.len() as u32;
        trial_done(&t);
        trials.push(t);
        Ok::<(), RunError>(())
    };
    loop {
        let (a, b) = (lo.unwrap_or(0.0), hi.unwrap_or(q_max));
        if b - a <= search.tolerance * p {
            break;
        }
        try_q(0.5 * (a + b), &mut lo, &mut hi)?;
    }
    if lo.is_none() && hi != Some(0.0) {
        try_q(0.0, &mut lo, &mut hi)?;
    }
    if hi.is_none() && lo.is_some() && lo != Some(q_max) {
        try_q(q_max, &mut lo, &mut hi)?;
    }
    // Each trial's message carries the bracket as it stood after it.
    let (mut b_lo, mut b_hi) = (-1.0, -1.0);
    for t in &mut trials {
        if t.stable {
            b_lo = Real::max(b_lo, t.q);
        } else if b_hi < 0.0 || t.q < b_hi {
            b_hi = t.q;
        }
        t.q_lo = b_lo;
        t.q_hi = b_hi;
    }
    Ok(Bisection {
        pressure_index: pressure_index as u32,
        p,
        q_lo: lo,
        q_hi: hi,
        trials,
    })
}

/// Every pressure of `search`, in parallel; the result is in pressure order.
pub fn search(
    scene: &Scene,
    search: &FailureSearch,
    trial_done: &(dyn Fn(&proto::FailureTrial) + Sync),
) -> Result<Vec<Bisection>, RunError> {
    (0..search.pressures.len())
        .into_par_iter()
        .map(|k| bisect(scene, search, k, trial_done))
        .collect()
}
