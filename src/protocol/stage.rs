//! Where a running stage is, and what its checks decide: the ramp of the applied stress over
//! the loading time, then the relaxation checks that end the stage relaxed or failed
//! (docs/design.md §3). The runner (`runner.rs`) takes the steps; this module only keeps count.

use crate::math::Real;
use crate::scene::{Numerics, Relaxation, Stage};

use super::diagnostic::KineticCheck;
use super::ramp::RampProfile;
use super::runner::{Measurement, StageOutcome};

/// A particle off the membrane at this many consecutive relaxation checks has left the packing:
/// a contact that opens for a moment during a rearrangement closes again within one or two.
pub const DETACHED_CHECKS: usize = 3;

/// Where a stage is: everything the stage loop keeps, so that a checkpoint can capture it.
#[derive(Clone, Debug, PartialEq)]
pub struct StageCursor {
    pub stage: usize,
    /// Steps taken in this stage.
    pub n: u64,
    /// Applied (σ1, σ3)/k_n when the stage began, and its target.
    pub start: (Real, Real),
    pub target: (Real, Real),
    /// Engine step and time when the stage began.
    pub step0: u64,
    pub t0: Real,
    /// (time, largest |strain|) at each relaxation check, for the failure test.
    pub strain_history: Vec<(Real, Real)>,
    /// The kinetic energy at every check (ramp and relaxation), for the failure diagnostic.
    pub kinetic_history: Vec<KineticCheck>,
    /// Consecutive checks with a particle off the membrane.
    pub detached_checks: usize,
}

/// A stage's schedule in steps, fixed by its scene and the time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Schedule {
    /// Steps of the ramp; the last reaches the target.
    pub ramp_steps: u64,
    /// Steps between two relaxation checks.
    pub check: u64,
    /// The ramp and, for a stage that relaxes, the longest relaxation.
    pub total_steps: u64,
    pub profile: RampProfile,
    pub dt: Real,
}

impl Schedule {
    pub fn new(stage: &Stage, numerics: &Numerics, dt: Real) -> Self {
        let relax = &numerics.relaxation;
        let ramp_steps = (stage.ramp_time / dt).ceil() as u64;
        let max_relax_steps = (relax.max_time / dt).ceil() as u64;
        Schedule {
            ramp_steps,
            check: relax.check_interval.max(1) as u64,
            total_steps: ramp_steps + if stage.relax { max_relax_steps } else { 0 },
            profile: numerics.ramp,
            dt,
        }
    }

    /// Whether the stage's step `n` ends with a relaxation check: every `check` steps, and at
    /// the end of the ramp.
    pub fn checks_at(&self, n: u64) -> bool {
        n.is_multiple_of(self.check) || n == self.ramp_steps
    }
}

/// One step of a stage: its number in the stage, whether it is on the ramp, and the applied
/// (σ1, σ3)/k_n it takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StageStep {
    pub n: u64,
    pub ramping: bool,
    pub applied: (Real, Real),
}

impl StageCursor {
    /// Counts the next step of the stage, None when the schedule's time is up.
    pub(crate) fn advance(&mut self, schedule: &Schedule) -> Option<StageStep> {
        if self.n >= schedule.total_steps {
            return None;
        }
        self.n += 1;
        let n = self.n;
        let ramping = n <= schedule.ramp_steps;
        let f = if ramping {
            schedule
                .profile
                .fraction(n as Real / schedule.ramp_steps as Real)
        } else {
            1.0
        };
        Some(StageStep {
            n,
            ramping,
            applied: (
                self.start.0 + (self.target.0 - self.start.0) * f,
                self.start.1 + (self.target.1 - self.start.1) * f,
            ),
        })
    }

    /// Books the relaxation check of `m` (with `detached` the particles off the membrane now)
    /// and says how the stage ended, if it did: failed when the strain passes the cap or a
    /// particle stays off the membrane, relaxed when the unbalanced force and the kinetic
    /// energy (and the stress's deviation, when its tolerance is set) are below their
    /// tolerances after the ramp.
    pub(crate) fn judge(
        &mut self,
        m: &Measurement,
        ramping: bool,
        detached: &[u32],
        relax: &Relaxation,
        schedule: &Schedule,
    ) -> Option<StageOutcome> {
        self.kinetic_history.push(KineticCheck {
            time: m.time,
            kinetic: m.ledger.kinetic(),
            ramping,
        });
        let strain = m.eps1().abs().max(m.eps3().abs());
        if strain > relax.strain_cap {
            return Some(StageOutcome::Failed {
                reason: format!(
                    "strain {strain:.3} exceeds the cap {} at t = {:.4}",
                    relax.strain_cap, m.time
                ),
            });
        }
        self.detached_checks = if detached.is_empty() {
            0
        } else {
            self.detached_checks + 1
        };
        if self.detached_checks >= DETACHED_CHECKS {
            return Some(StageOutcome::Failed {
                reason: format!(
                    "particle(s) {detached:?} left the packing (off the membrane since \
                     t ≈ {:.4}): the sample lost cohesion at its boundary",
                    m.time - (DETACHED_CHECKS - 1) as Real * schedule.check as Real * schedule.dt
                ),
            });
        }
        if !ramping {
            self.strain_history.push((m.time, strain));
            if m.unbalanced < relax.force_tolerance
                && m.kinetic_ratio() < relax.kinetic_tolerance
                && relax
                    .stress_tolerance
                    .is_none_or(|tol| m.stress_deviation() < tol)
            {
                return Some(StageOutcome::Relaxed);
            }
        }
        None
    }

    /// How a stage ended that ran out of time: a stage without relaxation has done its job;
    /// one with relaxation failed if the strain kept growing over the last fifth of it, else it
    /// merely did not relax.
    pub(crate) fn timeout_outcome(&self, relaxes: bool, relax: &Relaxation) -> StageOutcome {
        if !relaxes {
            return StageOutcome::Relaxed;
        }
        let h = &self.strain_history;
        let n = h.len();
        let growing = n >= 5 && {
            let (a, b) = (h[n - n / 5 - 1].1, h[n - 1].1);
            b - a > 1e-3 * b.abs().max(1e-9)
        };
        if growing {
            StageOutcome::Failed {
                reason: format!(
                    "no equilibrium within {} t0 while the strain kept growing",
                    relax.max_time
                ),
            }
        } else {
            StageOutcome::NotRelaxed
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Matrix2;

    use super::*;
    use crate::dynamics::EnergyLedger;
    use crate::protocol::measure::Mobilization;

    fn schedule(ramp_steps: u64, total_steps: u64) -> Schedule {
        Schedule {
            ramp_steps,
            check: 10,
            total_steps,
            profile: RampProfile::Linear,
            dt: 0.01,
        }
    }

    fn cursor() -> StageCursor {
        StageCursor {
            stage: 0,
            n: 0,
            start: (1.0, 1.0),
            target: (3.0, 1.0),
            step0: 0,
            t0: 0.0,
            strain_history: Vec::new(),
            kinetic_history: Vec::new(),
            detached_checks: 0,
        }
    }

    /// A packing at time `time` with strain `eps1` (ε3 = 0), unbalanced force ratio
    /// `unbalanced` and kinetic over elastic energy `kinetic_ratio`.
    fn measurement(time: Real, eps1: Real, unbalanced: Real, kinetic_ratio: Real) -> Measurement {
        Measurement {
            step: 0,
            time,
            applied: (0.0, 0.0),
            love: Matrix2::zeros(),
            gradient: Matrix2::new(0.0, 0.0, 0.0, eps1),
            extents: (1.0, 1.0),
            area: 1.0,
            coordination: 4.0,
            void_ratio: 0.1,
            unbalanced,
            ledger: EnergyLedger {
                kinetic_translation: kinetic_ratio,
                elastic_normal: 1.0,
                ..EnergyLedger::default()
            },
            contacts: 10,
            mobilization: Mobilization::default(),
        }
    }

    #[test]
    fn the_ramp_reaches_the_target_at_its_last_step_and_the_schedule_ends() {
        let s = schedule(4, 6);
        let mut c = cursor();
        let steps: Vec<StageStep> = std::iter::from_fn(|| c.advance(&s)).collect();
        assert_eq!(steps.len(), 6);
        assert_eq!(steps[0].applied, (1.5, 1.0));
        assert!(steps[3].ramping && steps[3].applied == (3.0, 1.0));
        assert!(!steps[4].ramping && steps[5].applied == (3.0, 1.0));
        assert_eq!(c.n, 6);
        assert!(s.checks_at(4) && s.checks_at(10) && !s.checks_at(5));
    }

    #[test]
    fn a_check_fails_the_stage_past_the_strain_cap_and_relaxes_it_at_rest() {
        let relax = Relaxation::default();
        let s = schedule(0, 100);
        let mut c = cursor();
        let failed = c.judge(&measurement(1.0, -0.2, 0.0, 0.0), false, &[], &relax, &s);
        assert!(matches!(failed, Some(StageOutcome::Failed { reason })
            if reason == "strain 0.200 exceeds the cap 0.1 at t = 1.0000"));
        let mut c = cursor();
        assert_eq!(
            c.judge(&measurement(1.0, 0.0, 1.0, 0.0), false, &[], &relax, &s),
            None
        );
        // At rest, but still on the ramp: not relaxed yet, and no strain booked.
        assert_eq!(
            c.judge(&measurement(1.1, 0.0, 0.0, 0.0), true, &[], &relax, &s),
            None
        );
        assert_eq!(c.strain_history.len(), 1);
        assert_eq!(
            c.judge(&measurement(1.2, 0.0, 0.0, 0.0), false, &[], &relax, &s),
            Some(StageOutcome::Relaxed)
        );
        assert_eq!(c.kinetic_history.len(), 3);
    }

    #[test]
    fn with_a_stress_tolerance_a_state_at_rest_relaxes_only_where_love_equals_applied() {
        // σ1 = 3, σ3 = 1 applied; at rest (no kinetic energy, no unbalanced force).
        let at_rest = |love_1: Real, love_3: Real, shear: Real| Measurement {
            applied: (3.0, 1.0),
            love: Matrix2::new(love_3, shear, shear, love_1),
            ..measurement(1.0, 0.0, 0.0, 0.0)
        };
        // The largest component's deviation over the larger applied component.
        assert_eq!(at_rest(3.0, 1.0, 0.0).stress_deviation(), 0.0);
        assert!((at_rest(3.006, 1.0, 0.0).stress_deviation() - 0.002).abs() < 1e-12);
        assert!((at_rest(3.0, 1.003, 0.0).stress_deviation() - 0.001).abs() < 1e-12);
        assert!((at_rest(3.0, 1.0, -0.009).stress_deviation() - 0.003).abs() < 1e-12);
        // Nothing applied: the kinetic and force criteria alone decide.
        assert_eq!(
            Measurement {
                love: Matrix2::new(0.1, 0.0, 0.0, 0.1),
                ..measurement(1.0, 0.0, 0.0, 0.0)
            }
            .stress_deviation(),
            0.0
        );

        let s = schedule(0, 100);
        let judge = |m: &Measurement, stress_tolerance: Option<Real>| {
            let relax = Relaxation {
                stress_tolerance,
                ..Relaxation::default()
            };
            cursor().judge(m, false, &[], &relax, &s)
        };
        let off = at_rest(3.006, 1.0, 0.0);
        // The default does not look at the stress (every earlier result).
        assert_eq!(judge(&off, None), Some(StageOutcome::Relaxed));
        assert_eq!(judge(&off, Some(1e-3)), None);
        assert_eq!(judge(&off, Some(3e-3)), Some(StageOutcome::Relaxed));
        assert_eq!(
            judge(&at_rest(3.0015, 1.0, 0.0), Some(1e-3)),
            Some(StageOutcome::Relaxed)
        );
    }

    #[test]
    fn a_particle_off_the_membrane_at_three_checks_in_a_row_fails_the_stage() {
        let relax = Relaxation::default();
        let s = schedule(0, 100);
        let mut c = cursor();
        let m = measurement(1.0, 0.0, 1.0, 0.0);
        assert_eq!(c.judge(&m, false, &[7], &relax, &s), None);
        assert_eq!(c.judge(&m, false, &[], &relax, &s), None);
        assert_eq!(c.judge(&m, false, &[7], &relax, &s), None);
        assert_eq!(c.judge(&m, false, &[7], &relax, &s), None);
        let Some(StageOutcome::Failed { reason }) = c.judge(&m, false, &[7], &relax, &s) else {
            panic!("a failure");
        };
        assert!(
            reason.starts_with("particle(s) [7] left the packing"),
            "{reason}"
        );
        assert!(reason.contains("t ≈ 0.8000"), "{reason}");
    }

    #[test]
    fn a_stage_out_of_time_failed_only_if_its_strain_kept_growing() {
        let relax = Relaxation::default();
        let mut c = cursor();
        assert_eq!(c.timeout_outcome(false, &relax), StageOutcome::Relaxed);
        c.strain_history = (0..10).map(|k| (k as Real, 0.01)).collect();
        assert_eq!(c.timeout_outcome(true, &relax), StageOutcome::NotRelaxed);
        c.strain_history = (0..10).map(|k| (k as Real, 0.01 * k as Real)).collect();
        assert!(matches!(
            c.timeout_outcome(true, &relax),
            StageOutcome::Failed { .. }
        ));
    }
}
