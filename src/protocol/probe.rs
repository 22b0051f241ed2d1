//! Bardet's load–unload probe (Sec. III B, docs/design.md §3): from one relaxed state σ̃ = (p, q),
//! for each direction θ of the stress plane load by dσ̃ = |dσ̃| θ̂ (Eq. (9)), relax and record the
//! strain increment dε̃; unload back to σ̃, relax and record the remaining (plastic) dε̃^p.
//!
//! Every direction starts from the same checkpoint of the base state, in a fresh [`Run`] of its
//! own, so the directions are independent and run in parallel (rayon); the results come back in
//! direction order, so the recording does not depend on the thread count. Each direction's
//! relaxed states become [`proto::ProbeState`] messages carrying everything the analysis needs
//! (particles, contacts, membrane, sample state), and the strain increment the engine measured
//! live, which a replay must reproduce bit for bit.

use std::f64::consts::PI;

use rayon::prelude::*;

use crate::math::{Isometry, Real};
pub use crate::math::{pq, stress_increment, theta_hat};
use crate::membrane::{MaterialPoint, material_displacement_gradient};
use crate::record::proto;
use crate::scene::{Probe, Scene, Stage, StageKind};

use super::capture::{
    RestoreError, checkpoint_frame, contacts_frame, membrane_frame, particles_frame,
    restore_checkpoint, state_frame_at_end,
};
use super::runner::{Observer, Run, RunError, StageOutcome, StageReport};

/// One probe direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Direction {
    /// k of θ_k = 2πk/n; the noise probe has k = n.
    pub index: u32,
    pub theta: Real,
    /// |dσ̃| / k_n (0 for the noise probe).
    pub magnitude: Real,
}

/// The n directions θ_k = 2πk/n with |dσ̃| = magnitude · p, and the zero-magnitude noise probe
/// (index n, θ = 0) when the probe asks for it.
pub fn directions(probe: &Probe, p: Real) -> Vec<Direction> {
    let n = probe.directions;
    let mut dirs: Vec<Direction> = (0..n)
        .map(|k| Direction {
            index: k,
            theta: 2.0 * PI * Real::from(k) / Real::from(n),
            magnitude: probe.magnitude * p,
        })
        .collect();
    if probe.noise {
        dirs.push(Direction {
            index: n,
            theta: 0.0,
            magnitude: 0.0,
        });
    }
    dirs
}

/// The relaxed state every direction starts from.
#[derive(Clone, Debug)]
pub struct Base {
    pub checkpoint: proto::Checkpoint,
    /// The BASE message of the recording.
    pub state: proto::ProbeState,
    /// The membrane's material points in the base state: the strain increments are measured on
    /// them.
    pub membrane: Vec<MaterialPoint>,
    pub poses: Vec<Isometry>,
    /// Applied (σ1, σ3)/k_n.
    pub applied: (Real, Real),
    pub directions: u32,
}

/// Why a probe could not be run.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    #[error(
        "the probe needs a relaxed base state, but the last stage ({stage}) ended {outcome}; \
         lower the stress or raise numerics.relaxation.max_time"
    )]
    BaseNotRelaxed { stage: String, outcome: String },
    #[error("the base state has no membrane")]
    NoMembrane,
    #[error("probe direction {index}: {source}")]
    Run {
        index: u32,
        #[source]
        source: RunError,
    },
    #[error("probe direction {index}: cannot restore the base checkpoint: {reason}")]
    Restore { index: u32, reason: RestoreError },
}

impl Base {
    /// The base state of `run` at the end of its last stage `report` (which must have relaxed).
    pub fn capture(
        run: &Run<'_>,
        report: &StageReport,
        directions: u32,
    ) -> Result<Base, ProbeError> {
        if report.outcome != StageOutcome::Relaxed {
            return Err(ProbeError::BaseNotRelaxed {
                stage: report.name.clone(),
                outcome: report.outcome.label().into(),
            });
        }
        let membrane = run
            .loading
            .membrane()
            .ok_or(ProbeError::NoMembrane)?
            .material_points();
        let p = &run.engine.particles;
        let state = proto::ProbeState {
            phase: proto::ProbePhase::Base as i32,
            direction: 0,
            directions,
            theta: 0.0,
            magnitude: 0.0,
            outcome: report.outcome.label().into(),
            state: Some(state_frame_at_end(run, report, true)),
            particles: Some(particles_frame(run)),
            contacts: Some(contacts_frame(run)),
            membrane: membrane_frame(run),
            d_eps1: 0.0,
            d_eps3: 0.0,
        };
        Ok(Base {
            checkpoint: checkpoint_frame(run, report.index + 1),
            state,
            membrane,
            poses: (0..p.len()).map(|k| p.pose(k)).collect(),
            applied: (run.loading.s1, run.loading.s3),
            directions,
        })
    }

    /// (p, q)/k_n of the base state.
    pub fn pq(&self) -> (Real, Real) {
        pq(self.applied.0, self.applied.1)
    }
}

/// The scene of one direction: the original stages, then "load" to σ + dσ and "unload" back.
fn direction_scene(scene: &Scene, base: &Base, dir: &Direction, ramp_time: Real) -> Scene {
    let (s1, s3) = base.applied;
    let (d1, d3) = stress_increment(dir.theta, dir.magnitude);
    let mut s = scene.clone();
    s.stages.push(Stage {
        name: format!("probe {} load", dir.index),
        kind: StageKind::Stress {
            sigma1: s1 + d1,
            sigma3: s3 + d3,
        },
        ramp_time,
        relax: true,
    });
    s.stages.push(Stage {
        name: format!("probe {} unload", dir.index),
        kind: StageKind::Stress {
            sigma1: s1,
            sigma3: s3,
        },
        ramp_time,
        relax: true,
    });
    s
}

/// Collects the relaxed end states of a direction's load and unload stages.
struct Collector<'b> {
    base: &'b Base,
    dir: Direction,
    first: usize,
    states: Vec<proto::ProbeState>,
}

impl Observer for Collector<'_> {
    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        let phase = if r.index == self.first {
            proto::ProbePhase::Loaded
        } else {
            proto::ProbePhase::Unloaded
        };
        let p = &run.engine.particles;
        let poses: Vec<Isometry> = (0..p.len()).map(|k| p.pose(k)).collect();
        let g = material_displacement_gradient(&self.base.membrane, &self.base.poses, &poses);
        let outcome = match &r.outcome {
            StageOutcome::Failed { reason } => format!("failed: {reason}"),
            o => o.label().to_string(),
        };
        self.states.push(proto::ProbeState {
            phase: phase as i32,
            direction: self.dir.index,
            directions: self.base.directions,
            theta: self.dir.theta,
            magnitude: self.dir.magnitude,
            outcome,
            state: Some(state_frame_at_end(
                run,
                r,
                r.outcome == StageOutcome::Relaxed,
            )),
            particles: Some(particles_frame(run)),
            contacts: Some(contacts_frame(run)),
            membrane: membrane_frame(run),
            // Compression positive (Eq. (6) with dε1 = −dH/H: loading shortens the sample).
            d_eps1: -g[(1, 1)],
            d_eps3: -g[(0, 0)],
        });
    }
}

/// Runs one direction from the base checkpoint: the LOADED state, and the UNLOADED one unless
/// the load failed.
pub fn run_direction(
    scene: &Scene,
    base: &Base,
    dir: &Direction,
    ramp_time: Real,
) -> Result<Vec<proto::ProbeState>, ProbeError> {
    let s = direction_scene(scene, base, dir, ramp_time);
    let mut run = Run::new(&s).map_err(|source| ProbeError::Run {
        index: dir.index,
        source,
    })?;
    let first =
        restore_checkpoint(&mut run, &base.checkpoint).map_err(|reason| ProbeError::Restore {
            index: dir.index,
            reason,
        })?;
    let mut collector = Collector {
        base,
        dir: *dir,
        first,
        states: Vec::new(),
    };
    run.run_from(first, &mut collector)
        .map_err(|source| ProbeError::Run {
            index: dir.index,
            source,
        })?;
    Ok(collector.states)
}

/// Runs every direction in parallel from the same base; `done` is called (from any thread) as
/// each finishes. The result is in direction order whatever the thread count.
pub fn run_directions(
    scene: &Scene,
    base: &Base,
    dirs: &[Direction],
    ramp_time: Real,
    done: &(dyn Fn(&Direction) + Sync),
) -> Result<Vec<Vec<proto::ProbeState>>, ProbeError> {
    dirs.par_iter()
        .map(|dir| {
            let states = run_direction(scene, base, dir, ramp_time);
            done(dir);
            states
        })
        .collect()
}

/// The base and every direction of `probe` from the relaxed end of `run`'s stages.
pub fn run_probe(
    run: &Run<'_>,
    last: &StageReport,
    probe: &Probe,
    done: &(dyn Fn(&Direction) + Sync),
) -> Result<(Base, Vec<Vec<proto::ProbeState>>), ProbeError> {
    let base = Base::capture(run, last, probe.directions)?;
    let (p, _) = base.pq();
    let dirs = directions(probe, p);
    let states = run_directions(run.scene, &base, &dirs, probe.ramp_time, done)?;
    Ok((base, states))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn increments_follow_table_ii() {
        let m = 1.0;
        let close = |a: (Real, Real), b: (Real, Real)| {
            (a.0 - b.0).abs() < 1e-15 && (a.1 - b.1).abs() < 1e-15
        };
        let s2 = std::f64::consts::SQRT_2;
        // 0°: isotropic compression; 45°: axial loading (dσ3 = 0); 90°: pure shear (dp = 0);
        // 135°: lateral loading (dσ1 = 0).
        assert!(close(stress_increment(0.0, m), (1.0, 1.0)));
        assert!(close(stress_increment(PI / 4.0, m), (s2, 0.0)));
        assert!(close(stress_increment(PI / 2.0, m), (1.0, -1.0)));
        assert!(close(stress_increment(3.0 * PI / 4.0, m), (0.0, -s2)));
        let (dp, dq) = pq(stress_increment(1.1, m).0, stress_increment(1.1, m).1);
        assert!((dp.hypot(dq) - m).abs() < 1e-15);
    }

    #[test]
    fn directions_are_evenly_spaced_from_zero_with_the_noise_probe_last() {
        let probe = Probe {
            directions: 8,
            ..Probe::default()
        };
        let d = directions(&probe, 2.0);
        assert_eq!(d.len(), 9);
        assert_eq!(d[0].theta, 0.0);
        assert!((d[2].theta - PI / 2.0).abs() < 1e-15);
        assert!((d[1].magnitude - 2e-4).abs() < 1e-18);
        assert_eq!((d[8].index, d[8].magnitude), (8, 0.0));
    }
}
