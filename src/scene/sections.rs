//! The sections of a validated [`Scene`](super::Scene) and their defaults (Table I of the
//! paper): material, numerics, the stress path, the recording, the output, and the probe, failure
//! and study protocols. [`super::validate`] builds them from the file; every invariant listed in
//! the [scene documentation](super) holds for them.

use std::f64::consts::PI;
use std::path::PathBuf;

use crate::contact::law::ContactParameters;
use crate::dynamics::{EngineConfig, IntegratorKind};
use crate::math::Real;
use crate::protocol::loading::{MembraneAtStageStart, MembraneReference};
use crate::protocol::ramp::RampProfile;
use crate::record::Compression;

/// The material: the contact law's parameters (Table I) and the membrane's bending threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Contact stiffness k_n in MPa; only used to make stresses dimensionless (Sec. II C).
    pub k_n_mpa: Real,
    /// Viscosity γ.
    pub gamma: Real,
    /// Friction coefficient μ.
    pub mu: Real,
    /// Stiffness ratio ζ = k_t/k_n.
    pub zeta: Real,
    /// Time ratio λ = t_s/t0.
    pub lambda: Real,
    /// Threshold bending angle θ_th of the membrane (Sec. II B), in radians.
    pub theta_th: Real,
    /// Whether stresses above 1 % of k_n are allowed.
    pub allow_large_overlap: bool,
}

impl Default for Material {
    /// Table I, with k_n = 160 MPa (Sec. II C).
    fn default() -> Self {
        let contact = ContactParameters::default();
        Material {
            k_n_mpa: 160.0,
            gamma: contact.gamma,
            mu: contact.mu,
            zeta: contact.zeta,
            lambda: contact.lambda,
            theta_th: 0.25 * PI,
            allow_large_overlap: false,
        }
    }
}

impl Material {
    /// A stress in MPa as the dimensionless σ/k_n the engine uses.
    pub fn dimensionless(&self, stress_mpa: Real) -> Real {
        stress_mpa / self.k_n_mpa
    }

    /// A dimensionless stress σ/k_n in MPa.
    pub fn mpa(&self, stress_over_k_n: Real) -> Real {
        stress_over_k_n * self.k_n_mpa
    }
}

/// How the equations are integrated and when the engine stops or rebuilds things.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Numerics {
    pub integrator: IntegratorKind,
    /// dt = λ / steps_per_period.
    pub steps_per_period: Real,
    /// Margin of the neighbour list's boxes, in units of ℓ0.
    pub skin: Real,
    /// A contact whose overlap area exceeds this fraction of the smaller polygon's area stops
    /// the run.
    pub max_overlap_fraction: Real,
    /// Steps between rebuilds of the membrane.
    pub membrane_interval: u32,
    /// How every ramp goes from its start to its target.
    pub ramp: RampProfile,
    /// Whether a stage starts with the membrane the last one ended with.
    pub membrane_at_stage_start: MembraneAtStageStart,
    /// Which shape the deviatoric part of the membrane's load acts on.
    pub membrane_reference: MembraneReference,
    pub relaxation: Relaxation,
}

impl Default for Numerics {
    fn default() -> Self {
        let engine = EngineConfig::default();
        Numerics {
            integrator: engine.integrator,
            steps_per_period: engine.steps_per_period,
            skin: engine.skin,
            max_overlap_fraction: engine.max_overlap_fraction,
            membrane_interval: 200,
            ramp: RampProfile::Linear,
            membrane_at_stage_start: MembraneAtStageStart::Rebuild,
            membrane_reference: MembraneReference::Built,
            relaxation: Relaxation::default(),
        }
    }
}

/// When a stage's relaxation has reached equilibrium, or has failed (docs/design.md §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relaxation {
    /// Relaxed when the largest unbalanced force over the mean contact force is below this...
    pub force_tolerance: Real,
    /// ...and the kinetic energy over the elastic energy is below this...
    pub kinetic_tolerance: Real,
    /// ...and the Love–Weber stress deviates from the applied one by less than this, relative
    /// to the larger applied component
    /// ([`stress_deviation`](crate::protocol::Measurement::stress_deviation)); `None` (the
    /// default, every earlier result) does not check it. The kinetic energy alone misses an
    /// oscillation caught at its turning point, where the sample is at rest for a moment and
    /// the oscillation's energy is all elastic: a breathing oscillation of relative stress
    /// amplitude s holds about s² of the elastic energy, so 10⁻³ judges that half as the
    /// kinetic tolerance 10⁻⁶ judges the other. Large samples and fast ramps need it
    /// (docs/relaxation.md).
    pub stress_tolerance: Option<Real>,
    /// Steps between two equilibrium checks.
    pub check_interval: u32,
    /// Time limit of one stage (ramp and relaxation), in units of t0.
    pub max_time: Real,
    /// A strain of this magnitude since the start of the stage counts as failure.
    pub strain_cap: Real,
}

impl Default for Relaxation {
    fn default() -> Self {
        Relaxation {
            force_tolerance: 1e-2,
            kinetic_tolerance: 1e-6,
            stress_tolerance: None,
            check_interval: 100,
            max_time: 10.0,
            strain_cap: 0.1,
        }
    }
}

/// One step of the stress path.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// Unique within the scene; `"stage N: kind"` unless the file names it.
    pub name: String,
    pub kind: StageKind,
    /// Time over which the applied stress goes linearly from the previous target to this
    /// stage's, in units of t0; 0 for a `relax` stage.
    pub ramp_time: Real,
    /// Whether the sample relaxes to equilibrium once the ramp is done (always true for `relax`).
    pub relax: bool,
}

/// What a stage does to the applied stress. Values are dimensionless (σ/k_n), compression
/// positive, axis 1 vertical (axial) and axis 3 horizontal (lateral).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StageKind {
    /// σ1 = σ3 = pressure.
    Isotropic { pressure: Real },
    /// σ1 changes, σ3 is held.
    Axial { sigma1: Real },
    /// σ3 changes, σ1 is held.
    Lateral { sigma3: Real },
    /// Both change.
    Stress { sigma1: Real, sigma3: Real },
    /// The stress is held and the sample relaxes.
    Relax,
}

impl StageKind {
    /// The scene-file name of the kind.
    pub fn name(&self) -> &'static str {
        match self {
            StageKind::Isotropic { .. } => "isotropic",
            StageKind::Axial { .. } => "axial",
            StageKind::Lateral { .. } => "lateral",
            StageKind::Stress { .. } => "stress",
            StageKind::Relax => "relax",
        }
    }

    /// The target (σ1, σ3) at the end of a stage of this kind that starts from `before`.
    pub fn target_from(&self, before: (Real, Real)) -> (Real, Real) {
        let (sigma1_before, sigma3_before) = before;
        match *self {
            StageKind::Isotropic { pressure } => (pressure, pressure),
            StageKind::Axial { sigma1 } => (sigma1, sigma3_before),
            StageKind::Lateral { sigma3 } => (sigma1_before, sigma3),
            StageKind::Stress { sigma1, sigma3 } => (sigma1, sigma3),
            StageKind::Relax => before,
        }
    }
}

/// How often one topic of the recording is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TopicPolicy {
    /// Never: the topic costs nothing.
    Off,
    /// At relaxed states and stage ends only.
    Relaxed,
    /// Every N steps (1 = every step), and at stage ends.
    Every(u64),
}

impl TopicPolicy {
    /// Whether step `step` is recorded by the periodic part of the policy.
    #[inline]
    pub fn at_step(&self, step: u64) -> bool {
        matches!(self, TopicPolicy::Every(n) if step.is_multiple_of(*n))
    }

    /// Whether stage ends and relaxed states are recorded.
    pub fn at_stage_end(&self) -> bool {
        !matches!(self, TopicPolicy::Off)
    }

    /// The scene-file spelling.
    pub fn spelling(&self) -> String {
        match self {
            TopicPolicy::Off => "off".into(),
            TopicPolicy::Relaxed => "relaxed".into(),
            TopicPolicy::Every(1) => "every step".into(),
            TopicPolicy::Every(n) => format!("every {n} steps"),
        }
    }

    /// Parses "off", "relaxed", "every step", "every N steps" (or "every N").
    pub fn parse(text: &str) -> Option<TopicPolicy> {
        let t = text.trim();
        match t {
            "off" => return Some(TopicPolicy::Off),
            "relaxed" => return Some(TopicPolicy::Relaxed),
            "every step" => return Some(TopicPolicy::Every(1)),
            _ => {}
        }
        let rest = t.strip_prefix("every ")?;
        let number = rest.strip_suffix(" steps").unwrap_or(rest).trim();
        match number.parse::<u64>() {
            Ok(n) if n >= 1 => Some(TopicPolicy::Every(n)),
            _ => None,
        }
    }
}

/// What the recording holds (docs/design.md §4): one policy per topic. Events are always recorded.
/// And how it is written: compression, chunk size, memory, and what happens when the disk is
/// slower than the engine (docs/recording.md).
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// File name of the recording inside the output directory (default "run.mcap").
    pub file: String,
    pub particles: TopicPolicy,
    pub contacts: TopicPolicy,
    pub membrane: TopicPolicy,
    pub state: TopicPolicy,
    /// Checkpoints: `relaxed` writes one at every stage end.
    pub checkpoint: TopicPolicy,
    pub compression: Compression,
    /// Chunk size before compression, KiB (16 ..= 65536).
    pub chunk_kib: u32,
    /// The recorder's memory bound, MiB (1 ..= 65536, at least 4 chunks).
    pub buffer_mib: u32,
    /// Topics (of [`Recording::DROPPABLE`], without the slash) whose frames are dropped, and
    /// recorded as gaps, rather than waited for when the recording is behind. Empty: lossless.
    pub drop_when_behind: Vec<String>,
    /// Write the file past the page cache where the file system allows it (Linux direct I/O;
    /// docs/recording.md, "Past the page cache"); `false`: through it.
    pub direct_io: bool,
}

impl Recording {
    /// The topics a scene may let the recorder drop: the periodic ones. Events, checkpoints and
    /// the sample are never dropped.
    pub const DROPPABLE: [&str; 4] = ["particles", "contacts", "membrane", "state"];
    pub const CHUNK_KIB: std::ops::RangeInclusive<u32> = 16..=65536;
    pub const BUFFER_MIB: std::ops::RangeInclusive<u32> = 1..=65536;
}

impl Default for Recording {
    /// Particles and membrane every 250 steps (100 frames per stage of t0 at the default dt),
    /// the sample state every 100 steps, contacts and checkpoints at stage ends.
    fn default() -> Self {
        Recording {
            file: "run.mcap".into(),
            particles: TopicPolicy::Every(250),
            contacts: TopicPolicy::Relaxed,
            membrane: TopicPolicy::Every(250),
            state: TopicPolicy::Every(100),
            checkpoint: TopicPolicy::Relaxed,
            compression: Compression::DEFAULT,
            chunk_kib: 1024,
            buffer_mib: 256,
            drop_when_behind: Vec::new(),
            direct_io: true,
        }
    }
}

/// Where the results go.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    /// Relative paths are relative to the current directory, not to the scene file. `None`
    /// leaves the choice to the command that runs the scene.
    pub path: Option<PathBuf>,
}

/// Bardet's load–unload probe (Sec. III B, docs/design.md §3): from the relaxed end state of the stages,
/// for each direction θ_k = 2πk/n of the (p, q) plane (Eq. (9)) load by dσ = |dσ| θ̂, relax,
/// unload, relax.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    /// Number of evenly spaced directions n (θ_0 = 0).
    pub directions: u32,
    /// |dσ| / p (the paper: 10⁻⁴).
    pub magnitude: Real,
    /// Ramp time of each load and unload, in t0.
    pub ramp_time: Real,
    /// How long the base state is held at its stress, relaxing, before the probes start, in t0
    /// (see [`Scene::with_probe_hold`](super::Scene::with_probe_hold)).
    pub hold_time: Real,
    /// Also run a probe of magnitude 0 (the noise floor of the response).
    pub noise: bool,
}

/// Ramp time of a probe's load and unload. Measured at q = 0.5 p (10 × 10, seed 3, 16
/// directions, 2 threads): ramp 1 t0 takes 139 s, 0.25 t0 9.5 s, 0.1 t0 4.0 s; E, ν, α at
/// 0.25 t0 are within 0.6 % of those at 1 t0 (at 0.1 t0: 3.4 %). The plastic part is rate
/// dependent at this state (|dε^p| ≈ 2.6e-8, 5.8e-9, 2.4e-9 for 0.1, 0.25, 1 t0: it vanishes
/// in the quasistatic limit), so plastic results want the slower ramp.
pub const PROBE_RAMP_TIME: f64 = 0.25;

impl Default for Probe {
    fn default() -> Self {
        Probe {
            directions: 16,
            magnitude: 1e-4,
            ramp_time: PROBE_RAMP_TIME,
            hold_time: DEFAULT_RAMP_TIME,
            noise: true,
        }
    }
}

/// The failure-surface search of Sec. IV A: for each pressure p, the critical shear stress
/// q_c(p) by bisection on q between a stable and a failing state. Each trial drives a fresh
/// sample by isotropic compression to p − q, then axial loading to p + q (Sec. III B).
#[derive(Clone, Debug, PartialEq)]
pub struct FailureSearch {
    /// The pressures p, as σ/k_n, ascending.
    pub pressures: Vec<Real>,
    /// Bisection stops when the bracket is narrower than this, in units of p.
    pub tolerance: Real,
    /// The upper end of the first bracket, q/p (1 means σ3 = 0).
    pub q_over_p_max: Real,
    /// Ramp time of each of the two drive stages, in t0.
    pub ramp_time: Real,
}

/// The paper's programme over several samples (Sec. IV: "the average over five different samples
/// of 10 × 10 particles"): for every seed, a probe (the scene's `[probe]`, or its defaults) at
/// every (p, q = r·p) with p from `pressures` and r from `q_over_p`, and a failure search at every
/// pressure of `failure_pressures`.
#[derive(Clone, Debug, PartialEq)]
pub struct StudySpec {
    pub seeds: Vec<u64>,
    /// Probe pressures, σ/k_n.
    pub pressures: Vec<Real>,
    pub q_over_p: Vec<Real>,
    /// Failure-search pressures, σ/k_n (may be empty).
    pub failure_pressures: Vec<Real>,
    pub failure_tolerance: Real,
    /// Ramp time of each drive stage, t0.
    pub ramp_time: Real,
}

/// The stages that drive a fresh sample to (p, q) (σ/k_n): isotropic compression to p − q, then
/// axial loading to p + q (Sec. III B, step 1). For q = 0 the second stage is left out.
pub fn drive_stages(p: Real, q: Real, ramp_time: Real) -> Vec<Stage> {
    let mut stages = vec![Stage {
        name: "isotropic compression".into(),
        kind: StageKind::Isotropic { pressure: p - q },
        ramp_time,
        relax: true,
    }];
    if q > 0.0 {
        stages.push(Stage {
            name: "axial loading".into(),
            kind: StageKind::Axial { sigma1: p + q },
            ramp_time,
            relax: true,
        });
    }
    stages
}

/// Ramp time of a loading stage when the file gives none: one loading time t0.
pub(super) const DEFAULT_RAMP_TIME: f64 = 1.0;
