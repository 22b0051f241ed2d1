//! `stability.md` and `stability.csv`: the matrix's outcomes and the measured dt limits.

use std::fmt::Write as _;

use serde::Serialize;

use crate::csv_table::{self, Exp, Fixed};
use crate::math::Real;

use super::cases::Case;
use super::limit::{DtLimit, engine_estimate, verlet_estimate};
use super::run::{CaseResult, Outcome};

/// The invariants or the message of an outcome, in one line.
pub fn detail(outcome: &Outcome) -> String {
    match outcome {
        Outcome::Equilibrium { checks } => checks
            .iter()
            .map(|c| {
                format!(
                    "{}: |Love−σ|/σ1 {:.1e} (bound {:.1e}), ledger {:+.1e}, unbalanced {:.1e}",
                    c.stage, c.love_error, c.love_bound, c.ledger, c.unbalanced
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        Outcome::Stopped { message } | Outcome::Refused { message } => message.clone(),
        Outcome::Violation { problem } => problem.clone(),
    }
}

/// The dt-limit table (Markdown).
pub fn limits_markdown(limits: &[DtLimit]) -> String {
    let mut s = String::new();
    s.push_str(
        "| integrator | steps_min (stable / unstable) | dt limit (t0) | m_min | Verlet estimate \
         √(2/m_min)/2 | engine's recommendation (10/3)√(2/m_min) | ω dt at the limit (k_eff = 2) | \
         k_eff if ω dt = 2 | trials |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for l in limits {
        let _ = writeln!(
            s,
            "| {} | {:.3} / {:.3} | {:.3e} | {:.3} | {:.3} | {:.2} | {:.2} | {:.2} | {} |",
            l.integrator,
            l.stable,
            l.unstable,
            l.dt(),
            l.m_min,
            verlet_estimate(2.0, l.m_min),
            engine_estimate(l.m_min),
            l.omega_dt(2.0),
            l.k_eff_if_verlet(),
            l.trials.len()
        );
    }
    if let [gear, verlet] = limits {
        let _ = writeln!(
            s,
            "\nVerlet's limit is ω dt = 2 exactly, so the stiffest mode has k_eff = {:.1} k_n on \
             m_min; with that mode, Gear5's limit is ω dt = {:.2}.",
            verlet.k_eff_if_verlet(),
            2.0 * verlet.stable / gear.stable
        );
    }
    for l in limits {
        let _ = writeln!(
            s,
            "\n{} at {:.3} steps per period: {}",
            l.integrator,
            l.unstable,
            escape(&l.unstable_message)
        );
    }
    s
}

fn escape(text: &str) -> String {
    text.replace('|', "\\|").replace('\n', " ")
}

/// The whole report (Markdown).
pub fn markdown(results: &[(Case, CaseResult)], limits: &[DtLimit], wall: Real) -> String {
    let mut s = String::from("# Stability matrix\n\n");
    let bad = results.iter().filter(|(_, r)| !r.outcome.allowed()).count();
    let unexpected = results
        .iter()
        .filter(|(c, r)| r.outcome.allowed() && !r.outcome.matches(c.expect))
        .count();
    let _ = writeln!(
        s,
        "{} cases in {:.0} s: {} violations, {} allowed but not the expected outcome.\n",
        results.len(),
        wall,
        bad,
        unexpected
    );
    if !limits.is_empty() {
        s.push_str("## Time-step limit\n\n");
        s.push_str(&limits_markdown(limits));
        s.push('\n');
    }
    s.push_str(
        "## Cases\n\n| case | parameter | value | CI | expected | outcome | message or invariants \
         | wall (s) | steps |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for (c, r) in results {
        let outcome = if r.outcome.allowed() && !r.outcome.matches(c.expect) {
            format!("{} (unexpected)", r.outcome.label())
        } else {
            r.outcome.label().to_string()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |",
            c.name,
            c.parameter,
            escape(&c.value),
            if c.ci { "yes" } else { "no" },
            c.expect.label(),
            outcome,
            escape(&detail(&r.outcome)),
            r.wall.as_secs_f64(),
            r.steps
        );
    }
    s
}

/// A row of `stability.csv`.
#[derive(Debug, Default, Serialize)]
pub struct CaseRow<'a> {
    case: &'a str,
    parameter: &'a str,
    value: &'a str,
    ci: bool,
    expected: &'a str,
    outcome: &'a str,
    as_expected: bool,
    love_error_max: Exp,
    love_bound_min: Exp,
    ledger_max_abs: Exp,
    message: String,
    wall_s: Fixed<3>,
    steps: u64,
    time_t0: Exp,
}

/// One row per case.
pub fn rows(results: &[(Case, CaseResult)]) -> Vec<CaseRow<'_>> {
    results
        .iter()
        .map(|(c, r)| {
            let (love, bound, ledger) = match &r.outcome {
                Outcome::Equilibrium { checks } => (
                    checks.iter().map(|k| k.love_error).fold(0.0, Real::max),
                    checks
                        .iter()
                        .map(|k| k.love_bound)
                        .fold(Real::INFINITY, Real::min),
                    checks.iter().map(|k| k.ledger.abs()).fold(0.0, Real::max),
                ),
                _ => (Real::NAN, Real::NAN, Real::NAN),
            };
            let message = match &r.outcome {
                Outcome::Equilibrium { .. } => String::new(),
                other => detail(other),
            };
            CaseRow {
                case: &c.name,
                parameter: c.parameter,
                value: &c.value,
                ci: c.ci,
                expected: c.expect.label(),
                outcome: r.outcome.label(),
                as_expected: r.outcome.matches(c.expect),
                love_error_max: Exp(love),
                love_bound_min: Exp(bound),
                ledger_max_abs: Exp(ledger),
                message,
                wall_s: Fixed(r.wall.as_secs_f64()),
                steps: r.steps,
                time_t0: Exp(r.time),
            }
        })
        .collect()
}

/// `stability.csv`: [`rows`].
pub fn csv(results: &[(Case, CaseResult)]) -> String {
    csv_table::to_string(&rows(results))
}
