//! Runs a scene's stages: ramp the applied stress linearly over the stage's loading time, then
//! hold it until the packing relaxes (docs/design.md §3) or fails.

use std::time::{Duration, Instant};

use nalgebra::Matrix2;

use crate::dynamics::{DynamicsError, EnergyLedger, Engine, Particles};
use crate::math::{Isometry, Point, Real};
use crate::membrane::{average_displacement_gradient, extents};
use crate::record::proto;
use crate::sample::{Sample, SampleError, SampleSummary};
use crate::scene::{Scene, Stage};

use super::diagnostic::{diagnostic, kinetic_rate, localization, particle_kinetic};
use super::loading::{FOLLOW_PERIODS, MembraneAtStageStart, MembraneLoading, MembraneReference};
use super::measure::{
    Mobilization, coordination, love_stress, mobilization, unbalanced_force_ratio, void_ratio,
};
pub use super::stage::StageCursor;
use super::stage::{Schedule, StageStep};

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
    /// Sliding and near-cap contacts.
    pub mobilization: Mobilization,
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
    /// How far the internal Love–Weber stress is from the applied one: the largest deviation
    /// of a component (σ1, σ3 and the shear, which is applied as zero) over the larger applied
    /// component, 0 when nothing is applied. At rest the two are equal (the engine's strongest
    /// self-check, docs/design.md), so this shows the part of a standing oscillation that the
    /// kinetic energy misses at its turning points (docs/relaxation.md).
    pub fn stress_deviation(&self) -> Real {
        let (s1, s3) = self.applied;
        let scale = s1.abs().max(s3.abs());
        if scale == 0.0 {
            return 0.0;
        }
        let l = &self.love;
        let d = (l[(1, 1)] - s1)
            .abs()
            .max((l[(0, 0)] - s3).abs())
            .max(l[(0, 1)].abs())
            .max(l[(1, 0)].abs());
        d / scale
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
    /// Kinetic-energy rate and localization of the motion at the end (issue 14).
    pub diagnostic: proto::FailureDiagnostic,
}

/// Progress of a running stage, for the command line.
pub struct Progress<'a> {
    pub stage: &'a Stage,
    pub index: usize,
    pub stages: usize,
    pub phase: &'static str,
    pub time: Real,
    /// Steps since the run began.
    pub steps: u64,
    pub steps_per_second: Real,
    pub kinetic: Real,
    pub applied: (Real, Real),
}

/// Who is told what happens during a run (the command line's progress display, a recorder).
/// Every method has an empty default: an observer pays only for what it listens to.
pub trait Observer {
    /// A stage begins (its cursor is set).
    fn stage_start(&mut self, _run: &Run<'_>, _stage: usize) {}
    /// A time step of a stage has been taken.
    fn step(&mut self, _run: &Run<'_>) {}
    /// About five times a second of wall time.
    fn progress(&mut self, _p: &Progress<'_>) {}
    /// A stage ended (the run's state is the stage's end state).
    fn stage_end(&mut self, _run: &Run<'_>, _r: &StageReport) {}
    /// Asked at every relaxation check: a reason to stop the run now (e.g. the recording
    /// cannot be written), or None to go on.
    fn halt(&self) -> Option<String> {
        None
    }
}

/// An observer that hears only the progress reports, and hands each to a closure (a batch
/// command's progress line, e.g.).
pub struct OnProgress<F: FnMut(&Progress<'_>)>(pub F);

impl<F: FnMut(&Progress<'_>)> Observer for OnProgress<F> {
    fn progress(&mut self, p: &Progress<'_>) {
        (self.0)(p);
    }
}

/// Why a run could not go on (a failed stage is an outcome, not an error).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("sample: {0}")]
    Sample(#[from] SampleError),
    #[error("stage {stage} ({name}): stopped: {reason}")]
    Halted {
        stage: usize,
        name: String,
        reason: String,
    },
    #[error("stage {stage} ({name})")]
    Dynamics {
        stage: usize,
        name: String,
        #[source]
        source: DynamicsError,
    },
}

/// When the observer last heard the progress, and the step count then.
struct ProgressClock {
    last_report: Instant,
    last_steps: u64,
}

impl ProgressClock {
    fn new(steps: u64) -> Self {
        ProgressClock {
            last_report: Instant::now(),
            last_steps: steps,
        }
    }
}

/// The whole run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// The tiling's summary (coordination from shared edges: the paper's N0), when the run
    /// started from a generated sample.
    pub tiling: Option<SampleSummary>,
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
    tiling: Option<SampleSummary>,
    cursor: Option<StageCursor>,
}

impl<'s> Run<'s> {
    /// The scene's sample at rest, unloaded.
    pub fn new(scene: &'s Scene) -> Result<Self, RunError> {
        let sample = Sample::generate(&scene.sample)?;
        let particles = Particles::from_sample(&sample);
        let mut run = Self::from_particles(scene, particles);
        run.tiling = Some(sample.summary());
        Ok(run)
    }

    /// A run on given particles (tests use this to start from prepared states).
    pub fn from_particles(scene: &'s Scene, particles: Particles) -> Self {
        let reference = (0..particles.len()).map(|k| particles.pose(k)).collect();
        Run {
            engine: Engine::new(particles, scene.engine_config()),
            loading: {
                let l =
                    MembraneLoading::new(scene.material.theta_th, scene.numerics.membrane_interval);
                match scene.numerics.membrane_reference {
                    MembraneReference::Built => l,
                    MembraneReference::Following => {
                        l.following(FOLLOW_PERIODS * scene.numerics.steps_per_period)
                    }
                }
            },
            scene,
            reference,
            tiling: None,
            cursor: None,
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
            mobilization: mobilization(e.contacts(), &e.config.contact),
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
        // One step at zero stress builds the first membrane and the initial measurement.
        self.step(0)?;
        self.run_from(0, observer)
    }

    /// Runs the stages from `first` on (after a resume from the checkpoint before it).
    pub fn run_from(
        &mut self,
        first: usize,
        observer: &mut dyn Observer,
    ) -> Result<RunSummary, RunError> {
        let started = Instant::now();
        let initial = self.measure();
        let mut stages = Vec::new();
        let targets = self.scene.stage_targets();
        for k in first..self.scene.stages.len() {
            let report = self.run_stage(k, targets[k], observer)?;
            // The next stage meets the membrane and loads this one ended with, unless the scene
            // asks for the rebuild every stage start used to do (a jump of the loads that rings
            // a relaxed packing: docs/probe.md).
            if self.scene.numerics.membrane_at_stage_start == MembraneAtStageStart::Rebuild {
                self.loading.invalidate();
            }
            observer.stage_end(self, &report);
            let failed = matches!(report.outcome, StageOutcome::Failed { .. });
            stages.push(report);
            if failed {
                break;
            }
        }
        Ok(RunSummary {
            tiling: self.tiling.clone(),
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
        self.cursor = Some(StageCursor {
            stage: k,
            n: 0,
            start: (self.loading.s1, self.loading.s3),
            target,
            step0: self.engine.step_count(),
            t0: self.engine.time(),
            strain_history: Vec::new(),
            kinetic_history: Vec::new(),
            detached_checks: 0,
        });
        observer.stage_start(self, k);
        self.continue_stage(observer)
    }

    /// Where the running stage is (None between stages).
    pub fn cursor(&self) -> Option<&StageCursor> {
        self.cursor.as_ref()
    }

    /// The cursor of the stage in progress.
    fn stage_cursor(&mut self) -> &mut StageCursor {
        self.cursor.as_mut().expect("a stage in progress")
    }

    /// Continues the stage of the current cursor (after `run_stage` set it, or after a resume)
    /// until it relaxes, fails or runs out of time.
    pub fn continue_stage(&mut self, observer: &mut dyn Observer) -> Result<StageReport, RunError> {
        let started = Instant::now();
        let k = self.stage_cursor().stage;
        let schedule = Schedule::new(
            &self.scene.stages[k],
            &self.scene.numerics,
            self.engine.dt(),
        );
        let mut clock = ProgressClock::new(self.engine.step_count());
        let outcome = loop {
            let Some(step) = self.stage_cursor().advance(&schedule) else {
                break None;
            };
            (self.loading.s1, self.loading.s3) = step.applied;
            self.step(k)?;
            observer.step(self);
            if !schedule.checks_at(step.n) {
                continue;
            }
            let (m, ended) = self.check(k, &step, &schedule, observer)?;
            if ended.is_some() {
                break ended;
            }
            self.report_progress(&mut clock, k, &step, &m, observer);
        };
        Ok(self.end_stage(outcome, started))
    }

    /// The relaxation check after `step` of stage `k`: stops the run when the observer asks,
    /// else measures the packing and judges the stage (Some: it ended so).
    fn check(
        &mut self,
        k: usize,
        step: &StageStep,
        schedule: &Schedule,
        observer: &dyn Observer,
    ) -> Result<(Measurement, Option<StageOutcome>), RunError> {
        let scene = self.scene;
        if let Some(reason) = observer.halt() {
            return Err(RunError::Halted {
                stage: k,
                name: scene.stages[k].name.clone(),
                reason,
            });
        }
        let m = self.measure();
        let detached = self.detached();
        let relax = &scene.numerics.relaxation;
        let ended = self
            .stage_cursor()
            .judge(&m, step.ramping, &detached, relax, schedule);
        Ok((m, ended))
    }

    /// Tells the observer how stage `k` goes, about five times a second.
    fn report_progress(
        &self,
        clock: &mut ProgressClock,
        k: usize,
        step: &StageStep,
        m: &Measurement,
        observer: &mut dyn Observer,
    ) {
        if clock.last_report.elapsed() < Duration::from_millis(200) {
            return;
        }
        let steps = self.engine.step_count() - clock.last_steps;
        observer.progress(&Progress {
            stage: &self.scene.stages[k],
            index: k,
            stages: self.scene.stages.len(),
            phase: if step.ramping { "loading" } else { "relaxing" },
            time: m.time,
            steps: self.engine.step_count(),
            steps_per_second: steps as Real / clock.last_report.elapsed().as_secs_f64(),
            kinetic: m.ledger.kinetic(),
            applied: m.applied,
        });
        *clock = ProgressClock::new(self.engine.step_count());
    }

    /// The report of the stage in progress, ended with `outcome` (None: its time ran out), and
    /// its cursor gone.
    fn end_stage(&mut self, outcome: Option<StageOutcome>, started: Instant) -> StageReport {
        let cursor = self.cursor.take().expect("a stage in progress");
        let scene = self.scene;
        let stage = &scene.stages[cursor.stage];
        let outcome = outcome
            .unwrap_or_else(|| cursor.timeout_outcome(stage.relax, &scene.numerics.relaxation));
        let end = self.measure();
        let diagnostic = self.diagnose(&cursor);
        StageReport {
            index: cursor.stage,
            name: stage.name.clone(),
            target: cursor.target,
            outcome,
            steps: self.engine.step_count() - cursor.step0,
            wall: started.elapsed(),
            duration: self.engine.time() - cursor.t0,
            end,
            diagnostic,
        }
    }

    /// The failure diagnostic of the running stage now (after a numerical blow-up, say), from
    /// its checks so far; None between stages.
    pub fn diagnostic_now(&self) -> Option<proto::FailureDiagnostic> {
        self.cursor.as_ref().map(|c| self.diagnose(c))
    }

    /// The diagnostic of the stage of `cursor` at the current state: the kinetic-energy rate of
    /// its checks and the localization of the motion now, against the membrane last built.
    fn diagnose(&self, cursor: &StageCursor) -> proto::FailureDiagnostic {
        let touching = self
            .loading
            .membrane()
            .map(|m| m.touching_particles())
            .unwrap_or_default();
        let kinetic = particle_kinetic(&self.engine.particles, self.scene.material.lambda);
        diagnostic(
            &kinetic_rate(&cursor.kinetic_history),
            &localization(&kinetic, &touching, &self.detached()),
        )
    }
}
