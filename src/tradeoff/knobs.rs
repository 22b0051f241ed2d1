//! The knobs that buy speed, and the settings of each that the tradeoff runs.
//!
//! Every setting changes one knob of the user's scene (the *base*), as a multiple of the base's
//! value, so the table reads "what this change costs and gains from where you are". The
//! reference is the base with every numerical knob at its finest level at once. Sample size is
//! different in kind: another size is another random packing, so its rows are compared with
//! the largest size instead (their error is the sample-to-sample scatter plus the size effect,
//! not a numerical error).

use serde::Serialize;

use crate::dynamics::IntegratorKind;
use crate::math::Real;
use crate::scene::{Probe, Scene};

/// A knob of the speed–accuracy trade.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Knob {
    /// λ = t_s/t0 (Table I): the loading rate against the particles' own time scale; dt ∝ λ,
    /// so the steps per t0 grow as 1/λ.
    Lambda,
    /// Steps per characteristic period λ (dt = λ / steps).
    Steps,
    /// Gear's fifth-order predictor–corrector or velocity Verlet.
    Integrator,
    /// The relaxation criterion: force tolerance × f, kinetic tolerance × f², stress tolerance × f.
    Relaxation,
    /// Steps between rebuilds of the membrane.
    Membrane,
    /// The probe's load and unload ramp (t0).
    Ramp,
    /// How long the base state relaxes before the probe (t0).
    Hold,
    /// The probe's |dσ| / p.
    Magnitude,
    /// Lattice cells nx × ny (the granularity 1/ny and shape ratio nx/ny stay as in the base
    /// when both are scaled alike).
    Size,
}

impl Knob {
    pub const ALL: [Knob; 9] = [
        Knob::Lambda,
        Knob::Steps,
        Knob::Integrator,
        Knob::Relaxation,
        Knob::Membrane,
        Knob::Ramp,
        Knob::Hold,
        Knob::Magnitude,
        Knob::Size,
    ];

    /// The name on the command line and in the tables.
    pub fn name(&self) -> &'static str {
        match self {
            Knob::Lambda => "lambda",
            Knob::Steps => "steps",
            Knob::Integrator => "integrator",
            Knob::Relaxation => "relaxation",
            Knob::Membrane => "membrane",
            Knob::Ramp => "ramp",
            Knob::Hold => "hold",
            Knob::Magnitude => "magnitude",
            Knob::Size => "size",
        }
    }

    pub fn parse(name: &str) -> Option<Knob> {
        Knob::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The knob's value in a scene, as the tables print it.
    pub fn value(&self, scene: &Scene) -> String {
        let n = &scene.numerics;
        let probe = scene.probe.unwrap_or_default();
        match self {
            Knob::Lambda => short(scene.material.lambda),
            Knob::Steps => format!("{}", n.steps_per_period),
            Knob::Integrator => n.integrator.name().to_string(),
            Knob::Relaxation => {
                let r = &n.relaxation;
                let tolerances = format!(
                    "{} / {}",
                    short(r.force_tolerance),
                    short(r.kinetic_tolerance)
                );
                match r.stress_tolerance {
                    Some(s) => format!("{tolerances} / {}", short(s)),
                    None => tolerances,
                }
            }
            Knob::Membrane => format!("{}", n.membrane_interval),
            Knob::Ramp => format!("{}", probe.ramp_time),
            Knob::Hold => format!("{}", probe.hold_time),
            Knob::Magnitude => short(probe.magnitude),
            Knob::Size => format!("{}x{}", scene.sample.nx, scene.sample.ny),
        }
    }
}

/// `x` in exponent form without the round-off of the multiplications that made it
/// (1e-1 / 1e-4, not 9.999999999999999e-5).
fn short(x: Real) -> String {
    let rounded: Real = format!("{x:.12e}").parse().unwrap_or(x);
    format!("{rounded:e}")
}

/// One scene to run: the base with one knob changed (or the reference).
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub knob: Knob,
    /// How the knob was changed, e.g. "×2" or "verlet".
    pub label: String,
    pub scene: Scene,
    /// The base's own value of the knob.
    pub is_base: bool,
}

/// A scene multiplier for one level, with the knob-specific rounding.
fn with_level(base: &Scene, knob: Knob, factor: Real) -> Scene {
    let mut s = base.clone();
    let probe = s.probe.get_or_insert_with(Probe::default);
    match knob {
        Knob::Lambda => s.material.lambda = (base.material.lambda * factor).min(1.0),
        Knob::Steps => s.numerics.steps_per_period = base.numerics.steps_per_period * factor,
        Knob::Relaxation => {
            let r = &mut s.numerics.relaxation;
            r.force_tolerance *= factor;
            r.kinetic_tolerance *= factor * factor;
            // The stress deviation's square is the oscillation's elastic share, as K/E is
            // its kinetic one.
            r.stress_tolerance = r.stress_tolerance.map(|s| s * factor);
        }
        Knob::Membrane => {
            let m = (Real::from(base.numerics.membrane_interval) * factor).round();
            s.numerics.membrane_interval = m.max(1.0) as u32;
        }
        Knob::Ramp => probe.ramp_time *= factor,
        Knob::Hold => probe.hold_time *= factor,
        Knob::Magnitude => probe.magnitude = (probe.magnitude * factor).min(0.1),
        Knob::Size => {
            let scale = |n: u32| ((Real::from(n) * factor).round() as u32).max(2);
            s.sample.nx = scale(base.sample.nx);
            s.sample.ny = scale(base.sample.ny);
        }
        Knob::Integrator => {}
    }
    s
}

/// The multipliers of a knob, coarse to fine (the last is its finest level; 1 is the base).
fn factors(knob: Knob) -> &'static [Real] {
    match knob {
        Knob::Lambda => &[4.0, 2.0, 1.0, 0.5],
        Knob::Steps => &[0.5, 1.0, 2.0],
        Knob::Relaxation => &[10.0, 1.0, 0.1],
        Knob::Membrane => &[4.0, 1.0, 0.0],
        Knob::Ramp => &[0.4, 1.0, 4.0],
        Knob::Hold => &[0.25, 1.0, 3.0],
        Knob::Magnitude => &[10.0, 1.0, 0.1],
        Knob::Size => &[0.5, 1.0, 2.0],
        Knob::Integrator => &[],
    }
}

fn label(knob: Knob, factor: Real) -> String {
    match (knob, factor) {
        (Knob::Membrane, f) if f == 0.0 => "every step".into(),
        (_, f) if f == 1.0 => "base".into(),
        (_, f) => format!("×{f}"),
    }
}

/// The settings of `knob` around `base`, coarse to fine, without repeats (e.g. a membrane
/// interval that is already 1).
pub fn settings(base: &Scene, knob: Knob) -> Vec<Setting> {
    let base = with_probe(base);
    let mut out: Vec<Setting> = Vec::new();
    if knob == Knob::Integrator {
        for kind in [IntegratorKind::Verlet, IntegratorKind::Gear5] {
            let mut s = base.clone();
            s.numerics.integrator = kind;
            out.push(Setting {
                knob,
                label: kind.name().into(),
                is_base: kind == base.numerics.integrator,
                scene: s,
            });
        }
        return out;
    }
    for &f in factors(knob) {
        let scene = with_level(&base, knob, f);
        if out.iter().any(|s| s.scene == scene) {
            continue;
        }
        out.push(Setting {
            knob,
            label: label(knob, f),
            is_base: scene == base,
            scene,
        });
    }
    out
}

/// The base scene with a probe (its own, or the defaults).
pub fn with_probe(base: &Scene) -> Scene {
    let mut s = base.clone();
    s.probe.get_or_insert_with(Probe::default);
    s
}

/// The reference: every numerical knob (all but sample size) at its finest level at once.
pub fn reference(base: &Scene) -> Scene {
    let mut s = with_probe(base);
    for knob in Knob::ALL.into_iter().filter(|&k| k != Knob::Size) {
        let finest = settings(&s, knob)
            .pop()
            .expect("every knob has a setting")
            .scene;
        s = finest;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Scene {
        Scene::from_toml_str(
            "[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n[probe]\ndirections = 8\n",
            "<test>",
        )
        .unwrap()
    }

    #[test]
    fn each_knob_has_the_base_once_and_ends_at_its_finest() {
        let b = base();
        for knob in Knob::ALL {
            let s = settings(&b, knob);
            assert_eq!(s.iter().filter(|x| x.is_base).count(), 1, "{knob:?}");
            assert!(s.len() >= 2, "{knob:?}");
            // Only the knob itself changes.
            for x in &s {
                for other in Knob::ALL.into_iter().filter(|&o| o != knob) {
                    assert_eq!(
                        other.value(&x.scene),
                        other.value(&b),
                        "{knob:?} moved {other:?}"
                    );
                }
            }
        }
        let last = |k| settings(&b, k).pop().unwrap().scene;
        assert_eq!(last(Knob::Lambda).material.lambda, 4e-4);
        assert_eq!(last(Knob::Membrane).numerics.membrane_interval, 1);
        assert_eq!(
            last(Knob::Integrator).numerics.integrator,
            IntegratorKind::Gear5
        );
    }

    #[test]
    fn values_print_without_the_round_off_of_their_factors() {
        assert_eq!(short(1e-6 * 10.0 * 10.0), "1e-4");
        assert_eq!(short(0.01 * 0.1), "1e-3");
        assert_eq!(short(8e-4), "8e-4");
    }

    #[test]
    fn the_reference_is_finest_in_every_numerical_knob_and_keeps_the_sample() {
        let b = base();
        let r = reference(&b);
        assert_eq!(r.material.lambda, 4e-4);
        assert_eq!(r.numerics.steps_per_period, 40.0);
        assert_eq!(r.numerics.membrane_interval, 1);
        let close = |a: Real, b: Real| (a - b).abs() <= 1e-12 * b;
        assert!(close(r.numerics.relaxation.force_tolerance, 1e-3));
        assert!(close(r.numerics.relaxation.kinetic_tolerance, 1e-8));
        assert_eq!(r.numerics.relaxation.stress_tolerance, None);
        let p = r.probe.unwrap();
        assert_eq!(p.ramp_time, 1.0);
        assert_eq!(p.hold_time, 3.0);
        assert!(close(p.magnitude, 1e-5));
        assert_eq!(r.sample, b.sample);
    }
}
