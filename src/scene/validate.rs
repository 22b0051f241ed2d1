//! Stage 2 of reading a scene: validation of the raw file into a [`Scene`], collecting every
//! problem of the file at once, section by section in the order of the file's documentation.
//! The range of each number is a rule of [`super::rules`]; what involves several keys or a list
//! (stresses against k_n, the stages, the recording's topics) is checked here.

use std::collections::HashSet;
use std::path::PathBuf;

use super::error::SceneError;
use super::raw::{
    RawFailure, RawMaterial, RawNumerics, RawProbe, RawRecording, RawSample, RawScene, RawStage,
    RawStudy,
};
use super::rules::{self, Checker, format_real};
use super::sections::{
    DEFAULT_RAMP_TIME, FailureSearch, Material, Numerics, Output, Probe, Recording, Stage,
    StageKind, StudySpec, TopicPolicy,
};
use super::{MAX_STRESS_OVER_K_N, MIN_STRESS_OVER_K_N, Scene};
use crate::math::Real;
use crate::record::Compression;
use crate::sample::{MAX_CELLS, SampleSpec};

impl RawScene<RawStage> {
    pub(super) fn validate(self, source: &str, origin: &str) -> Result<Scene, SceneError> {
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
    check.rules(raw, &rules::PROBE);
    Probe::from(raw)
}

fn validate_failure(
    check: &mut Checker,
    raw: &RawFailure,
    material: &RawMaterial,
) -> FailureSearch {
    check.rules(raw, &rules::FAILURE_BRACKET);
    // The largest stress of the search is σ1 = p + q_max.
    let pressures = validate_pressures(
        check,
        "failure.pressures",
        &raw.pressures,
        true,
        raw.q_over_p_max.clamp(0.0, 1.0),
        "failure.q_over_p_max), the largest σ1 of the search",
        material,
    );
    if pressures.windows(2).any(|w| w[1] <= w[0]) {
        check.push(
            "failure.pressures",
            format!("{:?}", raw.pressures),
            "pressures in ascending order without repeats",
        );
    }
    check.rules(raw, &rules::FAILURE);
    FailureSearch {
        pressures,
        tolerance: raw.tolerance,
        q_over_p_max: raw.q_over_p_max,
        ramp_time: raw.ramp_time,
    }
}

fn validate_study(check: &mut Checker, raw: &RawStudy, material: &RawMaterial) -> StudySpec {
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
    if raw.q_over_p.is_empty() {
        check.push("study.q_over_p", "[]", "at least one ratio 0 ≤ q/p < 1");
    }
    for (k, &r) in raw.q_over_p.iter().enumerate() {
        check.real(
            &format!("study.q_over_p[{k}]"),
            r,
            rules::RATIO,
            "0 ≤ q/p < 1",
        );
    }
    let top = raw.q_over_p.iter().copied().fold(0.0, Real::max);
    let reaches = "q/p), the largest σ1 it reaches";
    let pressures = validate_pressures(
        check,
        "study.pressures",
        &raw.pressures,
        true,
        top,
        reaches,
        material,
    );
    let failure_pressures = validate_pressures(
        check,
        "study.failure_pressures",
        &raw.failure_pressures,
        false,
        1.0,
        reaches,
        material,
    );
    check.rules(raw, &rules::STUDY);
    StudySpec {
        seeds,
        pressures,
        q_over_p: raw.q_over_p.clone(),
        failure_pressures,
        failure_tolerance: raw.failure_tolerance,
        ramp_time: raw.ramp_time,
    }
}

/// A list of pressures p in MPa, as σ/k_n: each > 0, and the largest σ1 it drives the sample
/// to, p · (1 + q/p) at the largest `q_over_p`, a stress the scene may apply. That σ1 is named
/// in the message as "key[k] · (1 + `reaches`,". A `required` list may not be empty.
fn validate_pressures(
    check: &mut Checker,
    key: &str,
    list: &[f64],
    required: bool,
    q_over_p: Real,
    reaches: &str,
    material: &RawMaterial,
) -> Vec<Real> {
    let k_n = valid_k_n(material);
    if required && list.is_empty() {
        check.push(key, "[]", "at least one pressure p > 0 (MPa)");
    }
    let mut pressures = Vec::with_capacity(list.len());
    for (k, &p) in list.iter().enumerate() {
        let key = format!("{key}[{k}]");
        if !(p.is_finite() && p > 0.0) {
            check.push(&key, format!("{} MPa", format_real(p)), "p > 0 (MPa)");
            continue;
        }
        check_stress(
            check,
            &format!("{key} · (1 + {reaches},"),
            p * (1.0 + q_over_p),
            k_n,
            material.allow_large_overlap,
        );
        pressures.push(k_n.map_or(0.0, |k_n| p / k_n));
    }
    pressures
}

/// k_n when it is valid: the ratio σ/k_n is only meaningful then (a bad k_n is reported on its
/// own).
fn valid_k_n(material: &RawMaterial) -> Option<f64> {
    (material.k_n.is_finite() && material.k_n > 0.0).then_some(material.k_n)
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
    check.rules(raw, &rules::MATERIAL);
    Material::from(raw)
}

fn validate_numerics(check: &mut Checker, raw: &RawNumerics) -> Numerics {
    check.rules(raw, &rules::NUMERICS);
    // Optional: absent, the stress is not checked.
    if let Some(x) = raw.relaxation.stress_tolerance {
        check.real(
            "numerics.relaxation.stress_tolerance",
            x,
            rules::POSITIVE,
            "stress_tolerance > 0 (relative to the larger applied stress), or no key to leave \
             the stress unchecked",
        );
    }
    Numerics::from(raw)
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
    let k_n = valid_k_n(material);
    let mut names = HashSet::new();
    let mut stages = Vec::with_capacity(raw.len());

    for (index, stage) in raw.into_iter().enumerate() {
        let key = |field: &str| format!("stages[{index}].{field}");
        let (kind, name, ramp_time, relax) = stage.into_parts(|field, mpa| {
            check_stress(check, &key(field), mpa, k_n, material.allow_large_overlap)
        });

        let ramp_time = match kind {
            StageKind::Relax => 0.0,
            _ => check.real(
                &key("ramp_time"),
                ramp_time.unwrap_or(DEFAULT_RAMP_TIME),
                rules::POSITIVE,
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
        && over_k_n < MIN_STRESS_OVER_K_N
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
        direct_io: raw.direct_io.unwrap_or(d.direct_io),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_never_rounds_onto_the_limit() {
        assert_eq!(format_percent(0.02, 1.0), "2.0");
        assert_eq!(format_percent(0.010004, 1.0), "1.0004");
        assert_eq!(format_percent(0.0125, 1.0), "1.2");
    }
}
