//! The paper's criterion for λ, automated: λ is chosen "such that a reduction of it by half
//! makes a change of the strain response less than 5 %" (Sec. II C), and the time step is
//! refined alike.
//!
//! From a coarse start (λ = the scene's λ × `start_factor`, the steps per period at the
//! stability estimate of the lightest particle), each round runs the current settings (λ, s),
//! the halved λ (λ/2, s) and the doubled steps per period (λ, 2s), and compares the strain
//! responses ([`Errors::response`]: the probe's envelope, or the stage-end strains). When both
//! changes are below the tolerance, (λ, s) is the answer: the fastest settings on the path
//! whose halving is verified by runs. Otherwise λ is halved if its change was too large, and s
//! doubled if its change was. A run that fails counts as an unbounded change.

use serde::Serialize;

use crate::dynamics::{Particles, stable_steps_per_period};
use crate::math::Real;
use crate::sample::Sample;
use crate::scene::Scene;

use super::trial::{self, Trial};

/// What to calibrate toward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Largest relative change of the strain response that halving λ (or doubling the steps
    /// per period) may make.
    pub tolerance: Real,
    /// λ to start from, as a multiple of the scene's.
    pub start_factor: Real,
    /// Most halvings of λ, and most doublings of the steps per period.
    pub max_halvings: u32,
}

/// One run of the calibration.
#[derive(Clone, Debug, Serialize)]
pub struct Attempt {
    pub lambda: Real,
    pub steps_per_period: Real,
    pub trial: Result<Trial, String>,
}

/// One round: the current settings against their halved λ and doubled steps.
#[derive(Clone, Debug, Serialize)]
pub struct Round {
    pub lambda: Real,
    pub steps_per_period: Real,
    /// Response change from halving λ, and from doubling the steps (None: a run failed).
    pub change_lambda: Option<Real>,
    pub change_steps: Option<Real>,
}

/// The result.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    pub tolerance: Real,
    /// The settings found (the last round's when the criterion was not met).
    pub lambda: Real,
    pub steps_per_period: Real,
    /// Whether the last round met the tolerance in both.
    pub met: bool,
    pub rounds: Vec<Round>,
    /// Every run, in the order run.
    pub attempts: Vec<Attempt>,
    /// The scene's own settings, run for the speed-up.
    pub scene_lambda: Real,
    pub scene_steps_per_period: Real,
    pub scene_trial: Result<Trial, String>,
}

impl Calibration {
    /// The run at the settings found.
    pub fn trial(&self) -> Option<&Trial> {
        self.attempt(self.lambda, self.steps_per_period)
    }

    fn attempt(&self, lambda: Real, steps: Real) -> Option<&Trial> {
        self.attempts
            .iter()
            .find(|a| a.lambda == lambda && a.steps_per_period == steps)
            .and_then(|a| a.trial.as_ref().ok())
    }

    /// Cost of the scene's settings over the calibrated ones: (particle-steps ratio, wall time
    /// ratio).
    pub fn speedup(&self) -> Option<(Real, Real)> {
        let (c, s) = (self.trial()?, self.scene_trial.as_ref().ok()?);
        Some((
            s.particle_steps as Real / c.particle_steps as Real,
            s.wall.as_secs_f64() / c.wall.as_secs_f64(),
        ))
    }

    /// The settings as a scene fragment, with what they were measured to do as comments.
    pub fn fragment(&self, origin: &str) -> String {
        let pct = |x: Option<Real>| x.map_or("failed".into(), |v| format!("{:.2} %", 100.0 * v));
        let last = self.rounds.last();
        let mut text = format!(
            "# polypack calibrate {origin} --tolerance {}\n# {}: halving λ changes the strain \
             response by {}, doubling the steps per period by {}.\n",
            self.tolerance,
            if self.met {
                "criterion met"
            } else {
                "CRITERION NOT MET within the halvings allowed"
            },
            pct(last.and_then(|r| r.change_lambda)),
            pct(last.and_then(|r| r.change_steps)),
        );
        if let Some((steps, wall)) = self.speedup() {
            text.push_str(&format!(
                "# Against the scene's own λ = {:e}, steps_per_period = {}: {:.2}× fewer \
                 particle-steps, {:.2}× less wall time.\n",
                self.scene_lambda, self.scene_steps_per_period, steps, wall
            ));
        }
        text.push_str(&format!(
            "\n[material]\nlambda = {:e}\n\n[numerics]\nsteps_per_period = {:?}\n",
            self.lambda, self.steps_per_period
        ));
        text
    }
}

/// Why calibration could not start.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error("tolerance must be in (0, 1), got {0}")]
    Tolerance(Real),
    #[error("start_factor must be ≥ 1, got {0}")]
    StartFactor(Real),
    #[error("the scene has [failure] or [study]; calibrate needs a scene with [[stages]]")]
    NotStages,
    #[error("sample: {0}")]
    Sample(#[from] crate::sample::SampleError),
}

/// Told about each run.
pub trait CalibrateObserver {
    fn start(&mut self, _lambda: Real, _steps: Real) {}
    fn done(&mut self, _attempt: &Attempt) {}
}

impl CalibrateObserver for () {}

/// The steps per period to start from: the stability estimate for the lightest particle of
/// the scene's sample ([`stable_steps_per_period`]), rounded up.
pub fn starting_steps(scene: &Scene) -> Result<Real, CalibrateError> {
    let sample = Sample::generate(&scene.sample)?;
    let p = Particles::from_sample(&sample);
    let m_min = p.mass.iter().copied().fold(Real::INFINITY, Real::min);
    Ok(stable_steps_per_period(m_min).ceil())
}

/// The scene with the given λ and steps per period.
pub fn with_settings(scene: &Scene, lambda: Real, steps: Real) -> Scene {
    let mut s = scene.clone();
    s.material.lambda = lambda;
    s.numerics.steps_per_period = steps;
    s
}

/// Runs the calibration of `scene`.
pub fn calibrate(
    scene: &Scene,
    options: Options,
    observer: &mut dyn CalibrateObserver,
) -> Result<Calibration, CalibrateError> {
    if !(options.tolerance > 0.0 && options.tolerance < 1.0) {
        return Err(CalibrateError::Tolerance(options.tolerance));
    }
    if !(options.start_factor >= 1.0 && options.start_factor.is_finite()) {
        return Err(CalibrateError::StartFactor(options.start_factor));
    }
    if scene.failure.is_some() || scene.study.is_some() {
        return Err(CalibrateError::NotStages);
    }
    let mut attempts: Vec<Attempt> = Vec::new();
    let mut run = |lambda: Real, steps: Real, attempts: &mut Vec<Attempt>| -> usize {
        if let Some(k) = attempts
            .iter()
            .position(|a| a.lambda == lambda && a.steps_per_period == steps)
        {
            return k;
        }
        observer.start(lambda, steps);
        let trial = trial::run(&with_settings(scene, lambda, steps)).map_err(|e| e.0);
        let attempt = Attempt {
            lambda,
            steps_per_period: steps,
            trial,
        };
        observer.done(&attempt);
        attempts.push(attempt);
        attempts.len() - 1
    };
    let change = |a: &Attempt, b: &Attempt| -> Option<Real> {
        let (x, y) = (a.trial.as_ref().ok()?, b.trial.as_ref().ok()?);
        if x.incomplete.is_some() || y.incomplete.is_some() {
            return None;
        }
        trial::compare(x, y).response()
    };

    let mut lambda = (scene.material.lambda * options.start_factor).min(1.0);
    let mut steps = starting_steps(scene)?;
    let (mut halvings, mut doublings) = (0, 0);
    let mut rounds = Vec::new();
    let met = loop {
        let here = run(lambda, steps, &mut attempts);
        let half = run(lambda / 2.0, steps, &mut attempts);
        let fine = run(lambda, 2.0 * steps, &mut attempts);
        let round = Round {
            lambda,
            steps_per_period: steps,
            change_lambda: change(&attempts[here], &attempts[half]),
            change_steps: change(&attempts[here], &attempts[fine]),
        };
        let ok = |c: Option<Real>| c.is_some_and(|c| c < options.tolerance);
        let (lambda_ok, steps_ok) = (ok(round.change_lambda), ok(round.change_steps));
        rounds.push(round);
        if lambda_ok && steps_ok {
            break true;
        }
        let can_halve = !lambda_ok && halvings < options.max_halvings;
        let can_double = !steps_ok && doublings < options.max_halvings;
        if !can_halve && !can_double {
            break false;
        }
        if can_halve {
            lambda /= 2.0;
            halvings += 1;
        }
        if can_double {
            steps *= 2.0;
            doublings += 1;
        }
    };
    let (scene_lambda, scene_steps) = (scene.material.lambda, scene.numerics.steps_per_period);
    let k = run(scene_lambda, scene_steps, &mut attempts);
    let scene_trial = attempts[k].trial.clone();
    Ok(Calibration {
        tolerance: options.tolerance,
        lambda,
        steps_per_period: steps,
        met,
        rounds,
        attempts,
        scene_lambda,
        scene_steps_per_period: scene_steps,
        scene_trial,
    })
}
