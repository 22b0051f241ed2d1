//! The TOML scene file: what to simulate (sample, material, numerics), the stress path to drive it
//! along (stages), and where the results go.
//!
//! A scene is read in two stages, like ripgrep's arguments: serde parses the text into raw structs
//! that refuse unknown keys and fill in defaults (Table I of the paper), then [`Scene`] is built by
//! validation, which collects *every* problem of the file at once and names each one by its
//! dotted key, its value and the allowed range. After that the invariants below hold, and nothing
//! downstream checks them again.
//!
//! # Layout
//!
//! Every section is optional except that there must be at least one `[[stages]]` table, or a
//! `[failure]` table and no stages.
//!
//! ```toml
//! [sample]                    # the Voronoi lattice (Sec. II)
//! nx = 10                     # cells along x: W0 = nx           (≥ 1)
//! ny = 10                     # cells along y: H0 = ny           (≥ 1, nx·ny ≤ sample::MAX_CELLS)
//! seed = 1                    # seed of the random points        (≥ 0)
//!
//! [material]                  # Table I; stresses and k_n in MPa
//! k_n = 160.0                 # contact stiffness in MPa, converts stresses to σ/k_n (> 0)
//! gamma = 0.1                 # viscosity γ                      (≥ 0)
//! mu = 0.25                   # friction coefficient μ           (≥ 0)
//! zeta = 0.33                 # stiffness ratio ζ = k_t/k_n      (> 0)
//! lambda = 8e-4               # time ratio λ = t_s/t0            (0 < λ ≤ 1)
//! theta_th_over_pi = 0.25     # membrane bending threshold θ_th IN UNITS OF π (0 < θ_th/π ≤ 1)
//! allow_large_overlap = false # permit stresses above 1 % of k_n (Sec. II C)
//!
//! [numerics]
//! integrator = "gear5"        # "gear5" | "verlet"
//! steps_per_period = 20.0     # dt = λ / steps_per_period        (> 0)
//! skin = 0.05                 # neighbour-list margin, units of ℓ0 (> 0)
//! max_overlap_fraction = 0.1  # overlap area / smaller polygon area that stops a run (0 < f ≤ 1)
//! membrane_interval = 200     # steps between membrane rebuilds  (≥ 1)
//! ramp = "linear"             # "linear" | "smooth" (rate zero at both ends), every ramp
//! membrane_at_stage_start = "rebuild" # "rebuild" (the loads jump) | "keep" (for probes)
//! membrane_reference = "built" # deviatoric load on "built" (last build) | "following" shape
//!
//! [numerics.relaxation]       # when "the sample is allowed to relax" has finished
//! force_tolerance = 1e-2      # largest unbalanced force / mean contact force (> 0)
//! kinetic_tolerance = 1e-6    # kinetic / elastic energy         (> 0)
//! check_interval = 100        # steps between checks             (≥ 1)
//! max_time = 10.0             # per stage, in units of t0        (> 0)
//! strain_cap = 0.1            # |ε| that counts as failure       (> 0)
//!
//! [[stages]]                  # one table per stage, run in order
//! kind = "isotropic"          # "isotropic" | "axial" | "lateral" | "stress" | "relax"
//! pressure = 1.0              # MPa; the keys each kind needs are listed below
//! name = "compress"           # optional, default "stage N: kind" (N counts from 0)
//! ramp_time = 1.0             # units of t0, default 1.0         (> 0)
//! relax = true                # relax at the end of the ramp, default true
//!
//! [probe]                     # optional: Bardet's load–unload probe from the end of the stages
//! directions = 16             # evenly spaced stress directions θ_k = 2πk/n (≥ 1)
//! magnitude = 1e-4            # |dσ| / p                          (0 < m ≤ 0.1)
//! ramp_time = 0.25            # each load and unload ramp, t0     (> 0)
//! hold_time = 1.0             # the base state relaxes this long first, t0 (> 0)
//! noise = true                # also a probe of magnitude 0 (the response's noise floor)
//!
//! # [failure]                 # instead of [[stages]] and [probe]: the failure surface q_c(p)
//! # pressures = [0.25, 0.5]   # MPa, ascending                    (> 0)
//! # tolerance = 0.01          # bisection stops at this bracket width, units of p (0 < t < 1)
//! # q_over_p_max = 1.0        # upper end of the first bracket    (0 < q/p ≤ 1)
//! # ramp_time = 1.0           # each of the two drive stages, t0  (> 0)
//!
//! # [study]                   # instead of [[stages]]: `polypack study run` (see study::)
//! # seeds = [1, 2, 3, 4, 5]   # one sample per seed
//! # pressures = [0.5, 1.0]    # MPa: a probe at every (p, q = r·p) ...
//! # q_over_p = [0.0, 0.3]     # ... for every r here             (0 ≤ r < 1)
//! # failure_pressures = [0.25, 0.5] # MPa: a failure search at each (optional)
//! # failure_tolerance = 0.02  # its bisection tolerance, units of p
//! # ramp_time = 1.0           # each drive stage, t0
//!
//! [output]
//! path = "out/biaxial"        # optional; relative paths are relative to the current directory
//!
//! [recording]                 # what the recording <output.path>/<file> holds, per topic:
//! file = "run.mcap"           # "off" | "relaxed" (stage ends) | "every step" | "every N steps"
//! particles = "every 250 steps"
//! contacts = "relaxed"
//! membrane = "every 250 steps"
//! state = "every 100 steps"
//! checkpoint = "relaxed"
//! compression = "none"       # "zstd N" (−7 ≤ N ≤ 22, N ≠ 0; "zstd" = "zstd 3") | "lz4" | "none"
//! chunk_kib = 1024            # chunk size before compression, KiB (16 ≤ n ≤ 65536)
//! buffer_mib = 256            # what the recorder may hold in memory, MiB (≥ 4 chunks, ≤ 65536)
//! drop_when_behind = []       # topics dropped, not waited for, when the disk is behind:
//!                             # "particles", "contacts", "membrane", "state" (default: none)
//! ```
//!
//! Stage kinds and the stress keys they require (MPa, compression positive, axis 1 vertical):
//!
//! | kind        | keys               | target at the end of the stage                |
//! |-------------|--------------------|-----------------------------------------------|
//! | `isotropic` | `pressure`         | σ1 = σ3 = pressure                            |
//! | `axial`     | `sigma1`           | σ1 = sigma1, σ3 unchanged                     |
//! | `lateral`   | `sigma3`           | σ3 = sigma3, σ1 unchanged                     |
//! | `stress`    | `sigma1`, `sigma3` | both given                                    |
//! | `relax`     | (only `name`)      | unchanged; the sample relaxes at the target   |
//!
//! The first stage starts from σ1 = σ3 = 0.
//!
//! # Invariants of a [`Scene`]
//!
//! - `sample`: `nx ≥ 1`, `ny ≥ 1`, `nx · ny ≤` [`MAX_CELLS`].
//! - `material`: every number finite; `k_n_mpa > 0`, `gamma ≥ 0`, `mu ≥ 0`, `zeta > 0`,
//!   `0 < lambda ≤ 1`, `0 < theta_th ≤ π` (radians).
//! - `numerics`: every number finite; `steps_per_period > 0`, `skin > 0`,
//!   `0 < max_overlap_fraction ≤ 1`, `membrane_interval ≥ 1`; relaxation tolerances, `max_time`
//!   and `strain_cap` > 0, `check_interval ≥ 1`.
//! - `stages`: at least one; names non-empty and unique; stresses stored as σ/k_n, finite and
//!   ≥ 0 (the membrane cannot pull), 0 or ≥ [`MIN_STRESS_OVER_K_N`] (10⁻⁷), and ≤ 0.01 unless
//!   `material.allow_large_overlap`; loading
//!   stages have `ramp_time > 0`. A `relax` stage has no ramp: its `ramp_time` is 0 and its
//!   `relax` is true.

use std::collections::HashSet;
use std::f64::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::contact::law::ContactParameters;
use crate::dynamics::{EngineConfig, IntegratorKind};
use crate::math::Real;
pub use crate::protocol::loading::{MembraneAtStageStart, MembraneReference};
use crate::protocol::ramp::RampProfile;
use crate::record::Compression;
use crate::sample::{MAX_CELLS, SampleSpec};

/// Largest stress a scene may apply, as a fraction of k_n, unless
/// `material.allow_large_overlap = true`: "the stress is chosen in such a way that it does not
/// exceed 1 % of this value" (Sec. II C).
pub const MAX_STRESS_OVER_K_N: Real = 0.01;

/// Smallest non-zero stress a scene may apply, as a fraction of k_n. In these units the model
/// should be scale-invariant (overlaps ∝ σ/k_n, relaxation in the same steps); it is down to this
/// bound and not below it. Measured on the 10 × 10 sample of seed 3, an isotropic stage to
/// 0.5 MPa (scenes/README.md): at σ/k_n = 10⁻⁶ and 10⁻⁷ it relaxes in the 25 100 steps of
/// σ/k_n = 3.1·10⁻³ with the same Love stress and strains scaled to 0.3 %; at 10⁻⁸ the strains are
/// off by 2–5 %; at 3·10⁻⁹ and 10⁻⁹ it does not relax in 3 t0; from 10⁻¹¹ on it fails.
///
/// Part of the cause is the membrane's contour walk, whose tolerance
/// (`membrane::RELATIVE_TOLERANCE`, 10⁻¹⁰ of the mean polygon size) was chosen for
/// σ/k_n ≥ 10⁻⁶: with it set to 10⁻¹³, σ/k_n = 10⁻⁸ relaxes in 25 100 steps with the Love stress
/// of 3.1·10⁻³ (ε1 still 5 % off), but 3·10⁻⁹ and 10⁻⁹ still do not relax, so another absolute
/// length is involved (the overlap kernel's snap and cull distances are candidates). At
/// k_n = 10³⁰⁸ MPa a stress of 0.5 MPa is the subnormal number 5·10⁻³⁰⁹ k_n; such a run used to
/// go on without a word.
pub const MIN_STRESS_OVER_K_N: Real = 1e-7;

/// A validated scene. Its invariants are listed in the [module documentation](self).
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub sample: SampleSpec,
    pub material: Material,
    pub numerics: Numerics,
    /// The stress path, in order; never empty.
    pub stages: Vec<Stage>,
    pub output: Output,
    pub recording: Recording,
    /// A load–unload probe from the end of the stages (Sec. III B), when the file has `[probe]`.
    pub probe: Option<Probe>,
    /// A failure-surface search (Sec. IV A), when the file has `[failure]`; such a scene has no
    /// stages of its own.
    pub failure: Option<FailureSearch>,
    /// A study over samples and stress states (`[study]`, see [`StudySpec`]); such a scene has no
    /// stages of its own.
    pub study: Option<StudySpec>,
    /// The scene file's text as read, stored with every recording.
    pub source: String,
    /// Where the text came from: the file path, or `"<string>"`.
    pub origin: String,
}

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
    /// ...and the kinetic energy over the elastic energy is below this.
    pub kinetic_tolerance: Real,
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
    /// (see [`Scene::with_probe_hold`]).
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

/// Name of the stage [`Scene::with_probe_hold`] adds.
pub const PROBE_HOLD_STAGE: &str = "probe base: hold";

impl Scene {
    /// The scene as a probe runs it: its stages, then a hold of `probe.hold_time` at the last
    /// target with relaxation. A stage ends as soon as the relaxation tolerances are met, and the
    /// packing still creeps slowly then (measured: a strain of 2.3e-6 over the next t0 at
    /// q = 0.5 p, as large as the response to |dσ| = 1e-4 p); every probe state has relaxed for
    /// at least one more ramp time, so without the hold that creep would show up in every
    /// response. With the hold the zero-load probe measures noise, not the base's creep.
    /// Unchanged without a probe.
    pub fn with_probe_hold(&self) -> Scene {
        let mut s = self.clone();
        if let (Some(probe), Some(&(sigma1, sigma3))) = (&self.probe, self.stage_targets().last()) {
            s.stages.push(Stage {
                name: PROBE_HOLD_STAGE.into(),
                kind: StageKind::Stress { sigma1, sigma3 },
                ramp_time: probe.hold_time,
                relax: true,
            });
        }
        s
    }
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

/// One thing wrong with a scene: the dotted key, its value and what would be allowed.
/// Displayed as `material.mu = -0.1: allowed μ ≥ 0`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// Dotted path of the key, e.g. `material.mu` or `stages[2].sigma1`.
    pub key: String,
    pub value: String,
    pub allowed: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: allowed {}", self.key, self.value, self.allowed)
    }
}

/// Why a scene could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The message leaves the reason to `source()`, so that a chain printer (anyhow's `{:#}`)
    /// shows it once.
    #[error("cannot read scene file {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "scene file {} is empty: a scene needs at least one [[stages]] table \
         (see scenes/README.md)",
        path.display()
    )]
    Empty { path: PathBuf },
    #[error("cannot parse scene {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("scene {origin} is invalid:{}", list_problems(problems))]
    Invalid {
        origin: String,
        problems: Vec<Problem>,
    },
}

fn list_problems(problems: &[Problem]) -> String {
    problems.iter().map(|p| format!("\n  - {p}")).collect()
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn from_path(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Scene::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates a scene from its text; `origin` names it in errors (a path, or
    /// `"<string>"`).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scene, SceneError> {
        if text.trim().is_empty() {
            return Err(SceneError::Empty {
                path: PathBuf::from(origin),
            });
        }
        let parse_error = |message: String| SceneError::Parse {
            origin: origin.to_string(),
            message,
        };
        let raw: RawScene<toml::Spanned<toml::Table>> = toml::from_str(text)
            .map_err(|err| parse_error(err.to_string().trim_end().to_string()))?;
        let raw = raw.parse_stages(text).map_err(parse_error)?;
        raw.validate(text, origin)
    }

    /// The contact law's parameters.
    pub fn contact_parameters(&self) -> ContactParameters {
        ContactParameters {
            gamma: self.material.gamma,
            mu: self.material.mu,
            zeta: self.material.zeta,
            lambda: self.material.lambda,
        }
    }

    /// The engine's settings; the energy-residual bound keeps the engine's default.
    pub fn engine_config(&self) -> EngineConfig {
        EngineConfig {
            contact: self.contact_parameters(),
            integrator: self.numerics.integrator,
            steps_per_period: self.numerics.steps_per_period,
            skin: self.numerics.skin,
            max_overlap_fraction: self.numerics.max_overlap_fraction,
            ..EngineConfig::default()
        }
    }

    /// The target (σ1, σ3)/k_n at the end of each stage, given the targets before it; the first
    /// stage starts from (0, 0).
    pub fn stage_targets(&self) -> Vec<(Real, Real)> {
        let mut current = (0.0, 0.0);
        self.stages
            .iter()
            .map(|stage| {
                current = stage.kind.target_from(current);
                current
            })
            .collect()
    }

    /// The scene with every default filled in, as TOML in the file format (stresses in MPa,
    /// θ_th in units of π): the "resolved configuration" a recording stores beside the source.
    /// It parses back to the same scene, up to rounding in the unit conversions (MPa ↔ σ/k_n,
    /// θ_th ↔ θ_th/π).
    pub fn resolved_toml(&self) -> String {
        let m = &self.material;
        let n = &self.numerics;
        let r = &n.relaxation;
        let raw: RawScene<RawStage> = RawScene {
            sample: RawSample {
                nx: i64::from(self.sample.nx),
                ny: i64::from(self.sample.ny),
                // Validation admits only seeds that came from a (non-negative) TOML integer.
                seed: i64::try_from(self.sample.seed).unwrap_or(i64::MAX),
            },
            material: RawMaterial {
                k_n: m.k_n_mpa,
                gamma: m.gamma,
                mu: m.mu,
                zeta: m.zeta,
                lambda: m.lambda,
                theta_th_over_pi: m.theta_th / PI,
                allow_large_overlap: m.allow_large_overlap,
            },
            numerics: RawNumerics {
                integrator: n.integrator,
                steps_per_period: n.steps_per_period,
                skin: n.skin,
                max_overlap_fraction: n.max_overlap_fraction,
                membrane_interval: i64::from(n.membrane_interval),
                ramp: n.ramp,
                membrane_at_stage_start: n.membrane_at_stage_start,
                membrane_reference: n.membrane_reference,
                relaxation: RawRelaxation {
                    force_tolerance: r.force_tolerance,
                    kinetic_tolerance: r.kinetic_tolerance,
                    check_interval: i64::from(r.check_interval),
                    max_time: r.max_time,
                    strain_cap: r.strain_cap,
                },
            },
            stages: self
                .stages
                .iter()
                .map(|s| RawStage::from_stage(s, m))
                .collect(),
            output: RawOutput {
                path: self.output.path.as_ref().map(|p| p.display().to_string()),
            },
            recording: RawRecording {
                file: Some(self.recording.file.clone()),
                particles: Some(self.recording.particles.spelling()),
                contacts: Some(self.recording.contacts.spelling()),
                membrane: Some(self.recording.membrane.spelling()),
                state: Some(self.recording.state.spelling()),
                checkpoint: Some(self.recording.checkpoint.spelling()),
                compression: Some(self.recording.compression.spelling()),
                chunk_kib: Some(i64::from(self.recording.chunk_kib)),
                buffer_mib: Some(i64::from(self.recording.buffer_mib)),
                drop_when_behind: Some(self.recording.drop_when_behind.clone()),
            },
            probe: self.probe.map(|p| RawProbe {
                directions: i64::from(p.directions),
                magnitude: p.magnitude,
                ramp_time: p.ramp_time,
                hold_time: p.hold_time,
                noise: p.noise,
            }),
            failure: self.failure.as_ref().map(|f| RawFailure {
                pressures: f.pressures.iter().map(|&p| m.mpa(p)).collect(),
                tolerance: f.tolerance,
                q_over_p_max: f.q_over_p_max,
                ramp_time: f.ramp_time,
            }),
            study: self.study.as_ref().map(|st| RawStudy {
                seeds: st
                    .seeds
                    .iter()
                    .map(|&x| i64::try_from(x).unwrap_or(i64::MAX))
                    .collect(),
                pressures: st.pressures.iter().map(|&p| m.mpa(p)).collect(),
                q_over_p: st.q_over_p.clone(),
                failure_pressures: st.failure_pressures.iter().map(|&p| m.mpa(p)).collect(),
                failure_tolerance: st.failure_tolerance,
                ramp_time: st.ramp_time,
            }),
        };
        // Every field is a number, bool, string or table: serialisation cannot fail.
        toml::to_string(&raw).expect("a resolved scene serialises to TOML")
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 1: the file as serde reads it. Integers are read as i64 (TOML's integer) so that a
// negative or too large count is a validation problem with the key's name, not a parse error.

/// The whole file. The stages are first read as plain tables with their place in the text,
/// then each one as a [`RawStage`] (see there why).
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct RawScene<S> {
    #[serde(default)]
    sample: RawSample,
    #[serde(default)]
    material: RawMaterial,
    #[serde(default)]
    numerics: RawNumerics,
    #[serde(default = "Vec::new")]
    stages: Vec<S>,
    #[serde(default)]
    output: RawOutput,
    #[serde(default)]
    recording: RawRecording,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    probe: Option<RawProbe>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    failure: Option<RawFailure>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    study: Option<RawStudy>,
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    seeds: Vec<i64>,
    /// MPa.
    pressures: Vec<f64>,
    q_over_p: Vec<f64>,
    #[serde(default)]
    failure_pressures: Vec<f64>,
    #[serde(default = "default_study_failure_tolerance")]
    failure_tolerance: f64,
    #[serde(default = "default_ramp_time")]
    ramp_time: f64,
}

fn default_study_failure_tolerance() -> f64 {
    0.02
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawProbe {
    directions: i64,
    magnitude: f64,
    ramp_time: f64,
    hold_time: f64,
    noise: bool,
}

impl Default for RawProbe {
    fn default() -> Self {
        let p = Probe::default();
        RawProbe {
            directions: i64::from(p.directions),
            magnitude: p.magnitude,
            ramp_time: p.ramp_time,
            hold_time: p.hold_time,
            noise: p.noise,
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct RawFailure {
    /// MPa.
    pressures: Vec<f64>,
    #[serde(default = "default_failure_tolerance")]
    tolerance: f64,
    #[serde(default = "default_q_over_p_max")]
    q_over_p_max: f64,
    #[serde(default = "default_ramp_time")]
    ramp_time: f64,
}

fn default_failure_tolerance() -> f64 {
    0.01
}

fn default_q_over_p_max() -> f64 {
    1.0
}

fn default_ramp_time() -> f64 {
    DEFAULT_RAMP_TIME
}

impl RawScene<toml::Spanned<toml::Table>> {
    /// Reads every stage table, reporting each bad one by index and position.
    fn parse_stages(self, text: &str) -> Result<RawScene<RawStage>, String> {
        let mut stages = Vec::with_capacity(self.stages.len());
        let mut errors = Vec::new();
        for (index, table) in self.stages.into_iter().enumerate() {
            let span = table.span();
            match table.into_inner().try_into::<RawStage>() {
                Ok(stage) => stages.push(stage),
                Err(err) => {
                    let (line, column) = line_and_column(text, span.start);
                    errors.push(format!(
                        "stages[{index}] (the table at line {line}, column {column}): {}",
                        err.message().trim_end()
                    ));
                }
            }
        }
        if !errors.is_empty() {
            return Err(errors.join("\n"));
        }
        Ok(RawScene {
            sample: self.sample,
            material: self.material,
            numerics: self.numerics,
            stages,
            output: self.output,
            recording: self.recording,
            probe: self.probe,
            failure: self.failure,
            study: self.study,
        })
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_and_column(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawSample {
    nx: i64,
    ny: i64,
    seed: i64,
}

impl Default for RawSample {
    fn default() -> Self {
        let spec = SampleSpec::default();
        RawSample {
            nx: i64::from(spec.nx),
            ny: i64::from(spec.ny),
            seed: i64::try_from(spec.seed).unwrap_or(i64::MAX),
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawMaterial {
    k_n: f64,
    gamma: f64,
    mu: f64,
    zeta: f64,
    lambda: f64,
    theta_th_over_pi: f64,
    allow_large_overlap: bool,
}

impl Default for RawMaterial {
    fn default() -> Self {
        let m = Material::default();
        RawMaterial {
            k_n: m.k_n_mpa,
            gamma: m.gamma,
            mu: m.mu,
            zeta: m.zeta,
            lambda: m.lambda,
            theta_th_over_pi: m.theta_th / PI,
            allow_large_overlap: m.allow_large_overlap,
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawNumerics {
    integrator: IntegratorKind,
    steps_per_period: f64,
    skin: f64,
    max_overlap_fraction: f64,
    membrane_interval: i64,
    ramp: RampProfile,
    membrane_at_stage_start: MembraneAtStageStart,
    membrane_reference: MembraneReference,
    relaxation: RawRelaxation,
}

impl Default for RawNumerics {
    fn default() -> Self {
        let n = Numerics::default();
        RawNumerics {
            integrator: n.integrator,
            steps_per_period: n.steps_per_period,
            skin: n.skin,
            max_overlap_fraction: n.max_overlap_fraction,
            membrane_interval: i64::from(n.membrane_interval),
            ramp: n.ramp,
            membrane_at_stage_start: n.membrane_at_stage_start,
            membrane_reference: n.membrane_reference,
            relaxation: RawRelaxation::default(),
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawRelaxation {
    force_tolerance: f64,
    kinetic_tolerance: f64,
    check_interval: i64,
    max_time: f64,
    strain_cap: f64,
}

impl Default for RawRelaxation {
    fn default() -> Self {
        let r = Relaxation::default();
        RawRelaxation {
            force_tolerance: r.force_tolerance,
            kinetic_tolerance: r.kinetic_tolerance,
            check_interval: i64::from(r.check_interval),
            max_time: r.max_time,
            strain_cap: r.strain_cap,
        }
    }
}

/// Ramp time of a loading stage when the file gives none: one loading time t0.
const DEFAULT_RAMP_TIME: f64 = 1.0;

/// Internally tagged by `kind`; `deny_unknown_fields` applies to each variant's own keys, so a
/// key another kind would accept (e.g. `sigma3` in an `axial` stage) is refused by name.
///
/// serde buffers an internally tagged table before it picks the variant, so toml cannot point at
/// the key inside it (it points at the first `[[stages]]` header, whichever stage is wrong), and
/// a value of the wrong type would be reported without its key. So each stage is read from its
/// own table, and the error names the stage and where its table starts
/// ([`RawScene::parse_stages`]); each field is read through a function that puts the key into
/// the message.
#[derive(Debug, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawStage {
    Isotropic {
        #[serde(deserialize_with = "keyed::pressure")]
        pressure: f64,
        #[serde(
            default,
            deserialize_with = "keyed::name",
            skip_serializing_if = "Option::is_none"
        )]
        name: Option<String>,
        #[serde(
            default,
            deserialize_with = "keyed::ramp_time",
            skip_serializing_if = "Option::is_none"
        )]
        ramp_time: Option<f64>,
        #[serde(
            default,
            deserialize_with = "keyed::relax",
            skip_serializing_if = "Option::is_none"
        )]
        relax: Option<bool>,
    },
    Axial {
        #[serde(deserialize_with = "keyed::sigma1")]
        sigma1: f64,
        #[serde(
            default,
            deserialize_with = "keyed::name",
            skip_serializing_if = "Option::is_none"
        )]
        name: Option<String>,
        #[serde(
            default,
            deserialize_with = "keyed::ramp_time",
            skip_serializing_if = "Option::is_none"
        )]
        ramp_time: Option<f64>,
        #[serde(
            default,
            deserialize_with = "keyed::relax",
            skip_serializing_if = "Option::is_none"
        )]
        relax: Option<bool>,
    },
    Lateral {
        #[serde(deserialize_with = "keyed::sigma3")]
        sigma3: f64,
        #[serde(
            default,
            deserialize_with = "keyed::name",
            skip_serializing_if = "Option::is_none"
        )]
        name: Option<String>,
        #[serde(
            default,
            deserialize_with = "keyed::ramp_time",
            skip_serializing_if = "Option::is_none"
        )]
        ramp_time: Option<f64>,
        #[serde(
            default,
            deserialize_with = "keyed::relax",
            skip_serializing_if = "Option::is_none"
        )]
        relax: Option<bool>,
    },
    Stress {
        #[serde(deserialize_with = "keyed::sigma1")]
        sigma1: f64,
        #[serde(deserialize_with = "keyed::sigma3")]
        sigma3: f64,
        #[serde(
            default,
            deserialize_with = "keyed::name",
            skip_serializing_if = "Option::is_none"
        )]
        name: Option<String>,
        #[serde(
            default,
            deserialize_with = "keyed::ramp_time",
            skip_serializing_if = "Option::is_none"
        )]
        ramp_time: Option<f64>,
        #[serde(
            default,
            deserialize_with = "keyed::relax",
            skip_serializing_if = "Option::is_none"
        )]
        relax: Option<bool>,
    },
    /// Holds the stress; a ramp time or `relax = false` would mean nothing, so only a name is
    /// accepted.
    Relax {
        #[serde(
            default,
            deserialize_with = "keyed::name",
            skip_serializing_if = "Option::is_none"
        )]
        name: Option<String>,
    },
}

/// Deserialisers of the stage fields that name their key in a type error, e.g.
/// "`sigma1`: invalid type: string "x", expected f64".
mod keyed {
    use serde::{Deserialize, Deserializer, de::Error};

    fn named<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
        deserializer: D,
        key: &str,
    ) -> Result<T, D::Error> {
        T::deserialize(deserializer).map_err(|err| D::Error::custom(format!("`{key}`: {err}")))
    }

    macro_rules! keyed {
        ($($key:ident: $ty:ty),* $(,)?) => {$(
            pub(super) fn $key<'de, D: Deserializer<'de>>(deserializer: D) -> Result<$ty, D::Error> {
                named(deserializer, stringify!($key))
            }
        )*};
    }

    keyed! {
        pressure: f64,
        sigma1: f64,
        sigma3: f64,
        name: Option<String>,
        ramp_time: Option<f64>,
        relax: Option<bool>,
    }
}

#[derive(Debug, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawRecording {
    #[serde(skip_serializing_if = "Option::is_none")]
    file: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    particles: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    contacts: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    membrane: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    state: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    checkpoint: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    compression: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    chunk_kib: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    buffer_mib: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    drop_when_behind: Option<Vec<String>>,
}

fn validate_recording(check: &mut Checker, raw: &RawRecording) -> Recording {
    let d = Recording::default();
    let policy = |check: &mut Checker, key: &str, value: &Option<String>, default: TopicPolicy| {
        match value {
            None => default,
            Some(text) => TopicPolicy::parse(text).unwrap_or_else(|| {
                check.push(
                    format!("recording.{key}"),
                    format!("{text:?}"),
                    "\"off\", \"relaxed\", \"every step\" or \"every N steps\" with N ≥ 1",
                );
                default
            }),
        }
    };
    let file = match &raw.file {
        Some(f) if f.trim().is_empty() || f.contains('/') => {
            check.push(
                "recording.file",
                format!("{f:?}"),
                "a non-empty file name (no directory)",
            );
            d.file.clone()
        }
        Some(f) => f.clone(),
        None => d.file.clone(),
    };
    let compression = match &raw.compression {
        None => d.compression,
        Some(text) => Compression::parse(text).unwrap_or_else(|| {
            check.push(
                "recording.compression",
                format!("{text:?}"),
                format!(
                    "\"zstd N\" with {} ≤ N ≤ {}, N ≠ 0 (\"zstd\" is \"zstd 3\"), \"lz4\" or \"none\"",
                    Compression::ZSTD_LEVELS.start(),
                    Compression::ZSTD_LEVELS.end()
                ),
            );
            d.compression
        }),
    };
    let within = |check: &mut Checker,
                  key: &str,
                  value: Option<i64>,
                  range: &std::ops::RangeInclusive<u32>,
                  default: u32,
                  unit: &str| {
        match value {
            None => default,
            Some(v) => match u32::try_from(v) {
                Ok(v) if range.contains(&v) => v,
                _ => {
                    check.push(
                        format!("recording.{key}"),
                        v.to_string(),
                        format!("{} ≤ {key} ≤ {} ({unit})", range.start(), range.end()),
                    );
                    default
                }
            },
        }
    };
    let chunk_kib = within(
        check,
        "chunk_kib",
        raw.chunk_kib,
        &Recording::CHUNK_KIB,
        d.chunk_kib,
        "KiB",
    );
    let buffer_mib = within(
        check,
        "buffer_mib",
        raw.buffer_mib,
        &Recording::BUFFER_MIB,
        d.buffer_mib,
        "MiB",
    );
    if u64::from(buffer_mib) * 1024 < 4 * u64::from(chunk_kib) {
        check.push(
            "recording.buffer_mib",
            buffer_mib.to_string(),
            format!(
                "at least 4 chunks of recording.chunk_kib = {chunk_kib}, so that chunks are \
                 compressed side by side: buffer_mib ≥ {}",
                (4 * u64::from(chunk_kib)).div_ceil(1024)
            ),
        );
    }
    let mut drop_when_behind: Vec<String> = Vec::new();
    for name in raw.drop_when_behind.iter().flatten() {
        let name = name.trim().trim_start_matches('/');
        if !Recording::DROPPABLE.contains(&name) {
            check.push(
                "recording.drop_when_behind",
                format!("{name:?}"),
                format!(
                    "a list of topics among {} (events, checkpoints and the sample are never \
                     dropped)",
                    Recording::DROPPABLE.map(|t| format!("\"{t}\"")).join(", ")
                ),
            );
        } else if !drop_when_behind.iter().any(|t| t == name) {
            drop_when_behind.push(name.to_owned());
        }
    }
    Recording {
        file,
        compression,
        chunk_kib,
        buffer_mib,
        drop_when_behind,
        particles: policy(check, "particles", &raw.particles, d.particles),
        contacts: policy(check, "contacts", &raw.contacts, d.contacts),
        membrane: policy(check, "membrane", &raw.membrane, d.membrane),
        state: policy(check, "state", &raw.state, d.state),
        checkpoint: match policy(check, "checkpoint", &raw.checkpoint, d.checkpoint) {
            TopicPolicy::Every(n) => {
                check.push(
                    "recording.checkpoint",
                    format!("\"{}\"", TopicPolicy::Every(n).spelling()),
                    "\"off\" or \"relaxed\": checkpoints are taken at stage ends, where the \
                     membrane is rebuilt and a resumed run continues bit-identically",
                );
                d.checkpoint
            }
            p => p,
        },
    }
}

#[derive(Debug, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct RawOutput {
    #[serde(skip_serializing_if = "Option::is_none")]
    path: Option<String>,
}

impl RawStage {
    fn from_stage(stage: &Stage, material: &Material) -> RawStage {
        let name = Some(stage.name.clone());
        let ramp_time = Some(stage.ramp_time);
        let relax = Some(stage.relax);
        match stage.kind {
            StageKind::Isotropic { pressure } => RawStage::Isotropic {
                pressure: material.mpa(pressure),
                name,
                ramp_time,
                relax,
            },
            StageKind::Axial { sigma1 } => RawStage::Axial {
                sigma1: material.mpa(sigma1),
                name,
                ramp_time,
                relax,
            },
            StageKind::Lateral { sigma3 } => RawStage::Lateral {
                sigma3: material.mpa(sigma3),
                name,
                ramp_time,
                relax,
            },
            StageKind::Stress { sigma1, sigma3 } => RawStage::Stress {
                sigma1: material.mpa(sigma1),
                sigma3: material.mpa(sigma3),
                name,
                ramp_time,
                relax,
            },
            StageKind::Relax => RawStage::Relax { name },
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 2: validation into a `Scene`.

/// Collects problems; each check returns the value so that building the scene reads as one pass.
#[derive(Default)]
struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn push(
        &mut self,
        key: impl Into<String>,
        value: impl Into<String>,
        allowed: impl Into<String>,
    ) {
        self.problems.push(Problem {
            key: key.into(),
            value: value.into(),
            allowed: allowed.into(),
        });
    }

    /// A real number that must be finite and satisfy `ok`.
    fn real(&mut self, key: &str, value: f64, ok: impl Fn(f64) -> bool, allowed: &str) -> f64 {
        if !value.is_finite() {
            self.push(
                key,
                format_real(value),
                format!("a finite number, {allowed}"),
            );
        } else if !ok(value) {
            self.push(key, format_real(value), allowed);
        }
        value
    }

    fn positive(&mut self, key: &str, value: f64, allowed: &str) -> f64 {
        self.real(key, value, |x| x > 0.0, allowed)
    }

    /// A count read as a TOML integer that must lie in `1..=u32::MAX` (1 stands in when not).
    fn count(&mut self, key: &str, value: i64, allowed: &str) -> u32 {
        match u32::try_from(value) {
            Ok(v) if v >= 1 => v,
            _ => {
                self.push(key, value.to_string(), allowed);
                1
            }
        }
    }
}

/// Shortest representation that reads back to the same f64 (`inf`, `-inf`, `NaN` as Rust spells
/// them).
fn format_real(value: f64) -> String {
    // Rust's shortest round-trip form; in exponent form outside [1e-9, 1e16), where the plain
    // one prints hundreds of digits (1e308 MPa).
    if value == 0.0 || !value.is_finite() || (1e-9..1e16).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// A percentage with one decimal, or more when one decimal would round it onto the 1 % limit.
fn format_percent(fraction: f64, limit_percent: f64) -> String {
    let percent = 100.0 * fraction;
    for decimals in 1..=6 {
        let text = format!("{percent:.decimals$}");
        if text
            .parse::<f64>()
            .is_ok_and(|shown| shown != limit_percent)
        {
            return text;
        }
    }
    format!("{percent}")
}

impl RawScene<RawStage> {
    fn validate(self, source: &str, origin: &str) -> Result<Scene, SceneError> {
        let mut check = Checker::default();

        let sample = validate_sample(&mut check, &self.sample);
        let material = validate_material(&mut check, &self.material);
        let numerics = validate_numerics(&mut check, &self.numerics);
        let failure = self
            .failure
            .as_ref()
            .map(|f| validate_failure(&mut check, f, &self.material));
        let study = self
            .study
            .as_ref()
            .map(|st| validate_study(&mut check, st, &self.material));
        let stages = if failure.is_some() || study.is_some() {
            if !self.stages.is_empty() {
                check.push(
                    "stages",
                    format!("{} [[stages]] tables", self.stages.len()),
                    "no [[stages]] in a scene with [failure] or [study]: each run makes its own \
                     (isotropic compression to p − q, axial loading to p + q)",
                );
            }
            Vec::new()
        } else {
            validate_stages(&mut check, self.stages, &self.material)
        };
        let recording = validate_recording(&mut check, &self.recording);
        let probe = self.probe.as_ref().map(|p| validate_probe(&mut check, p));
        if study.is_some() && failure.is_some() {
            check.push(
                "failure",
                "[failure] and [study]",
                "the study's own failure searches (study.failure_pressures) instead of [failure]",
            );
        }
        if probe.is_some() && failure.is_some() {
            check.push(
                "probe",
                "[probe] and [failure]",
                "one of the two protocols per scene",
            );
        }

        let path = match self.output.path {
            Some(p) if p.is_empty() => {
                check.push(
                    "output.path",
                    "\"\"",
                    "a non-empty path, or no key for the command's default",
                );
                None
            }
            p => p.map(PathBuf::from),
        };

        if !check.problems.is_empty() {
            return Err(SceneError::Invalid {
                origin: origin.to_string(),
                problems: check.problems,
            });
        }
        Ok(Scene {
            sample,
            material,
            numerics,
            stages,
            output: Output { path },
            recording,
            probe,
            failure,
            study,
            source: source.to_string(),
            origin: origin.to_string(),
        })
    }
}

fn validate_probe(check: &mut Checker, raw: &RawProbe) -> Probe {
    Probe {
        directions: check.count("probe.directions", raw.directions, "directions ≥ 1"),
        magnitude: check.real(
            "probe.magnitude",
            raw.magnitude,
            |x| x > 0.0 && x <= 0.1,
            "0 < |dσ|/p ≤ 0.1 (an increment, not a new stress state)",
        ),
        ramp_time: check.positive("probe.ramp_time", raw.ramp_time, "ramp_time > 0 (t0)"),
        hold_time: check.positive("probe.hold_time", raw.hold_time, "hold_time > 0 (t0)"),
        noise: raw.noise,
    }
}

fn validate_failure(
    check: &mut Checker,
    raw: &RawFailure,
    material: &RawMaterial,
) -> FailureSearch {
    let k_n = (material.k_n.is_finite() && material.k_n > 0.0).then_some(material.k_n);
    let q_over_p_max = check.real(
        "failure.q_over_p_max",
        raw.q_over_p_max,
        |x| x > 0.0 && x <= 1.0,
        "0 < q/p ≤ 1 (q = p means σ3 = 0; the membrane cannot pull)",
    );
    if raw.pressures.is_empty() {
        check.push(
            "failure.pressures",
            "[]",
            "at least one pressure p > 0 (MPa)",
        );
    }
    let mut pressures = Vec::with_capacity(raw.pressures.len());
    for (k, &p) in raw.pressures.iter().enumerate() {
        let key = format!("failure.pressures[{k}]");
        if !(p.is_finite() && p > 0.0) {
            check.push(&key, format!("{} MPa", format_real(p)), "p > 0 (MPa)");
            continue;
        }
        // The largest stress of the search is σ1 = p + q_max.
        let top = p * (1.0 + q_over_p_max.clamp(0.0, 1.0));
        check_stress(
            check,
            &format!("{key} · (1 + failure.q_over_p_max), the largest σ1 of the search,"),
            top,
            k_n,
            material.allow_large_overlap,
        );
        pressures.push(k_n.map_or(0.0, |k_n| p / k_n));
    }
    if pressures.windows(2).any(|w| w[1] <= w[0]) {
        check.push(
            "failure.pressures",
            format!("{:?}", raw.pressures),
            "pressures in ascending order without repeats",
        );
    }
    FailureSearch {
        pressures,
        tolerance: check.real(
            "failure.tolerance",
            raw.tolerance,
            |x| x > 0.0 && x < 1.0,
            "0 < tolerance < 1 (units of p)",
        ),
        q_over_p_max,
        ramp_time: check.positive("failure.ramp_time", raw.ramp_time, "ramp_time > 0 (t0)"),
    }
}

fn validate_study(check: &mut Checker, raw: &RawStudy, material: &RawMaterial) -> StudySpec {
    let k_n = (material.k_n.is_finite() && material.k_n > 0.0).then_some(material.k_n);
    let mut seeds = Vec::new();
    if raw.seeds.is_empty() {
        check.push("study.seeds", "[]", "at least one seed ≥ 0");
    }
    for (k, &seed) in raw.seeds.iter().enumerate() {
        match u64::try_from(seed) {
            Ok(s) if !seeds.contains(&s) => seeds.push(s),
            Ok(_) => check.push(format!("study.seeds[{k}]"), seed.to_string(), "no repeats"),
            Err(_) => check.push(format!("study.seeds[{k}]"), seed.to_string(), "seed ≥ 0"),
        }
    }
    let mut q_over_p = Vec::new();
    if raw.q_over_p.is_empty() {
        check.push("study.q_over_p", "[]", "at least one ratio 0 ≤ q/p < 1");
    }
    for (k, &r) in raw.q_over_p.iter().enumerate() {
        q_over_p.push(check.real(
            &format!("study.q_over_p[{k}]"),
            r,
            |x| (0.0..1.0).contains(&x),
            "0 ≤ q/p < 1",
        ));
    }
    let top = q_over_p.iter().copied().fold(0.0, Real::max);
    let mut pressures = |key: &str, list: &[f64], top: Real, required: bool| -> Vec<Real> {
        if required && list.is_empty() {
            check.push(key, "[]", "at least one pressure p > 0 (MPa)");
        }
        let mut out = Vec::new();
        for (k, &p) in list.iter().enumerate() {
            let key = format!("{key}[{k}]");
            if !(p.is_finite() && p > 0.0) {
                check.push(&key, format!("{} MPa", format_real(p)), "p > 0 (MPa)");
                continue;
            }
            check_stress(
                check,
                &format!("{key} · (1 + q/p), the largest σ1 it reaches,"),
                p * (1.0 + top),
                k_n,
                material.allow_large_overlap,
            );
            out.push(k_n.map_or(0.0, |k_n| p / k_n));
        }
        out
    };
    let probe_pressures = pressures("study.pressures", &raw.pressures, top, true);
    let failure_pressures = pressures(
        "study.failure_pressures",
        &raw.failure_pressures,
        1.0,
        false,
    );
    StudySpec {
        seeds,
        pressures: probe_pressures,
        q_over_p,
        failure_pressures,
        failure_tolerance: check.real(
            "study.failure_tolerance",
            raw.failure_tolerance,
            |x| x > 0.0 && x < 1.0,
            "0 < tolerance < 1 (units of p)",
        ),
        ramp_time: check.positive("study.ramp_time", raw.ramp_time, "ramp_time > 0 (t0)"),
    }
}

fn validate_sample(check: &mut Checker, raw: &RawSample) -> SampleSpec {
    let nx = check.count(
        "sample.nx",
        raw.nx,
        &format!("nx ≥ 1 (and nx · ny ≤ {MAX_CELLS})"),
    );
    let ny = check.count(
        "sample.ny",
        raw.ny,
        &format!("ny ≥ 1 (and nx · ny ≤ {MAX_CELLS})"),
    );
    let cells = u64::from(nx) * u64::from(ny);
    if cells > MAX_CELLS {
        check.push(
            "sample.nx · sample.ny",
            format!("{nx} · {ny} = {cells} cells"),
            format!(
                "nx · ny ≤ {MAX_CELLS} cells (a cell needs about {} bytes while the sample is built)",
                crate::sample::BYTES_PER_CELL
            ),
        );
    }
    let seed = match u64::try_from(raw.seed) {
        Ok(seed) => seed,
        Err(_) => {
            check.push(
                "sample.seed",
                raw.seed.to_string(),
                format!("0 ≤ seed ≤ {}", i64::MAX),
            );
            0
        }
    };
    SampleSpec { nx, ny, seed }
}

fn validate_material(check: &mut Checker, raw: &RawMaterial) -> Material {
    Material {
        k_n_mpa: check.positive("material.k_n", raw.k_n, "k_n > 0 (MPa)"),
        gamma: check.real("material.gamma", raw.gamma, |x| x >= 0.0, "γ ≥ 0"),
        mu: check.real("material.mu", raw.mu, |x| x >= 0.0, "μ ≥ 0"),
        zeta: check.positive("material.zeta", raw.zeta, "ζ = k_t/k_n > 0"),
        lambda: check.real(
            "material.lambda",
            raw.lambda,
            |x| x > 0.0 && x <= 1.0,
            "0 < λ ≤ 1 (λ = t_s/t0; Table I: 8e-4)",
        ),
        theta_th: PI
            * check.real(
                "material.theta_th_over_pi",
                raw.theta_th_over_pi,
                |x| x > 0.0 && x <= 1.0,
                "0 < θ_th/π ≤ 1 (θ_th in units of π; Table I: 0.25, 1 gives the convex hull)",
            ),
        allow_large_overlap: raw.allow_large_overlap,
    }
}

fn validate_numerics(check: &mut Checker, raw: &RawNumerics) -> Numerics {
    let r = &raw.relaxation;
    Numerics {
        integrator: raw.integrator,
        steps_per_period: check.positive(
            "numerics.steps_per_period",
            raw.steps_per_period,
            "steps_per_period > 0 (dt = λ / steps_per_period)",
        ),
        skin: check.positive("numerics.skin", raw.skin, "skin > 0 (in units of ℓ0)"),
        max_overlap_fraction: check.real(
            "numerics.max_overlap_fraction",
            raw.max_overlap_fraction,
            |x| x > 0.0 && x <= 1.0,
            "0 < max_overlap_fraction ≤ 1",
        ),
        membrane_interval: check.count(
            "numerics.membrane_interval",
            raw.membrane_interval,
            &format!("1 ≤ membrane_interval ≤ {} steps", u32::MAX),
        ),
        ramp: raw.ramp,
        membrane_at_stage_start: raw.membrane_at_stage_start,
        membrane_reference: raw.membrane_reference,
        relaxation: Relaxation {
            force_tolerance: check.positive(
                "numerics.relaxation.force_tolerance",
                r.force_tolerance,
                "force_tolerance > 0",
            ),
            kinetic_tolerance: check.positive(
                "numerics.relaxation.kinetic_tolerance",
                r.kinetic_tolerance,
                "kinetic_tolerance > 0",
            ),
            check_interval: check.count(
                "numerics.relaxation.check_interval",
                r.check_interval,
                &format!("1 ≤ check_interval ≤ {} steps", u32::MAX),
            ),
            max_time: check.positive(
                "numerics.relaxation.max_time",
                r.max_time,
                "max_time > 0 (in units of t0)",
            ),
            strain_cap: check.positive(
                "numerics.relaxation.strain_cap",
                r.strain_cap,
                "strain_cap > 0",
            ),
        },
    }
}

fn validate_stages(check: &mut Checker, raw: Vec<RawStage>, material: &RawMaterial) -> Vec<Stage> {
    if raw.is_empty() {
        check.push(
            "stages",
            "[]",
            "at least one [[stages]] table, e.g. [[stages]] kind = \"isotropic\" pressure = 1.0",
        );
        return Vec::new();
    }
    // The ratio σ/k_n is only meaningful with a valid k_n (a bad k_n is reported on its own).
    let k_n = (material.k_n.is_finite() && material.k_n > 0.0).then_some(material.k_n);
    let mut names = HashSet::new();
    let mut stages = Vec::with_capacity(raw.len());

    for (index, stage) in raw.into_iter().enumerate() {
        let key = |field: &str| format!("stages[{index}].{field}");
        let mut stress = |field: &str, mpa: f64| {
            check_stress(check, &key(field), mpa, k_n, material.allow_large_overlap)
        };
        let (kind, name, ramp_time, relax) = match stage {
            RawStage::Isotropic {
                pressure,
                name,
                ramp_time,
                relax,
            } => {
                let pressure = stress("pressure", pressure);
                (StageKind::Isotropic { pressure }, name, ramp_time, relax)
            }
            RawStage::Axial {
                sigma1,
                name,
                ramp_time,
                relax,
            } => {
                let sigma1 = stress("sigma1", sigma1);
                (StageKind::Axial { sigma1 }, name, ramp_time, relax)
            }
            RawStage::Lateral {
                sigma3,
                name,
                ramp_time,
                relax,
            } => {
                let sigma3 = stress("sigma3", sigma3);
                (StageKind::Lateral { sigma3 }, name, ramp_time, relax)
            }
            RawStage::Stress {
                sigma1,
                sigma3,
                name,
                ramp_time,
                relax,
            } => {
                let sigma1 = stress("sigma1", sigma1);
                let sigma3 = stress("sigma3", sigma3);
                (StageKind::Stress { sigma1, sigma3 }, name, ramp_time, relax)
            }
            RawStage::Relax { name } => (StageKind::Relax, name, None, None),
        };

        let ramp_time = match kind {
            StageKind::Relax => 0.0,
            _ => check.positive(
                &key("ramp_time"),
                ramp_time.unwrap_or(DEFAULT_RAMP_TIME),
                "ramp_time > 0 (in units of t0)",
            ),
        };
        let name = match name {
            Some(name) if name.trim().is_empty() => {
                check.push(
                    key("name"),
                    format!("{name:?}"),
                    "a non-empty name, or no key for the default",
                );
                name
            }
            Some(name) => name,
            None => format!("stage {index}: {}", kind.name()),
        };
        if !names.insert(name.clone()) {
            check.push(
                key("name"),
                format!("{name:?}"),
                "a name no other stage has (recordings tell stages apart by name)",
            );
        }
        stages.push(Stage {
            name,
            kind,
            ramp_time,
            relax: relax.unwrap_or(true),
        });
    }
    stages
}

/// Checks a stress given in MPa and returns it as σ/k_n (0 when k_n itself is invalid, in which
/// case the scene is refused anyway).
fn check_stress(
    check: &mut Checker,
    key: &str,
    mpa: f64,
    k_n: Option<f64>,
    allow_large: bool,
) -> f64 {
    let over_k_n = k_n.map_or(0.0, |k_n| mpa / k_n);
    if !mpa.is_finite() {
        check.push(
            key,
            format!("{} MPa", format_real(mpa)),
            "a finite stress ≥ 0 MPa",
        );
    } else if mpa < 0.0 {
        check.push(
            key,
            format!("{} MPa", format_real(mpa)),
            "σ ≥ 0 MPa (compression is positive; the membrane cannot pull, so tension is \
             not supported)",
        );
    } else if let Some(k_n) = k_n
        && !allow_large
        && over_k_n > MAX_STRESS_OVER_K_N
    {
        let limit_percent = 100.0 * MAX_STRESS_OVER_K_N;
        check.push(
            key,
            format!(
                "{} MPa is {} % of k_n = {} MPa",
                format_real(mpa),
                format_percent(over_k_n, limit_percent),
                format_real(k_n)
            ),
            format!(
                "≤ {limit_percent} % of k_n (Sec. II C), or set material.allow_large_overlap = true"
            ),
        );
    } else if let Some(k_n) = k_n
        && mpa > 0.0
        && !(over_k_n >= MIN_STRESS_OVER_K_N)
    {
        check.push(
            key,
            format!(
                "{} MPa is {over_k_n:.1e} of k_n = {} MPa",
                format_real(mpa),
                format_real(k_n)
            ),
            format!(
                "0, or σ ≥ {MIN_STRESS_OVER_K_N:.0e} k_n = {} MPa (smaller overlaps drown in \
                 round-off and a stage never relaxes; scenes/README.md)",
                format_real(MIN_STRESS_OVER_K_N * k_n)
            ),
        );
    }
    over_k_n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_never_rounds_onto_the_limit() {
        assert_eq!(format_percent(0.02, 1.0), "2.0");
        assert_eq!(format_percent(0.010004, 1.0), "1.0004");
        assert_eq!(format_percent(0.0125, 1.0), "1.2");
    }

    #[test]
    fn problem_display() {
        let p = Problem {
            key: "material.mu".into(),
            value: "-0.1".into(),
            allowed: "μ ≥ 0".into(),
        };
        assert_eq!(p.to_string(), "material.mu = -0.1: allowed μ ≥ 0");
    }
}
