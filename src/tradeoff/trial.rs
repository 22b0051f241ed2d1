//! One run of a scene measured for the tradeoff: what it cost (wall time, particle-steps) and
//! what it gave (the strain at every stage end, the probe's envelope and its E, ν, α, φ, ψ, h,
//! the Love-stress residual), and the errors of one run against another.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::analysis::envelope::{Envelope, EnvelopeAnalysis, wrap};
use crate::analysis::probe::envelope;
use crate::math::{Real, Vector};
use crate::protocol::execute::{Options, error_chain, execute};
use crate::protocol::{Observer, StageOutcome};
use crate::record::proto::{self, ProbePhase};
use crate::scene::Scene;

/// The strain at the end of one stage, compression positive (ε = −G, as in the analysis).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StageStrain {
    pub name: String,
    /// "relaxed", "failed" or "not relaxed".
    pub outcome: String,
    pub eps1: Real,
    pub eps3: Real,
}

/// What one run cost and gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trial {
    /// Wall time of the whole run (stages, probe hold, probe).
    pub wall: Duration,
    /// Time steps taken: the stages', plus every probe branch's own.
    pub steps: u64,
    /// Steps times particles: the work, independent of the machine's load.
    pub particle_steps: u64,
    pub stages: Vec<StageStrain>,
    /// max |σ_Love − σ_applied| / p over the components, at the end of the last stage (the
    /// probe's base state); the Love stress equals the applied one at equilibrium (Eq. (7)).
    pub love_residual: Real,
    /// The probe's envelope and its analysis (None without a probe or when it was skipped).
    pub envelope: Option<Envelope>,
    pub analysis: Option<EnvelopeAnalysis>,
    /// Why the run gave no complete result (a stage that did not relax, a skipped probe, a
    /// direction whose load or unload did not relax).
    pub incomplete: Option<String>,
}

/// Why a run could not be measured at all. Written to the tradeoff's tables as its message.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrialError {
    /// The run stopped: its error with the chain of its sources ([`error_chain`]).
    #[error("{0}")]
    Stopped(String),
    #[error("a failure search is not a tradeoff scene")]
    FailureSearch,
    /// The probe's states give no envelope.
    #[error("{0}")]
    Envelope(String),
}

impl Serialize for TrialError {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Runs `scene` without a recording (with the probe's hold stage when it has a probe) and
/// measures it; `observer` hears the run's stages and progress.
pub fn run(scene: &Scene, observer: Option<&mut dyn Observer>) -> Result<Trial, TrialError> {
    let scene = if scene.probe.is_some() {
        scene.with_probe_hold()
    } else {
        scene.clone()
    };
    let started = Instant::now();
    let options = Options {
        observer,
        ..Options::default()
    };
    let done = execute(&scene, options).map_err(|e| TrialError::Stopped(error_chain(&e)))?;
    let wall = started.elapsed();
    let summary = done.summary.ok_or(TrialError::FailureSearch)?;
    let particles = (scene.sample.nx * scene.sample.ny) as u64;
    let probe_steps = done.probe.as_deref().map_or(0, branch_steps);
    let steps = summary.steps + probe_steps;
    let stages: Vec<StageStrain> = summary
        .stages
        .iter()
        .map(|s| StageStrain {
            name: s.name.clone(),
            outcome: s.outcome.label().to_string(),
            eps1: -s.end.eps1(),
            eps3: -s.end.eps3(),
        })
        .collect();
    let love_residual = summary.stages.last().map_or(Real::NAN, |s| {
        let m = &s.end;
        let (s1, s3) = m.applied;
        let p = 0.5 * (s1 + s3);
        let shear = 0.5 * (m.love[(0, 1)] + m.love[(1, 0)]);
        let worst = (m.love[(1, 1)] - s1)
            .abs()
            .max((m.love[(0, 0)] - s3).abs())
            .max(shear.abs());
        worst / p
    });
    let mut incomplete = summary
        .stages
        .iter()
        .find(|s| s.outcome != StageOutcome::Relaxed)
        .map(|s| format!("stage {} {}", s.name, s.outcome.label()))
        .or(done.probe_skipped.clone());
    let (envelope, analysis) = match done.probe.as_deref() {
        Some(states) => {
            let (env, _) = envelope(states).map_err(|e| TrialError::Envelope(e.to_string()))?;
            let analysis = env.analyse();
            if incomplete.is_none() && !analysis.incomplete.is_empty() {
                let (k, why) = &analysis.incomplete[0];
                incomplete = Some(format!(
                    "{} probe direction(s) incomplete, e.g. direction {k}: {why}",
                    analysis.incomplete.len()
                ));
            }
            (Some(env), Some(analysis))
        }
        None => (None, None),
    };
    Ok(Trial {
        wall,
        steps,
        particle_steps: steps * particles,
        stages,
        love_residual,
        envelope,
        analysis,
        incomplete,
    })
}

/// Steps of every probe branch: each direction's last state minus the base state's step.
fn branch_steps(states: &[proto::ProbeState]) -> u64 {
    let step = |s: &proto::ProbeState| s.state.as_ref().map_or(0, |st| st.step);
    let Some(base) = states.iter().find(|s| s.phase == ProbePhase::Base as i32) else {
        return 0;
    };
    let base_step = step(base);
    let mut last = std::collections::BTreeMap::new();
    for s in states.iter().filter(|s| s.phase != ProbePhase::Base as i32) {
        let e = last.entry(s.direction).or_insert(base_step);
        *e = (*e).max(step(s));
    }
    last.values().map(|&s| s - base_step).sum()
}

/// How far one run's results are from a reference run's. Relative errors are |x − x_ref| /
/// |x_ref|; angles are absolute differences in degrees. None where either run lacks the value.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Errors {
    /// The envelope: max_k |c_k − c_ref,k| / max_k |c_ref,k| over the probe directions, with
    /// c_k = dε̃(θ_k) / |dσ̃| the compliance along direction k (so that probes of different
    /// magnitude compare).
    pub envelope: Option<Real>,
    /// The stage-end strains: max over stages of |ε − ε_ref| / |ε_ref|, with ε = (ε1, ε3).
    pub strain: Option<Real>,
    pub e: Option<Real>,
    pub nu: Option<Real>,
    pub alpha: Option<Real>,
    /// Yield and flow directions of the rank-one fit, degrees.
    pub phi_deg: Option<Real>,
    pub psi_deg: Option<Real>,
    pub h: Option<Real>,
}

impl Errors {
    /// The strain response's change, the quantity of the paper's criterion for λ (Sec. II C):
    /// the envelope's error when there is a probe, and the stage-end strains' otherwise; the
    /// larger of the two when both exist.
    pub fn response(&self) -> Option<Real> {
        match (self.envelope, self.strain) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        }
    }
}

fn relative(x: Real, reference: Real) -> Real {
    (x - reference).abs() / reference.abs()
}

/// The errors of `trial` against `reference`.
pub fn compare(trial: &Trial, reference: &Trial) -> Errors {
    let mut errors = Errors {
        strain: strain_error(&trial.stages, &reference.stages),
        ..Errors::default()
    };
    if let (Some(a), Some(b)) = (&trial.envelope, &reference.envelope) {
        errors.envelope = envelope_error(a, b);
    }
    let (Some(a), Some(b)) = (&trial.analysis, &reference.analysis) else {
        return errors;
    };
    if let (Some(ea), Some(eb)) = (&a.elastic, &b.elastic) {
        let (x, r) = (ea.least_squares, eb.least_squares);
        errors.e = Some(relative(x.e, r.e));
        errors.nu = Some(relative(x.nu, r.nu));
        errors.alpha = Some(relative(x.alpha, r.alpha));
    }
    if let (Some(pa), Some(pb)) = (&a.plastic, &b.plastic) {
        errors.phi_deg = Some(wrap(pa.phi - pb.phi).abs().to_degrees());
        errors.psi_deg = Some(wrap(pa.psi - pb.psi).abs().to_degrees());
        errors.h = Some(relative(pa.h, pb.h));
    }
    errors
}

/// Stage-end strain error, over the stages both runs relaxed (None if they have different
/// stages or none relaxed in both).
fn strain_error(a: &[StageStrain], b: &[StageStrain]) -> Option<Real> {
    if a.len() != b.len() {
        return None;
    }
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.outcome == "relaxed" && y.outcome == "relaxed")
        .map(|(x, y)| {
            let d = Vector::new(x.eps1 - y.eps1, x.eps3 - y.eps3).norm();
            d / Vector::new(y.eps1, y.eps3).norm()
        })
        .reduce(Real::max)
}

/// Envelope error of the compliances (None unless both have the same directions, all
/// complete).
pub fn envelope_error(a: &Envelope, b: &Envelope) -> Option<Real> {
    if a.responses.len() != b.responses.len() || a.responses.is_empty() {
        return None;
    }
    let compliance =
        |r: &crate::analysis::envelope::Response| r.d_eps.map(|e| e / r.d_sigma.norm());
    let mut worst: Real = 0.0;
    let mut scale: Real = 0.0;
    for (x, y) in a.responses.iter().zip(&b.responses) {
        let (cx, cy) = (compliance(x)?, compliance(y)?);
        worst = worst.max((cx - cy).norm());
        scale = scale.max(cy.norm());
    }
    (scale > 0.0).then(|| worst / scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::envelope::{Elasticity, model_envelope};

    fn stage(eps1: Real, eps3: Real) -> StageStrain {
        StageStrain {
            name: "s".into(),
            outcome: "relaxed".into(),
            eps1,
            eps3,
        }
    }

    #[test]
    fn strain_error_is_the_worst_stage_relative_to_the_reference() {
        let r = [stage(1e-3, -2e-4), stage(4e-3, -1e-3)];
        let a = [stage(1.01e-3, -2e-4), stage(4e-3, -1e-3)];
        let e = strain_error(&a, &r).unwrap();
        let expect = 1e-5 / Vector::new(1e-3, -2e-4).norm();
        assert!((e - expect).abs() < 1e-12, "{e} vs {expect}");
        assert_eq!(strain_error(&a[..1], &r), None);
    }

    #[test]
    fn envelope_error_compares_compliances_so_magnitude_cancels() {
        let el = Elasticity {
            e: 1.0,
            nu: 0.2,
            alpha: 0.1,
        };
        let elastic = |el: &Elasticity, m| model_envelope(el, 0.0, 0.0, Real::INFINITY, 8, m);
        let small = elastic(&el, 1e-5);
        let large = elastic(&el, 1e-4);
        let err = envelope_error(&small, &large).unwrap();
        assert!(err < 1e-12, "a linear response has one compliance: {err}");
        let stiffer = elastic(&Elasticity { e: 1.1, ..el }, 1e-4);
        let err = envelope_error(&stiffer, &large).unwrap();
        // Compliance scales as 1/E: the error is 1 − 1/1.1 in every direction.
        assert!((err - (1.0 - 1.0 / 1.1)).abs() < 1e-9, "{err}");
    }

    #[test]
    fn a_trial_error_is_written_to_the_tables_as_its_message() {
        let stopped: Result<(), TrialError> = Err(TrialError::Stopped(
            "stage 0 (isotropic): energy grew".into(),
        ));
        let text: Result<(), String> = Err("stage 0 (isotropic): energy grew".into());
        assert_eq!(
            serde_json::to_string(&stopped).unwrap(),
            serde_json::to_string(&text).unwrap()
        );
        assert_eq!(
            serde_json::to_string(&TrialError::FailureSearch).unwrap(),
            "\"a failure search is not a tradeoff scene\""
        );
    }
}
