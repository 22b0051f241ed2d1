//! The paper's criterion for λ, automated: λ is chosen "such that a reduction of it by half
//! makes a change of the strain response less than 5 %" (Sec. II C), and the time step is
//! refined alike.
//!
//! From a coarse start (λ = the scene's λ × `start_factor`, the steps per period at the
//! stability estimate of the lightest particle), each round runs the current settings (λ, s),
//! the halved λ (λ/2, s) and the doubled steps per period (λ, 2s), and compares the strain
//! responses ([`Errors::response`](super::trial::Errors::response): the probe's envelope, or the stage-end strains). While
//! either change is at or above the tolerance, λ is halved if its change was, and s doubled if
//! its change was. Once both are below it, the search goes back toward coarse: the settings
//! move to half the steps, or to twice λ (not beyond the start), as long as that neighbour
//! meets the criterion itself. The answer is the cheapest (λ, s) on the path whose halving and
//! doubling were verified by runs. A run that fails counts as an unbounded change. Every
//! setting rebuilds the membrane as often per contact period as the scene does
//! ([`with_settings`]).

use serde::Serialize;

use crate::dynamics::{Particles, stable_steps_per_period};
use crate::math::Real;
use crate::protocol::{Observer, OnProgress, Progress};
use crate::sample::Sample;
use crate::scene::Scene;

use super::trial::{self, Trial, TrialError};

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
    pub trial: Result<Trial, TrialError>,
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
    /// The membrane interval that goes with them ([`with_settings`]).
    pub membrane_interval: u32,
    /// Whether the last round met the tolerance in both.
    pub met: bool,
    pub rounds: Vec<Round>,
    /// Every run, in the order run.
    pub attempts: Vec<Attempt>,
    /// The scene's own settings, run for the speed-up.
    pub scene_lambda: Real,
    pub scene_steps_per_period: Real,
    pub scene_trial: Result<Trial, TrialError>,
}

impl Calibration {
    /// The round that judged the settings found.
    pub fn chosen(&self) -> Option<&Round> {
        self.rounds
            .iter()
            .rev()
            .find(|r| r.lambda == self.lambda && r.steps_per_period == self.steps_per_period)
    }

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
        let last = self.chosen();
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
            "\n[material]\nlambda = {:e}\n\n[numerics]\nsteps_per_period = {:?}\n\
             # the membrane rebuilt as often per contact period as in the scene\n\
             membrane_interval = {}\n",
            self.lambda, self.steps_per_period, self.membrane_interval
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
    /// The running trial's progress, about five times a second.
    fn progress(&mut self, _p: &Progress<'_>) {}
    fn done(&mut self, _attempt: &Attempt) {}
}

impl CalibrateObserver for () {}

/// The steps per period to start from: the stability estimate for the lightest particle of
/// the scene's sample ([`stable_steps_per_period`]), rounded up.
pub fn starting_steps(scene: &Scene) -> Result<Real, CalibrateError> {
    let sample = Sample::generate(&scene.sample)?;
    let m_min = Particles::from_sample(&sample).smallest_mass();
    Ok(stable_steps_per_period(m_min).ceil())
}

/// The scene with the given λ and steps per period. The membrane is rebuilt as often per
/// contact period as in `scene` (its `membrane_interval` scaled with the steps, at least 1):
/// a contour that stays stale for half a period or more can feed a vibration at a corner of a
/// large sample (docs/tradeoff.md), so coarser steps must not stretch it.
pub fn with_settings(scene: &Scene, lambda: Real, steps: Real) -> Scene {
    let mut s = scene.clone();
    s.material.lambda = lambda;
    s.numerics.steps_per_period = steps;
    let per_step = Real::from(scene.numerics.membrane_interval) / scene.numerics.steps_per_period;
    s.numerics.membrane_interval = ((per_step * steps).round() as u32).max(1);
    s
}

/// The runs of one calibration, each distinct (λ, s) once.
struct Search<'a, 'o> {
    scene: &'a Scene,
    observer: &'o mut dyn CalibrateObserver,
    runner: &'a Runner,
    attempts: Vec<Attempt>,
}

/// What runs one scene: [`trial::run`], or a model of it in tests.
pub type Runner = dyn Fn(&Scene, Option<&mut dyn Observer>) -> Result<Trial, TrialError> + Sync;

impl Search<'_, '_> {
    /// The index of the run at (λ, s), running it if it has not been.
    fn run(&mut self, lambda: Real, steps: Real) -> usize {
        if let Some(k) = self
            .attempts
            .iter()
            .position(|a| a.lambda == lambda && a.steps_per_period == steps)
        {
            return k;
        }
        self.observer.start(lambda, steps);
        let observer = &mut *self.observer;
        let mut progress = OnProgress(|p: &Progress<'_>| observer.progress(p));
        let trial = (self.runner)(
            &with_settings(self.scene, lambda, steps),
            Some(&mut progress),
        );
        let attempt = Attempt {
            lambda,
            steps_per_period: steps,
            trial,
        };
        self.observer.done(&attempt);
        self.attempts.push(attempt);
        self.attempts.len() - 1
    }

    /// (λ, s) against (λ/2, s) and (λ, 2s).
    fn round(&mut self, lambda: Real, steps: Real) -> Round {
        let here = self.run(lambda, steps);
        let half = self.run(lambda / 2.0, steps);
        let fine = self.run(lambda, 2.0 * steps);
        let a = &self.attempts;
        Round {
            lambda,
            steps_per_period: steps,
            change_lambda: change(&a[here], &a[half]),
            change_steps: change(&a[here], &a[fine]),
        }
    }
}

/// The change of the strain response from `b` to `a` (None when either run failed or did not
/// complete).
fn change(a: &Attempt, b: &Attempt) -> Option<Real> {
    let (x, y) = (a.trial.as_ref().ok()?, b.trial.as_ref().ok()?);
    if x.incomplete.is_some() || y.incomplete.is_some() {
        return None;
    }
    trial::compare(x, y).response()
}

/// Runs the calibration of `scene`.
pub fn calibrate(
    scene: &Scene,
    options: Options,
    observer: &mut dyn CalibrateObserver,
) -> Result<Calibration, CalibrateError> {
    calibrate_with(scene, options, observer, &trial::run)
}

/// [`calibrate`] with another runner (the tests give it a model response).
pub fn calibrate_with(
    scene: &Scene,
    options: Options,
    observer: &mut dyn CalibrateObserver,
    runner: &Runner,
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
    let mut search = Search {
        scene,
        observer,
        runner,
        attempts: Vec::new(),
    };
    let ok = |c: Option<Real>| c.is_some_and(|c| c < options.tolerance);
    let meets = |r: &Round| ok(r.change_lambda) && ok(r.change_steps);

    let start = (scene.material.lambda * options.start_factor).min(1.0);
    let mut lambda = start;
    let mut steps = starting_steps(scene)?;
    let (mut halvings, mut doublings) = (0, 0);
    let mut rounds = Vec::new();
    // Coarse to fine until both refinements change the response by less than the tolerance.
    let met = loop {
        let round = search.round(lambda, steps);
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
    // Then back toward coarse: the search refines λ and s together when both fail, so one of
    // them may be finer than it needs to be. Take the cheaper neighbour — half the steps, or
    // twice λ (up to the start) — as long as it meets the criterion itself.
    if met {
        loop {
            let coarser = [(lambda, steps / 2.0), (2.0 * lambda, steps)]
                .into_iter()
                .filter(|&(l, s)| l <= start && s >= 1.0);
            let mut moved = false;
            for (l, s) in coarser {
                // A neighbour already judged (e.g. the start) is not judged again.
                if let Some(r) = rounds
                    .iter()
                    .find(|r: &&Round| r.lambda == l && r.steps_per_period == s)
                {
                    if meets(r) {
                        (lambda, steps) = (l, s);
                        moved = true;
                        break;
                    }
                    continue;
                }
                let round = search.round(l, s);
                let good = meets(&round);
                rounds.push(round);
                if good {
                    (lambda, steps) = (l, s);
                    moved = true;
                    break;
                }
            }
            if !moved {
                break;
            }
        }
    }
    let (scene_lambda, scene_steps) = (scene.material.lambda, scene.numerics.steps_per_period);
    let k = search.run(scene_lambda, scene_steps);
    let attempts = search.attempts;
    let scene_trial = attempts[k].trial.clone();
    Ok(Calibration {
        tolerance: options.tolerance,
        lambda,
        steps_per_period: steps,
        membrane_interval: with_settings(scene, lambda, steps)
            .numerics
            .membrane_interval,
        met,
        rounds,
        attempts,
        scene_lambda,
        scene_steps_per_period: scene_steps,
        scene_trial,
    })
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;
    use crate::tradeoff::trial::StageStrain;

    /// A model of the strain response: ε1 = 1 + a λ/λ0 + b / s², the rate error linear in λ
    /// and the integration error second order in dt; unstable (an error) below 4 steps.
    fn model(
        a: Real,
        b: Real,
    ) -> impl Fn(&Scene, Option<&mut dyn Observer>) -> Result<Trial, TrialError> + Sync {
        move |scene: &Scene, _: Option<&mut dyn Observer>| {
            let (lambda, s) = (scene.material.lambda, scene.numerics.steps_per_period);
            if s < 4.0 {
                return Err(TrialError::Stopped("step 3: energy grew".into()));
            }
            let eps1 = 1.0 + a * lambda / 8e-4 + b / (s * s);
            Ok(Trial {
                wall: Duration::from_millis(1),
                steps: (s / lambda) as u64,
                particle_steps: (s / lambda) as u64,
                stages: vec![StageStrain {
                    name: "s".into(),
                    outcome: "relaxed".into(),
                    eps1,
                    eps3: 0.0,
                }],
                love_residual: 0.0,
                envelope: None,
                analysis: None,
                incomplete: None,
            })
        }
    }

    /// The analytic changes of the model at (λ, s): from λ/2 and from 2s.
    fn changes(a: Real, b: Real, lambda: Real, s: Real) -> (Real, Real) {
        let eps = |l: Real, s: Real| 1.0 + a * l / 8e-4 + b / (s * s);
        let here = eps(lambda, s);
        (
            (here - eps(lambda / 2.0, s)).abs() / eps(lambda / 2.0, s),
            (here - eps(lambda, 2.0 * s)).abs() / eps(lambda, 2.0 * s),
        )
    }

    #[test]
    fn the_answer_meets_the_criterion_and_its_cheaper_neighbours_do_not() {
        let scene = Scene::from_toml_str(
            "[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n",
            "<test>",
        )
        .unwrap();
        let s0 = starting_steps(&scene).unwrap();
        let options = Options {
            tolerance: 0.05,
            start_factor: 8.0,
            max_halvings: 8,
        };
        // Rate-dominated, integration-dominated, and both.
        for (a, b) in [(0.2, 1.0), (0.01, 200.0), (0.1, 60.0)] {
            let c = calibrate_with(&scene, options, &mut (), &model(a, b)).unwrap();
            assert!(c.met, "a = {a}, b = {b}: {:?}", c.rounds);
            let (l, s) = (c.lambda, c.steps_per_period);
            let (dl, ds) = changes(a, b, l, s);
            assert!(
                dl < 0.05 && ds < 0.05,
                "a = {a}, b = {b}: ({l}, {s}) changes {dl}, {ds}"
            );
            // The reported changes are the model's.
            let r = c.chosen().unwrap();
            assert!((r.change_lambda.unwrap() - dl).abs() < 1e-12);
            assert!((r.change_steps.unwrap() - ds).abs() < 1e-12);
            // Cheaper neighbours on the search grid fail the criterion (or leave the grid).
            let start = 8.0 * 8e-4;
            if s / 2.0 >= 4.0 {
                let (dl, ds) = changes(a, b, l, s / 2.0);
                assert!(dl >= 0.05 || ds >= 0.05, "a = {a}, b = {b}: s/2 would do");
            }
            if 2.0 * l <= start {
                let (dl, ds) = changes(a, b, 2.0 * l, s);
                assert!(dl >= 0.05 || ds >= 0.05, "a = {a}, b = {b}: 2λ would do");
            }
            // On the grid the search walks: λ = start / 2^i, s = s0 · 2^j (or s0 / 2^j).
            let i = (start / l).log2();
            let j = (s / s0).log2();
            assert!((i - i.round()).abs() < 1e-9 && (j - j.round()).abs() < 1e-9);
            // The speed-up against the scene's own settings is the particle-steps ratio.
            let (ratio, _) = c.speedup().unwrap();
            let expect = (20.0 / 8e-4) / (s / l);
            assert!(
                (ratio - expect).abs() < 1e-6 * expect,
                "{ratio} vs {expect}"
            );
        }
    }

    #[test]
    fn a_tolerance_that_cannot_be_met_says_so() {
        let scene = Scene::from_toml_str(
            "[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n",
            "<test>",
        )
        .unwrap();
        let options = Options {
            tolerance: 1e-9,
            start_factor: 8.0,
            max_halvings: 3,
        };
        let c = calibrate_with(&scene, options, &mut (), &model(0.2, 1.0)).unwrap();
        assert!(!c.met);
        assert_eq!(c.rounds.len(), 4, "{:?}", c.rounds);
        assert!(c.fragment("x.toml").contains("CRITERION NOT MET"));
        let bad = |tolerance, start_factor| {
            calibrate_with(
                &scene,
                Options {
                    tolerance,
                    start_factor,
                    max_halvings: 3,
                },
                &mut (),
                &model(0.2, 1.0),
            )
            .unwrap_err()
            .to_string()
        };
        assert!(bad(1.5, 8.0).contains("tolerance must be in (0, 1)"));
        assert!(bad(0.05, 0.5).contains("start_factor must be ≥ 1"));
    }
}
