//! Stage 1 of reading a scene: the file as serde reads it, refusing unknown keys and filling in
//! the defaults; and back, the resolved configuration a recording stores. Integers are read as
//! i64 (TOML's integer) so that a negative or too large count is a validation problem with the
//! key's name, not a parse error.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::Scene;
use super::rules::count_or_one;
use super::sections::{DEFAULT_RAMP_TIME, Material, Numerics, Probe, Relaxation, Stage, StageKind};
use crate::dynamics::IntegratorKind;
use crate::protocol::loading::{MembraneAtStageStart, MembraneReference};
use crate::protocol::ramp::RampProfile;
use crate::sample::SampleSpec;

/// The whole file. The stages are first read as plain tables with their place in the text,
/// then each one as a [`RawStage`] (see there why).
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScene<S> {
    #[serde(default)]
    pub(super) sample: RawSample,
    #[serde(default)]
    pub(super) material: RawMaterial,
    #[serde(default)]
    pub(super) numerics: RawNumerics,
    #[serde(default = "Vec::new")]
    pub(super) stages: Vec<S>,
    #[serde(default)]
    pub(super) output: RawOutput,
    #[serde(default)]
    pub(super) recording: RawRecording,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) probe: Option<RawProbe>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) failure: Option<RawFailure>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) study: Option<RawStudy>,
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawStudy {
    pub(super) seeds: Vec<i64>,
    /// MPa.
    pub(super) pressures: Vec<f64>,
    pub(super) q_over_p: Vec<f64>,
    #[serde(default)]
    pub(super) failure_pressures: Vec<f64>,
    #[serde(default = "default_study_failure_tolerance")]
    pub(super) failure_tolerance: f64,
    #[serde(default = "default_ramp_time")]
    pub(super) ramp_time: f64,
}

fn default_study_failure_tolerance() -> f64 {
    0.02
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawProbe {
    pub(super) directions: i64,
    pub(super) magnitude: f64,
    pub(super) ramp_time: f64,
    pub(super) hold_time: f64,
    pub(super) noise: bool,
}

impl Default for RawProbe {
    fn default() -> Self {
        RawProbe::from(&Probe::default())
    }
}

impl From<&Probe> for RawProbe {
    fn from(p: &Probe) -> Self {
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
pub(super) struct RawFailure {
    /// MPa.
    pub(super) pressures: Vec<f64>,
    #[serde(default = "default_failure_tolerance")]
    pub(super) tolerance: f64,
    #[serde(default = "default_q_over_p_max")]
    pub(super) q_over_p_max: f64,
    #[serde(default = "default_ramp_time")]
    pub(super) ramp_time: f64,
}

/// Once [`rules::PROBE`](super::rules::PROBE) holds.
impl From<&RawProbe> for Probe {
    fn from(raw: &RawProbe) -> Self {
        Probe {
            directions: count_or_one(raw.directions),
            magnitude: raw.magnitude,
            ramp_time: raw.ramp_time,
            hold_time: raw.hold_time,
            noise: raw.noise,
        }
    }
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
    pub(super) fn parse_stages(self, text: &str) -> Result<RawScene<RawStage>, String> {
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
pub(super) struct RawSample {
    pub(super) nx: i64,
    pub(super) ny: i64,
    pub(super) seed: i64,
}

impl Default for RawSample {
    fn default() -> Self {
        RawSample::from(&SampleSpec::default())
    }
}

impl From<&SampleSpec> for RawSample {
    fn from(spec: &SampleSpec) -> Self {
        RawSample {
            nx: i64::from(spec.nx),
            ny: i64::from(spec.ny),
            // Validation admits only seeds that came from a (non-negative) TOML integer.
            seed: i64::try_from(spec.seed).unwrap_or(i64::MAX),
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawMaterial {
    pub(super) k_n: f64,
    pub(super) gamma: f64,
    pub(super) mu: f64,
    pub(super) zeta: f64,
    pub(super) lambda: f64,
    pub(super) theta_th_over_pi: f64,
    pub(super) allow_large_overlap: bool,
}

impl Default for RawMaterial {
    fn default() -> Self {
        RawMaterial::from(&Material::default())
    }
}

/// In the file's units: θ_th in units of π.
impl From<&Material> for RawMaterial {
    fn from(m: &Material) -> Self {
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
pub(super) struct RawNumerics {
    pub(super) integrator: IntegratorKind,
    pub(super) steps_per_period: f64,
    pub(super) skin: f64,
    pub(super) max_overlap_fraction: f64,
    pub(super) membrane_interval: i64,
    pub(super) ramp: RampProfile,
    pub(super) membrane_at_stage_start: MembraneAtStageStart,
    pub(super) membrane_reference: MembraneReference,
    pub(super) relaxation: RawRelaxation,
}

/// Once [`rules::MATERIAL`](super::rules::MATERIAL) holds.
impl From<&RawMaterial> for Material {
    fn from(raw: &RawMaterial) -> Self {
        Material {
            k_n_mpa: raw.k_n,
            gamma: raw.gamma,
            mu: raw.mu,
            zeta: raw.zeta,
            lambda: raw.lambda,
            theta_th: PI * raw.theta_th_over_pi,
            allow_large_overlap: raw.allow_large_overlap,
        }
    }
}

impl Default for RawNumerics {
    fn default() -> Self {
        RawNumerics::from(&Numerics::default())
    }
}

impl From<&Numerics> for RawNumerics {
    fn from(n: &Numerics) -> Self {
        RawNumerics {
            integrator: n.integrator,
            steps_per_period: n.steps_per_period,
            skin: n.skin,
            max_overlap_fraction: n.max_overlap_fraction,
            membrane_interval: i64::from(n.membrane_interval),
            ramp: n.ramp,
            membrane_at_stage_start: n.membrane_at_stage_start,
            membrane_reference: n.membrane_reference,
            relaxation: RawRelaxation::from(&n.relaxation),
        }
    }
}

#[derive(Debug, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawRelaxation {
    pub(super) force_tolerance: f64,
    pub(super) kinetic_tolerance: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) stress_tolerance: Option<f64>,
    pub(super) check_interval: i64,
    pub(super) max_time: f64,
    pub(super) strain_cap: f64,
}

/// Once [`rules::NUMERICS`](super::rules::NUMERICS) holds.
impl From<&RawNumerics> for Numerics {
    fn from(raw: &RawNumerics) -> Self {
        let r = &raw.relaxation;
        Numerics {
            integrator: raw.integrator,
            steps_per_period: raw.steps_per_period,
            skin: raw.skin,
            max_overlap_fraction: raw.max_overlap_fraction,
            membrane_interval: count_or_one(raw.membrane_interval),
            ramp: raw.ramp,
            membrane_at_stage_start: raw.membrane_at_stage_start,
            membrane_reference: raw.membrane_reference,
            relaxation: Relaxation {
                force_tolerance: r.force_tolerance,
                kinetic_tolerance: r.kinetic_tolerance,
                stress_tolerance: r.stress_tolerance,
                check_interval: count_or_one(r.check_interval),
                max_time: r.max_time,
                strain_cap: r.strain_cap,
            },
        }
    }
}

impl Default for RawRelaxation {
    fn default() -> Self {
        RawRelaxation::from(&Relaxation::default())
    }
}

impl From<&Relaxation> for RawRelaxation {
    fn from(r: &Relaxation) -> Self {
        RawRelaxation {
            force_tolerance: r.force_tolerance,
            kinetic_tolerance: r.kinetic_tolerance,
            stress_tolerance: r.stress_tolerance,
            check_interval: i64::from(r.check_interval),
            max_time: r.max_time,
            strain_cap: r.strain_cap,
        }
    }
}

/// Declares `RawStage`, one stage table as serde reads it, and its conversions from and to a
/// [`Stage`]: one line per loading kind with its stress keys.
///
/// Internally tagged by `kind`; `deny_unknown_fields` applies to each variant's own keys, so a
/// key another kind would accept (e.g. `sigma3` in an `axial` stage) is refused by name.
///
/// serde buffers an internally tagged table before it picks the variant, so toml cannot point at
/// the key inside it (it points at the first `[[stages]]` header, whichever stage is wrong), and
/// a value of the wrong type would be reported without its key. So each stage is read from its
/// own table, and the error names the stage and where its table starts
/// ([`RawScene::parse_stages`]); each field is read through a function of [`keyed`] that puts
/// the key into the message.
///
/// A loading stage has its stress keys and the optional `name`, `ramp_time` and `relax`; a
/// `relax` stage holds the stress, where a ramp time or `relax = false` would mean nothing, so
/// it accepts only a name.
macro_rules! raw_stage {
    ($($kind:ident { $($stress:ident: $keyed:tt),+ }),+ $(,)?) => {
        #[derive(Debug, Deserialize, Serialize)]
        #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
        pub(super) enum RawStage {
            $($kind {
                $(#[serde(deserialize_with = $keyed)] $stress: f64,)+
                #[serde(default, deserialize_with = "keyed::name")]
                name: Option<String>,
                #[serde(default, deserialize_with = "keyed::ramp_time")]
                ramp_time: Option<f64>,
                #[serde(default, deserialize_with = "keyed::relax")]
                relax: Option<bool>,
            },)+
            Relax {
                #[serde(default, deserialize_with = "keyed::name")]
                name: Option<String>,
            },
        }

        impl RawStage {
            /// The stage in the file's form, its stresses in MPa and every key written out.
            fn from_stage(stage: &Stage, material: &Material) -> RawStage {
                let name = Some(stage.name.clone());
                match stage.kind {
                    $(StageKind::$kind { $($stress),+ } => RawStage::$kind {
                        $($stress: material.mpa($stress),)+
                        name,
                        ramp_time: Some(stage.ramp_time),
                        relax: Some(stage.relax),
                    },)+
                    StageKind::Relax => RawStage::Relax { name },
                }
            }

            /// The stage's kind, each stress (MPa) turned into the kind's by `stress(key, mpa)`,
            /// and the keys the file may leave out: name, ramp time, relax.
            pub(super) fn into_parts(
                self,
                mut stress: impl FnMut(&str, f64) -> f64,
            ) -> (StageKind, Option<String>, Option<f64>, Option<bool>) {
                match self {
                    $(RawStage::$kind { $($stress,)+ name, ramp_time, relax } => (
                        StageKind::$kind { $($stress: stress(stringify!($stress), $stress)),+ },
                        name,
                        ramp_time,
                        relax,
                    ),)+
                    RawStage::Relax { name } => (StageKind::Relax, name, None, None),
                }
            }
        }
    };
}

raw_stage! {
    Isotropic { pressure: "keyed::pressure" },
    Axial { sigma1: "keyed::sigma1" },
    Lateral { sigma3: "keyed::sigma3" },
    Stress { sigma1: "keyed::sigma1", sigma3: "keyed::sigma3" },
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
pub(super) struct RawRecording {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) file: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) particles: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) contacts: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) membrane: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) state: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) checkpoint: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) compression: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) chunk_kib: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) buffer_mib: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) drop_when_behind: Option<Vec<String>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) direct_io: Option<bool>,
}

#[derive(Debug, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawOutput {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) path: Option<String>,
}

impl Scene {
    /// The scene with every default filled in, as TOML in the file format (stresses in MPa,
    /// θ_th in units of π): the "resolved configuration" a recording stores beside the source.
    /// It parses back to the same scene, up to rounding in the unit conversions (MPa ↔ σ/k_n,
    /// θ_th ↔ θ_th/π).
    pub fn resolved_toml(&self) -> String {
        let m = &self.material;
        let recording = &self.recording;
        let raw: RawScene<RawStage> = RawScene {
            sample: RawSample::from(&self.sample),
            material: RawMaterial::from(m),
            numerics: RawNumerics::from(&self.numerics),
            stages: self
                .stages
                .iter()
                .map(|s| RawStage::from_stage(s, m))
                .collect(),
            output: RawOutput {
                path: self.output.path.as_ref().map(|p| p.display().to_string()),
            },
            recording: RawRecording {
                file: Some(recording.file.clone()),
                particles: Some(recording.particles.spelling()),
                contacts: Some(recording.contacts.spelling()),
                membrane: Some(recording.membrane.spelling()),
                state: Some(recording.state.spelling()),
                checkpoint: Some(recording.checkpoint.spelling()),
                compression: Some(recording.compression.spelling()),
                chunk_kib: Some(i64::from(recording.chunk_kib)),
                buffer_mib: Some(i64::from(recording.buffer_mib)),
                drop_when_behind: Some(recording.drop_when_behind.clone()),
                direct_io: Some(recording.direct_io),
            },
            probe: self.probe.as_ref().map(RawProbe::from),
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
