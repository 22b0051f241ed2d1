//! `polypack stability`: the stability matrix of issue 8 (see docs/stability.md). Measures the
//! time-step limit of each integrator, runs the cases (all, or those small enough for CI),
//! writes `DIR/stability.md`, `DIR/stability.csv` and each case's recording under
//! `DIR/recordings/`. Fails when a case neither reached a checked equilibrium nor stopped with
//! a clear message and a cleanly closed recording.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::StabilityArgs;
use polypack::stability::{self, Case, DtLimit, report};

/// The first bracket of the bisection (steps per period): 0.5 blows up with either
/// integrator, 20 is the default.
const BRACKET: (f64, f64) = (0.5, 20.0);
/// Stop bisecting when the bracket's ends are within 2 %.
const TOLERANCE: f64 = 0.02;

pub fn run(args: &StabilityArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/stability"));
    let recordings = dir.join("recordings");
    std::fs::create_dir_all(&recordings)
        .with_context(|| format!("cannot create {}", recordings.display()))?;
    let started = Instant::now();
    let wanted = |c: &Case| {
        (!args.quick || c.ci)
            && args
                .only
                .as_deref()
                .is_none_or(|text| c.name.contains(text))
    };

    let mut cases: Vec<Case> = stability::parameter_cases()
        .into_iter()
        .filter(|c| wanted(c))
        .collect();
    // The limits are measured when a time-step cell is wanted (cheap: the trials run at large
    // time steps).
    let dt_wanted = ["gear5", "verlet"]
        .iter()
        .any(|i| stability::dt_cases(i, 1.0).iter().any(|c| wanted(c)));
    let mut limits: Vec<DtLimit> = Vec::new();
    if dt_wanted {
        for integrator in ["gear5", "verlet"] {
            let bar = spinner(quiet, &format!("dt limit, {integrator}"));
            let limit = stability::measure(integrator, BRACKET.0, BRACKET.1, TOLERANCE, |s, ok| {
                if let Some(b) = &bar {
                    b.set_message(format!(
                        "{s:.3} steps per period: {}",
                        if ok { "ran" } else { "stopped" }
                    ));
                }
            })
            .map_err(anyhow::Error::msg)?;
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            if !quiet {
                eprintln!(
                    "dt limit, {integrator}: {:.3} steps per period (dt = {:.3e} t0; {:.3} stopped) \
                     after {} trials",
                    limit.stable,
                    limit.dt(),
                    limit.unstable,
                    limit.trials.len()
                );
            }
            cases.extend(
                stability::dt_cases(integrator, limit.steps_min())
                    .into_iter()
                    .filter(|c| wanted(c)),
            );
            limits.push(limit);
        }
    }
    if cases.is_empty() {
        anyhow::bail!(
            "no case matches{}",
            args.only
                .as_deref()
                .map_or(String::new(), |t| format!(" \"{t}\""))
        );
    }

    let bar = (!quiet).then(|| {
        let bar = ProgressBar::new(cases.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] cases {pos}/{len} {msg}")
                .expect("a valid template"),
        );
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    });
    let mut results = Vec::new();
    for case in cases {
        if let Some(b) = &bar {
            b.set_message(case.name.clone());
        }
        let result = stability::run_case(&case, &recordings);
        if let Some(b) = &bar {
            b.inc(1);
            let line = format!(
                "{}: {}{} ({:.1} s, {} steps) {}",
                case.name,
                result.outcome.label(),
                if result.outcome.allowed() && !result.outcome.matches(case.expect) {
                    format!(", expected {}", case.expect.label())
                } else {
                    String::new()
                },
                result.wall.as_secs_f64(),
                result.steps,
                short(&report::detail(&result.outcome))
            );
            b.suspend(|| eprintln!("{line}"));
        }
        results.push((case, result));
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }

    let wall = started.elapsed().as_secs_f64();
    let md = dir.join("stability.md");
    std::fs::write(&md, report::markdown(&results, &limits, wall))
        .with_context(|| format!("cannot write {}", md.display()))?;
    let csv = dir.join("stability.csv");
    std::fs::write(&csv, report::csv(&results))
        .with_context(|| format!("cannot write {}", csv.display()))?;

    let violations: Vec<&str> = results
        .iter()
        .filter(|(_, r)| !r.outcome.allowed())
        .map(|(c, _)| c.name.as_str())
        .collect();
    println!(
        "{} cases in {wall:.0} s: {} equilibrium, {} stopped, {} refused, {} violations; report {}",
        results.len(),
        count(&results, "equilibrium"),
        count(&results, "stopped"),
        count(&results, "refused"),
        violations.len(),
        md.display()
    );
    if violations.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "cases that neither reached a checked equilibrium nor stopped cleanly: {}",
            violations.join(", ")
        );
        Ok(ExitCode::FAILURE)
    }
}

fn count(results: &[(Case, stability::CaseResult)], label: &str) -> usize {
    results
        .iter()
        .filter(|(_, r)| r.outcome.label() == label)
        .count()
}

fn short(text: &str) -> String {
    const MAX: usize = 160;
    if text.chars().count() <= MAX {
        text.to_string()
    } else {
        format!("{}…", text.chars().take(MAX).collect::<String>())
    }
}

fn spinner(quiet: bool, prefix: &str) -> Option<ProgressBar> {
    (!quiet).then(|| {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template(&format!("{{spinner}} {prefix}: {{msg}}"))
                .expect("a valid template"),
        );
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    })
}
