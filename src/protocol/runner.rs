//! Runs a scene's stages: ramp the applied stress linearly over the stage's loading time, then
//! hold it until the packing relaxes (DESIGN.md §3) or fails.

use std::time::{Duration, Instant};

use nalgebra::Matrix2;

use crate::dynamics::{DynamicsError, EnergyLedger, Engine, Particles};
use crate::math::{Isometry, Point, Real};
use crate::membrane::{average_displacement_gradient, extents};
use crate::sample::{Sample, SampleError};
use crate::scene::{Scene, Stage};

use super::loading::MembraneLoading;
use super::measure::{coordination, love_stress, unbalanced_force_ratio, void_ratio};

/// A particle off the membrane at this many consecutive relaxation checks has left the packing:
/// a contact that opens for a moment during a rearrangement closes again within one or two.
const DETACHED_CHECKS: usize = 3;

/// How a stage ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StageOutcome {
    /// Reached the target and relaxed (or ramped, for a stage without relaxation).
    Relaxed,
    /// The packing could not carry the stress: it failed.
    Failed { reason: String },
    /// The time limit passed without relaxation, but the strain was not growing.
    NotRelaxed,
}

impl StageOutcome {
    /// One word for tables.
    pub fn label(&self) -> &'static str {
        match self {
            StageOutcome::Relaxed => "relaxed",
            StageOutcome::Failed { .. } => "failed",
            StageOutcome::NotRelaxed => "not relaxed",
        }
    }
}

/// Everything measured on the packing at one moment.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    pub step: u64,
    pub time: Real,
    /// Applied (σ1, σ3)/k_n.
    pub applied: (Real, Real),
    /// Love–Weber stress (compression positive), divided by k_n: xx ↔ σ3, yy ↔ σ1.
    pub love: Matrix2<Real>,
    /// Average displacement gradient since the start of the run (extension positive).
    pub gradient: Matrix2<Real>,
    /// (W, H): the membrane's extents.
    pub extents: (Real, Real),
    /// Area enclosed by the membrane.
    pub area: Real,
    pub coordination: Real,
    pub void_ratio: Real,
    /// Largest net force over the mean contact force.
    pub unbalanced: Real,
    pub ledger: EnergyLedger,
    pub contacts: usize,
}

impl Measurement {
    /// Axial strain ε1 = ⟨∂u_y/∂y⟩.
    pub fn eps1(&self) -> Real {
        self.gradient[(1, 1)]
    }
    /// Lateral strain ε3 = ⟨∂u_x/∂x⟩.
    pub fn eps3(&self) -> Real {
        self.gradient[(0, 0)]
    }
    /// Kinetic over elastic energy.
    pub fn kinetic_ratio(&self) -> Real {
        let el = self.ledger.elastic();
        if el > 0.0 {
            self.ledger.kinetic() / el
        } else {
            Real::INFINITY
        }
    }
}

/// The result of one stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageReport {
    pub index: usize,
    pub name: String,
    /// Target (σ1, σ3)/k_n.
    pub target: (Real, Real),
    pub outcome: StageOutcome,
    pub steps: u64,
    pub wall: Duration,
    /// Simulated time spent in the stage.
    pub duration: Real,
    /// The state at the end of the stage.
    pub end: Measurement,
}

/// Progress of a running stage, for the command line.
pub struct Progress<'a> {
    pub stage: &'a Stage,
    pub index: usize,
    pub stages: usize,
    pub phase: &'static str,
    pub time: Real,
    pub steps_per_second: Real,
    pub kinetic: Real,
    pub applied: (Real, Real),
}

/// Who is told what happens during a run (the command line's progress display, a recorder).
pub trait Observer {
    fn progress(&mut self, _p: &Progress<'_>) {}
    fn stage_end(&mut self, _r: &StageReport) {}
}

/// Why a run could not go on (a failed stage is an outcome, not an error).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("sample: {0}")]
    Sample(#[from] SampleError),
    #[error("stage {stage} ({name}): {source}")]
    Dynamics {
        stage: usize,
        name: String,
        #[source]
        source: DynamicsError,
    },
}

/// The whole run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    pub initial: Measurement,
    pub stages: Vec<StageReport>,
    pub wall: Duration,
    pub steps: u64,
    pub membrane_rebuilds: u64,
    pub time_in_membrane: Duration,
}

impl RunSummary {
    /// Whether every stage relaxed.
    pub fn relaxed(&self) -> bool {
        self.stages
            .iter()
            .all(|s| s.outcome == StageOutcome::Relaxed)
    }
}

/// A scene in progress: the engine, the membrane and the reference state for strains.
pub struct Run<'s> {
    pub scene: &'s Scene,
    pub engine: Engine,
    pub loading: MembraneLoading,
    reference: Vec<Isometry>,
}

impl<'s> Run<'s> {
    /// The scene's sample at rest, unloaded.
    pub fn new(scene: &'s Scene) -> Result<Self, RunError> {
        let sample = Sample::generate(&scene.sample)?;
        let particles = Particles::from_sample(&sample);
        Ok(Self::from_particles(scene, particles))
    }

    /// A run on given particles (tests use this to start from prepared states).
    pub fn from_particles(scene: &'s Scene, particles: Particles) -> Self {
        let reference = (0..particles.len()).map(|k| particles.pose(k)).collect();
        Run {
            engine: Engine::new(particles, scene.engine_config()),
            loading: MembraneLoading::new(
                scene.material.theta_th,
                scene.numerics.membrane_interval,
            ),
            scene,
            reference,
        }
    }

    /// Measures the packing now (after at least one step, so that forces exist).
    pub fn measure(&self) -> Measurement {
        let e = &self.engine;
        let p = &e.particles;
        let area = self.loading.area();
        let (gradient, ext) = match self.loading.membrane() {
            Some(m) => {
                let mut reference_points = Vec::new();
                m.place(&self.reference, &mut reference_points);
                (
                    average_displacement_gradient(&reference_points, self.loading.points()),
                    extents(self.loading.points()),
                )
            }
            None => (Matrix2::zeros(), (0.0, 0.0)),
        };
        let (net, _) = e.net_forces();
        Measurement {
            step: e.step_count(),
            time: e.time(),
            applied: (self.loading.s1, self.loading.s3),
            love: if area > 0.0 {
                love_stress(p, e.contacts(), e.point_loads(), area)
            } else {
                Matrix2::zeros()
            },
            gradient,
            extents: ext,
            area,
            coordination: coordination(e.contacts(), p.len()),
            void_ratio: if area > 0.0 {
                void_ratio(p, e.contacts(), area)
            } else {
                0.0
            },
            unbalanced: unbalanced_force_ratio(p, net, e.contacts()),
            ledger: *e.ledger(),
            contacts: e.contacts().len(),
        }
    }

    /// World positions of the particles' centroids (for tests and drawing).
    pub fn positions(&self) -> &[Point] {
        &self.engine.particles.position
    }

    /// Particles the last membrane could not reach (not connected to the main cluster).
    pub fn detached(&self) -> Vec<u32> {
        self.loading
            .membrane()
            .map(|m| m.contour().detached().to_vec())
            .unwrap_or_default()
    }

    fn step(&mut self, stage: usize) -> Result<(), RunError> {
        self.engine
            .step(&mut self.loading)
            .map_err(|source| RunError::Dynamics {
                stage,
                name: self.scene.stages[stage].name.clone(),
                source,
            })
    }

    /// Runs every stage in order; stops after the first failed one.
    pub fn run_all(&mut self, observer: &mut dyn Observer) -> Result<RunSummary, RunError> {
        let started = Instant::now();
        // One step at zero stress builds the first membrane and the initial measurement.
        self.step(0)?;
        let initial = self.measure();
        let mut stages = Vec::new();
        let targets = self.scene.stage_targets();
        for k in 0..self.scene.stages.len() {
            let report = self.run_stage(k, targets[k], observer)?;
            observer.stage_end(&report);
            let failed = matches!(report.outcome, StageOutcome::Failed { .. });
            stages.push(report);
            if failed {
                break;
            }
        }
        Ok(RunSummary {
            initial,
            stages,
            wall: started.elapsed(),
            steps: self.engine.step_count(),
            membrane_rebuilds: self.loading.rebuilds(),
            time_in_membrane: self.loading.time_in_membrane(),
        })
    }

    /// Runs stage `k` toward `target` = (σ1, σ3)/k_n.
    pub fn run_stage(
        &mut self,
        k: usize,
        target: (Real, Real),
        observer: &mut dyn Observer,
    ) -> Result<StageReport, RunError> {
        let stage = &self.scene.stages[k];
        let relax = &self.scene.numerics.relaxation;
        let started = Instant::now();
        let step0 = self.engine.step_count();
        let t0 = self.engine.time();
        let start = (self.loading.s1, self.loading.s3);
        let dt = self.engine.dt();
        let ramp_steps = (stage.ramp_time / dt).ceil() as u64;
        let check = relax.check_interval.max(1) as u64;
        let max_relax_steps = (relax.max_time / dt).ceil() as u64;
        let mut last_report = Instant::now();
        let mut last_steps = self.engine.step_count();
        let mut outcome = None;
        let mut strain_history: Vec<(Real, Real)> = Vec::new();
        // Consecutive checks at which some particle was off the membrane's cluster.
        let mut detached_checks = 0;

        let total_steps = ramp_steps + if stage.relax { max_relax_steps } else { 0 };
        for n in 1..=total_steps {
            let ramping = n <= ramp_steps;
            let f = if ramping {
                n as Real / ramp_steps as Real
            } else {
                1.0
            };
            self.loading.s1 = start.0 + (target.0 - start.0) * f;
            self.loading.s3 = start.1 + (target.1 - start.1) * f;
            self.step(k)?;

            if n % check == 0 || n == ramp_steps {
                let m = self.measure();
                let strain = m.eps1().abs().max(m.eps3().abs());
                if strain > relax.strain_cap {
                    outcome = Some(StageOutcome::Failed {
                        reason: format!(
                            "strain {strain:.3} exceeds the cap {} at t = {:.4}",
                            relax.strain_cap, m.time
                        ),
                    });
                    break;
                }
                let detached = self.detached();
                detached_checks = if detached.is_empty() {
                    0
                } else {
                    detached_checks + 1
                };
                if detached_checks >= DETACHED_CHECKS {
                    outcome = Some(StageOutcome::Failed {
                        reason: format!(
                            "particle(s) {detached:?} left the packing (off the membrane since \
                             t ≈ {:.4}): the sample lost cohesion at its boundary",
                            m.time - (DETACHED_CHECKS - 1) as Real * check as Real * dt
                        ),
                    });
                    break;
                }
                if !ramping {
                    strain_history.push((m.time, strain));
                    if m.unbalanced < relax.force_tolerance
                        && m.kinetic_ratio() < relax.kinetic_tolerance
                    {
                        outcome = Some(StageOutcome::Relaxed);
                        break;
                    }
                }
                if last_report.elapsed() >= Duration::from_millis(200) {
                    let steps = self.engine.step_count() - last_steps;
                    observer.progress(&Progress {
                        stage,
                        index: k,
                        stages: self.scene.stages.len(),
                        phase: if ramping { "loading" } else { "relaxing" },
                        time: m.time,
                        steps_per_second: steps as Real / last_report.elapsed().as_secs_f64(),
                        kinetic: m.ledger.kinetic(),
                        applied: m.applied,
                    });
                    last_report = Instant::now();
                    last_steps = self.engine.step_count();
                }
            }
        }
        let outcome = outcome.unwrap_or_else(|| {
            if !stage.relax {
                return StageOutcome::Relaxed;
            }
            // No equilibrium within the time limit: failed if the strain kept growing over the
            // last fifth of the relaxation, else merely not relaxed.
            let n = strain_history.len();
            let growing = n >= 5 && {
                let (a, b) = (strain_history[n - n / 5 - 1].1, strain_history[n - 1].1);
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
        });
        let end = self.measure();
        Ok(StageReport {
            index: k,
            name: stage.name.clone(),
            target,
            outcome,
            steps: self.engine.step_count() - step0,
            wall: started.elapsed(),
            duration: self.engine.time() - t0,
            end,
        })
    }
}
