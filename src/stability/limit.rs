//! The stability limit of the time step, measured by bisection on steps_per_period, against the
//! estimate from k_n and the smallest mass.
//!
//! Eq. (3) in its dimensionless form, λ² m ẍ = −k x for one contact spring (k in units of k_n),
//! oscillates at ω = √(k/m)/λ per t0; with dt = λ/steps, ω dt = √(k/m)/steps. Verlet is stable
//! for ω dt < 2, so its limit for the stiffest mode, k_eff over the smallest mass m_min, is
//! steps_min = √(k_eff/m_min)/2. The engine's estimate (`stable_steps_per_period`) takes
//! k_eff = 2 (a particle between two neighbours on opposite faces) and asks for ω dt ≤ 0.3.

use crate::dynamics::{Particles, stable_steps_per_period};
use crate::math::Real;
use crate::protocol::execute::{Options, execute};
use crate::sample::{Sample, SampleError};
use crate::scene::{Scene, SceneError};

use super::cases::Spec;

/// The trial of the bisection: the CI base case with its relaxation cut to 0.5 t0 (an unstable
/// step shows within tens of steps; the trial only has to outlast that).
pub fn trial_spec(integrator: &'static str, steps_per_period: Real) -> Spec {
    Spec {
        integrator,
        steps_per_period,
        max_time: 0.5,
        ..Spec::ci()
    }
}

/// What the bisection found for one integrator.
#[derive(Clone, Debug, PartialEq)]
pub struct DtLimit {
    pub integrator: &'static str,
    /// The smallest steps per period that ran without an engine error (stable end of the
    /// final bracket), and the largest that stopped.
    pub stable: Real,
    pub unstable: Real,
    /// The message of the run at `unstable`.
    pub unstable_message: String,
    /// λ of the trials.
    pub lambda: Real,
    /// Smallest mass of the sample.
    pub m_min: Real,
    /// Trials run (steps per period, stable).
    pub trials: Vec<(Real, bool)>,
}

impl DtLimit {
    /// The limit, steps per period: the stable end of the bracket.
    pub fn steps_min(&self) -> Real {
        self.stable
    }
    /// dt at the limit, t0.
    pub fn dt(&self) -> Real {
        self.lambda / self.stable
    }
    /// ω dt at the limit for a stiffness k_eff (units of k_n) on the smallest mass.
    pub fn omega_dt(&self, k_eff: Real) -> Real {
        (k_eff / self.m_min).sqrt() / self.stable
    }
    /// The stiffness k_eff whose Verlet limit ω dt = 2 this limit would be:
    /// m_min (2 steps_min)².
    pub fn k_eff_if_verlet(&self) -> Real {
        self.m_min * (2.0 * self.stable).powi(2)
    }
}

/// Steps per period at Verlet's limit ω dt = 2 for stiffness `k_eff` on mass `m_min`.
pub fn verlet_estimate(k_eff: Real, m_min: Real) -> Real {
    (k_eff / m_min).sqrt() / 2.0
}

/// The engine's recommended steps per period for `m_min` ([`stable_steps_per_period`]).
pub fn engine_estimate(m_min: Real) -> Real {
    stable_steps_per_period(m_min)
}

/// Why the limit could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum LimitError {
    /// The bracket's stable end did not run: the bracket is wrong (or the trial scene).
    #[error("{integrator}: the stable end {stable} steps per period stopped: {message}")]
    StableEndStopped {
        integrator: &'static str,
        stable: Real,
        /// The trial's error chain.
        message: String,
    },
    /// The bracket's unstable end ran: the bracket is wrong.
    #[error("{integrator}: the unstable end {unstable} steps per period ran")]
    UnstableEndRan {
        integrator: &'static str,
        unstable: Real,
    },
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Sample(#[from] SampleError),
}

/// The smallest particle mass of a spec's sample.
pub fn smallest_mass(spec: &Spec) -> Result<Real, LimitError> {
    let scene = Scene::from_toml_str(&spec.toml(), "<stability>")?;
    let sample = Sample::generate(&scene.sample)?;
    Ok(Particles::from_sample(&sample).smallest_mass())
}

/// Whether the trial at `steps_per_period` runs without an engine error; the error chain if not
/// (a message: it is what the report shows of the unstable end, [`DtLimit::unstable_message`]).
pub fn trial(integrator: &'static str, steps_per_period: Real) -> Result<(), String> {
    let scene = Scene::from_toml_str(&trial_spec(integrator, steps_per_period).toml(), "<trial>")
        .map_err(|e| e.to_string())?;
    match execute(&scene, Options::default()) {
        Ok(_) => Ok(()),
        Err(e) => Err(crate::protocol::execute::error_chain(&e)),
    }
}

/// Bisects (geometrically) on steps per period between `unstable` and `stable` until their ratio
/// is below 1 + `tolerance`. Both ends are checked first.
pub fn measure(
    integrator: &'static str,
    mut unstable: Real,
    mut stable: Real,
    tolerance: Real,
    mut on_trial: impl FnMut(Real, bool),
) -> Result<DtLimit, LimitError> {
    let mut trials = Vec::new();
    let mut run = |s: Real, trials: &mut Vec<(Real, bool)>| {
        let r = trial(integrator, s);
        trials.push((s, r.is_ok()));
        on_trial(s, r.is_ok());
        r
    };
    if let Err(message) = run(stable, &mut trials) {
        return Err(LimitError::StableEndStopped {
            integrator,
            stable,
            message,
        });
    }
    let mut unstable_message = match run(unstable, &mut trials) {
        Ok(()) => {
            return Err(LimitError::UnstableEndRan {
                integrator,
                unstable,
            });
        }
        Err(e) => e,
    };
    while stable / unstable > 1.0 + tolerance {
        let mid = (stable * unstable).sqrt();
        match run(mid, &mut trials) {
            Ok(()) => stable = mid,
            Err(e) => {
                unstable = mid;
                unstable_message = e;
            }
        }
    }
    let spec = trial_spec(integrator, stable);
    Ok(DtLimit {
        integrator,
        stable,
        unstable,
        unstable_message,
        lambda: spec.lambda,
        m_min: smallest_mass(&spec)?,
        trials,
    })
}
