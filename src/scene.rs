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
//! # stress_tolerance = 1e-3   # |Love − applied| / applied (> 0); absent: not checked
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
//! direct_io = true            # past the page cache where the file system allows (Linux)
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

mod error;
mod raw;
mod rules;
mod sections;
mod validate;

use std::path::{Path, PathBuf};

use crate::contact::law::ContactParameters;
use crate::dynamics::EngineConfig;
use crate::math::Real;
use crate::sample::SampleSpec;

pub use crate::protocol::loading::{MembraneAtStageStart, MembraneReference};
pub use error::{Problem, SceneError};
use raw::RawScene;
pub use sections::{
    FailureSearch, Material, Numerics, Output, PROBE_RAMP_TIME, Probe, Recording, Relaxation,
    Stage, StageKind, StudySpec, TopicPolicy, drive_stages,
};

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

/// Name of the stage [`Scene::with_probe_hold`] adds.
pub const PROBE_HOLD_STAGE: &str = "probe base: hold";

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
