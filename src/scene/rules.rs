//! The range of every number a scene section holds, as tables of [`Rule`]s, and the one
//! [`Checker`] that applies them and collects what is wrong.
//!
//! A rule names its dotted key, where the raw section keeps the value, the values it may take
//! and the message that says so (`material.mu = -0.1: allowed μ ≥ 0`). A real number must also
//! be finite; a non-finite one is reported with the same message behind "a finite number, ".
//! Checks that involve more than one key or a list (stresses against k_n, the sample's cell
//! count, the stages) are written out in [`super::validate`], on the same [`Checker`].

use std::ops::Bound::{self, Excluded, Included, Unbounded};
use std::ops::RangeBounds;

use super::error::Problem;
use super::raw::{RawFailure, RawMaterial, RawNumerics, RawProbe, RawStudy};

/// The values a real-valued key may take (besides being finite).
pub(super) type Interval = (Bound<f64>, Bound<f64>);

/// x > 0.
pub(super) const POSITIVE: Interval = (Excluded(0.0), Unbounded);
/// x ≥ 0.
const NON_NEGATIVE: Interval = (Included(0.0), Unbounded);
/// 0 < x ≤ 1.
const UP_TO_ONE: Interval = (Excluded(0.0), Included(1.0));
/// 0 < x < 1.
const BELOW_ONE: Interval = (Excluded(0.0), Excluded(1.0));
/// 0 ≤ x < 1.
pub(super) const RATIO: Interval = (Included(0.0), Excluded(1.0));

/// How one key of a raw section `R` is checked.
pub(super) struct Rule<R> {
    /// The dotted key, e.g. `material.mu`.
    key: &'static str,
    value: Value<R>,
    /// What the message says is allowed.
    allowed: &'static str,
}

enum Value<R> {
    /// A real number that must be finite and within the interval.
    Real(fn(&R) -> f64, Interval),
    /// A count, read as a TOML integer, that must lie in `1..=u32::MAX`.
    Count(fn(&R) -> i64),
}

impl<R> Rule<R> {
    const fn real(
        key: &'static str,
        value: fn(&R) -> f64,
        within: Interval,
        allowed: &'static str,
    ) -> Self {
        Rule {
            key,
            value: Value::Real(value, within),
            allowed,
        }
    }

    const fn count(key: &'static str, value: fn(&R) -> i64, allowed: &'static str) -> Self {
        Rule {
            key,
            value: Value::Count(value),
            allowed,
        }
    }
}

/// `[material]`, Table I.
#[rustfmt::skip]
pub(super) const MATERIAL: [Rule<RawMaterial>; 6] = [
    Rule::real("material.k_n", |m| m.k_n, POSITIVE, "k_n > 0 (MPa)"),
    Rule::real("material.gamma", |m| m.gamma, NON_NEGATIVE, "γ ≥ 0"),
    Rule::real("material.mu", |m| m.mu, NON_NEGATIVE, "μ ≥ 0"),
    Rule::real("material.zeta", |m| m.zeta, POSITIVE, "ζ = k_t/k_n > 0"),
    Rule::real("material.lambda", |m| m.lambda, UP_TO_ONE,
        "0 < λ ≤ 1 (λ = t_s/t0; Table I: 8e-4)"),
    Rule::real("material.theta_th_over_pi", |m| m.theta_th_over_pi, UP_TO_ONE,
        "0 < θ_th/π ≤ 1 (θ_th in units of π; Table I: 0.25, 1 gives the convex hull)"),
];

/// `[numerics]` and `[numerics.relaxation]`. The counts' upper bound is `u32::MAX`.
#[rustfmt::skip]
pub(super) const NUMERICS: [Rule<RawNumerics>; 9] = [
    Rule::real("numerics.steps_per_period", |n| n.steps_per_period, POSITIVE,
        "steps_per_period > 0 (dt = λ / steps_per_period)"),
    Rule::real("numerics.skin", |n| n.skin, POSITIVE, "skin > 0 (in units of ℓ0)"),
    Rule::real("numerics.max_overlap_fraction", |n| n.max_overlap_fraction, UP_TO_ONE,
        "0 < max_overlap_fraction ≤ 1"),
    Rule::count("numerics.membrane_interval", |n| n.membrane_interval,
        "1 ≤ membrane_interval ≤ 4294967295 steps"),
    Rule::real("numerics.relaxation.force_tolerance", |n| n.relaxation.force_tolerance,
        POSITIVE, "force_tolerance > 0"),
    Rule::real("numerics.relaxation.kinetic_tolerance", |n| n.relaxation.kinetic_tolerance,
        POSITIVE, "kinetic_tolerance > 0"),
    Rule::count("numerics.relaxation.check_interval", |n| n.relaxation.check_interval,
        "1 ≤ check_interval ≤ 4294967295 steps"),
    Rule::real("numerics.relaxation.max_time", |n| n.relaxation.max_time, POSITIVE,
        "max_time > 0 (in units of t0)"),
    Rule::real("numerics.relaxation.strain_cap", |n| n.relaxation.strain_cap, POSITIVE,
        "strain_cap > 0"),
];

/// `[probe]`.
#[rustfmt::skip]
pub(super) const PROBE: [Rule<RawProbe>; 4] = [
    Rule::count("probe.directions", |p| p.directions, "directions ≥ 1"),
    Rule::real("probe.magnitude", |p| p.magnitude, (Excluded(0.0), Included(0.1)),
        "0 < |dσ|/p ≤ 0.1 (an increment, not a new stress state)"),
    Rule::real("probe.ramp_time", |p| p.ramp_time, POSITIVE, "ramp_time > 0 (t0)"),
    Rule::real("probe.hold_time", |p| p.hold_time, POSITIVE, "hold_time > 0 (t0)"),
];

/// `[failure]`'s first bracket, reported before the pressures whose largest σ1 it sets.
#[rustfmt::skip]
pub(super) const FAILURE_BRACKET: [Rule<RawFailure>; 1] = [
    Rule::real("failure.q_over_p_max", |f| f.q_over_p_max, UP_TO_ONE,
        "0 < q/p ≤ 1 (q = p means σ3 = 0; the membrane cannot pull)"),
];

/// The rest of `[failure]`, reported after its pressures.
#[rustfmt::skip]
pub(super) const FAILURE: [Rule<RawFailure>; 2] = [
    Rule::real("failure.tolerance", |f| f.tolerance, BELOW_ONE,
        "0 < tolerance < 1 (units of p)"),
    Rule::real("failure.ramp_time", |f| f.ramp_time, POSITIVE, "ramp_time > 0 (t0)"),
];

/// `[study]`'s numbers, reported after its lists.
#[rustfmt::skip]
pub(super) const STUDY: [Rule<RawStudy>; 2] = [
    Rule::real("study.failure_tolerance", |s| s.failure_tolerance, BELOW_ONE,
        "0 < tolerance < 1 (units of p)"),
    Rule::real("study.ramp_time", |s| s.ramp_time, POSITIVE, "ramp_time > 0 (t0)"),
];

/// A count as validation keeps it: itself when in `1..=u32::MAX`, else 1 (the scene is refused
/// then anyway).
pub(super) fn count_or_one(value: i64) -> u32 {
    as_count(value).unwrap_or(1)
}

fn as_count(value: i64) -> Option<u32> {
    u32::try_from(value).ok().filter(|&v| v >= 1)
}

/// Collects problems. Its checks return the value, so that building a section reads as one pass.
#[derive(Default)]
pub(super) struct Checker {
    pub(super) problems: Vec<Problem>,
}

impl Checker {
    pub(super) fn push(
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

    /// Applies every rule of a table to the raw section `raw`, in order.
    pub(super) fn rules<R>(&mut self, raw: &R, rules: &[Rule<R>]) {
        for rule in rules {
            match rule.value {
                Value::Real(value, within) => {
                    self.real(rule.key, value(raw), within, rule.allowed);
                }
                Value::Count(value) => {
                    self.count(rule.key, value(raw), rule.allowed);
                }
            }
        }
    }

    /// A real number that must be finite and within `within`.
    pub(super) fn real(&mut self, key: &str, value: f64, within: Interval, allowed: &str) -> f64 {
        if !value.is_finite() {
            self.push(
                key,
                format_real(value),
                format!("a finite number, {allowed}"),
            );
        } else if !within.contains(&value) {
            self.push(key, format_real(value), allowed);
        }
        value
    }

    /// A count read as a TOML integer that must lie in `1..=u32::MAX` (1 stands in when not).
    pub(super) fn count(&mut self, key: &str, value: i64, allowed: &str) -> u32 {
        as_count(value).unwrap_or_else(|| {
            self.push(key, value.to_string(), allowed);
            1
        })
    }
}

/// Shortest representation that reads back to the same f64 (`inf`, `-inf`, `NaN` as Rust spells
/// them).
pub(super) fn format_real(value: f64) -> String {
    // Rust's shortest round-trip form; in exponent form outside [1e-9, 1e16), where the plain
    // one prints hundreds of digits (1e308 MPa).
    if value == 0.0 || !value.is_finite() || (1e-9..1e16).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys_and_messages<R>(rules: &[Rule<R>]) -> impl Iterator<Item = (&str, &str)> {
        rules.iter().map(|r| (r.key, r.allowed))
    }

    #[test]
    fn count_messages_name_the_largest_u32() {
        for (key, allowed) in keys_and_messages(&NUMERICS) {
            if key.ends_with("_interval") {
                assert!(
                    allowed.ends_with(&format!(" ≤ {} steps", u32::MAX)),
                    "{key}: {allowed}"
                );
            }
        }
    }

    #[test]
    fn every_key_is_in_its_section_and_names_its_field() {
        let mut keys: Vec<(&str, &str)> = Vec::new();
        keys.extend(keys_and_messages(&MATERIAL));
        keys.extend(keys_and_messages(&NUMERICS));
        keys.extend(keys_and_messages(&PROBE));
        keys.extend(keys_and_messages(&FAILURE_BRACKET));
        keys.extend(keys_and_messages(&FAILURE));
        keys.extend(keys_and_messages(&STUDY));
        for (i, (key, _)) in keys.iter().enumerate() {
            assert!(
                ["material.", "numerics.", "probe.", "failure.", "study."]
                    .iter()
                    .any(|s| key.starts_with(s)),
                "{key}"
            );
            assert!(!keys[..i].iter().any(|(k, _)| k == key), "{key} twice");
        }
    }

    #[test]
    fn intervals_refuse_their_bounds_as_the_messages_say() {
        assert!(!POSITIVE.contains(&0.0) && POSITIVE.contains(&1e-300));
        assert!(NON_NEGATIVE.contains(&0.0) && NON_NEGATIVE.contains(&-0.0));
        assert!(UP_TO_ONE.contains(&1.0) && !UP_TO_ONE.contains(&0.0));
        assert!(!BELOW_ONE.contains(&1.0) && !BELOW_ONE.contains(&0.0));
        assert!(RATIO.contains(&0.0) && !RATIO.contains(&1.0));
    }

    #[test]
    fn a_rule_reports_the_key_the_value_and_the_range() {
        let mut check = Checker::default();
        let raw = RawMaterial {
            mu: -0.1,
            k_n: f64::NAN,
            ..RawMaterial::default()
        };
        check.rules(&raw, &MATERIAL);
        let shown: Vec<String> = check.problems.iter().map(|p| p.to_string()).collect();
        assert_eq!(
            shown,
            [
                "material.k_n = NaN: allowed a finite number, k_n > 0 (MPa)",
                "material.mu = -0.1: allowed μ ≥ 0"
            ]
        );
    }
}
