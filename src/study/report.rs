//! The study's merge: every task's recording analysed ([`crate::analysis::recording`]), the
//! per-state results tabulated, the paper's fits made with standard errors — Eq. (13) failure
//! surface, Eq. (23) E(d), ν(d), α(d), Eq. (31) φ, ψ against q/p, Eq. (32) h(p, q) and the
//! plastic limit of Eq. (33) — each also per sample, to show the sample-to-sample scatter, and
//! one Markdown report with tables and figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::analysis::failure::{FailureLocalization, P0_MPA, surface};
use crate::analysis::fit::{self, Fit, scatter};
use crate::analysis::plot::{self, Chart, Series, Style};
use crate::analysis::recording::analyse;
use crate::csv_table::{self, Num};
use crate::record::proto;

use super::{Plan, StudyError, TaskKind, is_done, task_recording};

/// One probe's results (stresses and moduli in MPa, angles in degrees).
#[derive(Clone, Debug, Serialize)]
pub struct ProbeRow {
    pub seed: u64,
    pub p: f64,
    pub q: f64,
    pub q_over_p: f64,
    pub coordination: f64,
    pub damage: f64,
    pub e: f64,
    pub nu: f64,
    pub alpha: f64,
    pub e_fourier: f64,
    pub nu_fourier: f64,
    pub alpha_fourier: f64,
    pub ellipse_residual: f64,
    pub phi: f64,
    pub psi: f64,
    pub h: f64,
    pub noise_ratio: f64,
    pub incomplete: usize,
    /// The remaining strain's parity verdict ([`PlasticParity`]): "one-sided" (plastic),
    /// "linear" (a relaxation residue: φ, ψ, h are then NaN, not the plastic law, and stay out of
    /// the fits of Eqs. (31)–(32)), or "" without a complete pair of opposite directions.
    ///
    /// [`PlasticParity`]: crate::analysis::envelope::PlasticParity
    pub plastic_part: String,
}

/// One failure search's bracket (MPa).
#[derive(Clone, Debug, Serialize)]
pub struct FailureRow {
    pub seed: u64,
    pub p: f64,
    pub q_stable: Option<f64>,
    pub q_failed: Option<f64>,
    pub q_c: Option<f64>,
}

/// A probe task that ran but has no probe: its drive did not relax, or failed (a numerical
/// blow-up of an unstable state). Stresses in MPa.
#[derive(Clone, Debug, Serialize)]
pub struct SkippedProbe {
    pub task: String,
    pub seed: u64,
    pub p: f64,
    pub q: f64,
    /// As the recording's PROBE_SKIPPED event says (or its done.json, for older recordings).
    pub reason: String,
}

/// One fitted parameter: pooled over all samples with its standard error, and the scatter of
/// the same fit made sample by sample.
#[derive(Clone, Debug, Serialize)]
pub struct FitRow {
    pub equation: String,
    pub parameter: String,
    pub value: f64,
    pub std_error: f64,
    pub seed_mean: f64,
    pub seed_std: f64,
    pub seeds: usize,
}

/// The merged study.
#[derive(Clone, Debug, Serialize)]
pub struct StudyReport {
    pub probes: Vec<ProbeRow>,
    /// Probe tasks done without a probe, and why.
    pub probes_skipped: Vec<SkippedProbe>,
    pub failures: Vec<FailureRow>,
    /// Where the failed trials' kinetic energy was (the failure diagnostic of each trial):
    /// how many failures are the bulk's.
    pub failure_localization: FailureLocalization,
    pub fits: Vec<FitRow>,
    /// Fits that could not be made, and why.
    pub not_fitted: Vec<String>,
    /// The isotropy limit (q/p below which the contact network does not change): mean and
    /// scatter over samples of the midpoint between the last q/p with N unchanged and the
    /// first with N lower.
    pub isotropy_limit: Option<(f64, f64, usize)>,
    /// Tasks not done yet.
    pub pending: Vec<String>,
    pub figures: Vec<PathBuf>,
}

fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { f64::NAN }
}

/// Reads every done task's recording in `dir` and writes `dir/report.md` with its tables
/// (CSV, JSON) and figures under `dir/report/`. Refuses a study with a done task whose recording
/// is missing or damaged ([`super::check_recordings`]).
pub fn merge(dir: &Path, plan: &Plan) -> Result<StudyReport, StudyError> {
    // A task marked done whose recording is gone or damaged is refused here, naming the task,
    // rather than silently left out of the report.
    super::check_recordings(dir, plan)?;
    let mut probes = Vec::new();
    let mut probes_skipped = Vec::new();
    let mut failures = Vec::new();
    let mut failed_trials: Vec<(f64, f64)> = Vec::new();
    let mut pending = Vec::new();
    let mut all_trials: Vec<(u64, Vec<proto::FailureTrial>)> = Vec::new();
    let mut k_n = 160.0;
    for task in &plan.tasks {
        if !is_done(dir, task) {
            pending.push(task.name.clone());
            continue;
        }
        let path = task_recording(dir, task);
        let a = analyse(&path).map_err(|e| StudyError::Task {
            name: task.name.clone(),
            message: e.to_string(),
        })?;
        k_n = a.k_n_mpa;
        match task.kind {
            TaskKind::Probe { seed, p, q } => {
                let Some(pa) = &a.probe else {
                    probes_skipped.push(SkippedProbe {
                        task: task.name.clone(),
                        seed,
                        p: p * k_n,
                        q: q * k_n,
                        reason: skip_reason(dir, task, &path),
                    });
                    continue;
                };
                let base = a.states.iter().rev().find(|s| s.relaxed);
                let el = pa.elastic.as_ref();
                let nan = f64::NAN;
                let linear = pa.parity.as_ref().is_some_and(|p| p.is_linear());
                let plastic = pa.plastic.as_ref().filter(|_| !linear);
                probes.push(ProbeRow {
                    seed,
                    p: pa.p * k_n,
                    q: pa.q * k_n,
                    q_over_p: pa.q / pa.p,
                    coordination: base.map_or(nan, |s| s.coordination),
                    damage: base.map_or(nan, |s| s.damage),
                    e: el.map_or(nan, |e| e.least_squares.e * k_n),
                    nu: el.map_or(nan, |e| e.least_squares.nu),
                    alpha: el.map_or(nan, |e| e.least_squares.alpha),
                    e_fourier: el.and_then(|e| e.fourier).map_or(nan, |f| f.e * k_n),
                    nu_fourier: el.and_then(|e| e.fourier).map_or(nan, |f| f.nu),
                    alpha_fourier: el.and_then(|e| e.fourier).map_or(nan, |f| f.alpha),
                    ellipse_residual: el.map_or(nan, |e| e.ellipse_residual),
                    phi: plastic.map_or(nan, |p| p.phi.to_degrees()),
                    psi: plastic.map_or(nan, |p| p.psi.to_degrees()),
                    h: plastic.map_or(nan, |p| finite(p.h * k_n)),
                    noise_ratio: pa.noise.as_ref().map_or(nan, |n| n.ratio),
                    incomplete: pa.incomplete.len(),
                    plastic_part: match &pa.parity {
                        Some(p) if p.is_linear() => "linear",
                        Some(_) => "one-sided",
                        None => "",
                    }
                    .into(),
                });
            }
            TaskKind::Failure { seed, .. } => {
                let trials = crate::record::Recording::open(&path)
                    .map_err(|e| StudyError::Task {
                        name: task.name.clone(),
                        message: e.to_string(),
                    })?
                    .messages::<proto::FailureTrial>(crate::record::topic::FAILURE)
                    .filter_map(Result::ok)
                    .map(|(_, t)| t)
                    .collect::<Vec<_>>();
                for t in trials.iter().filter(|t| !t.stable) {
                    failed_trials.push((t.p * k_n, t.q * k_n));
                }
                if let Some(s) = &a.failure {
                    for c in &s.points {
                        failures.push(FailureRow {
                            seed,
                            p: c.p,
                            q_stable: c.q_stable,
                            q_failed: c.q_failed,
                            q_c: c.q_c(),
                        });
                    }
                }
                all_trials.push((seed, trials));
            }
        }
    }
    let mut fits = Vec::new();
    let mut not_fitted = Vec::new();
    let seeds: Vec<u64> = {
        let mut s: Vec<u64> = probes
            .iter()
            .map(|r| r.seed)
            .chain(failures.iter().map(|f| f.seed))
            .collect();
        s.sort_unstable();
        s.dedup();
        s
    };

    // Eq. (13), pooled and per seed.
    let pooled: Vec<proto::FailureTrial> = all_trials
        .iter()
        .flat_map(|(_, t)| t.iter().cloned())
        .collect();
    if !pooled.is_empty() {
        // Pooled: each (seed, p) bracket is one point; the surface() helper groups by pressure
        // index, so give every (seed, p) its own index.
        let mut relabelled = Vec::new();
        for (k, (_, trials)) in all_trials.iter().enumerate() {
            for t in trials {
                let mut t = t.clone();
                t.pressure_index = (k * 1000) as u32 + t.pressure_index;
                relabelled.push(t);
            }
        }
        let s = surface(&relabelled, k_n);
        let per_seed: Vec<Option<Fit>> = seeds
            .iter()
            .map(|seed| {
                let trials: Vec<proto::FailureTrial> = all_trials
                    .iter()
                    .filter(|(s, _)| s == seed)
                    .enumerate()
                    .flat_map(|(k, (_, t))| {
                        t.iter().cloned().map(move |mut t| {
                            t.pressure_index = (k * 1000) as u32 + t.pressure_index;
                            t
                        })
                    })
                    .collect();
                surface(&trials, k_n).fit
            })
            .collect();
        push_fit(
            &mut fits,
            &mut not_fitted,
            "Eq. (13) failure surface",
            s.fit.ok_or(s.fit_problem.unwrap_or_default()),
            &per_seed,
        );
    }

    // Eq. (23): E(d), α(d) linear, ν(d) quadratic.
    let series = |f: &dyn Fn(&ProbeRow) -> (f64, f64), seed: Option<u64>| -> (Vec<f64>, Vec<f64>) {
        probes
            .iter()
            .filter(|r| seed.is_none_or(|s| r.seed == s))
            .map(f)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .unzip()
    };
    type Pick = fn(&ProbeRow) -> (f64, f64);
    let linear_fits: [(&str, Pick, usize, [&'static str; 3]); 5] = [
        (
            "Eq. (23) E(d) [MPa]",
            |r| (r.damage, r.e),
            1,
            ["E(0)", "E'(0)", ""],
        ),
        (
            "Eq. (23) α(d)",
            |r| (r.damage, r.alpha),
            1,
            ["α(0)", "α'(0)", ""],
        ),
        (
            "Eq. (23) ν(d)",
            |r| (r.damage, r.nu),
            2,
            ["ν(0)", "ν'(0)", "ν''(0)/2"],
        ),
        (
            "Eq. (31) φ(q/p) [°]",
            |r| (r.q_over_p, r.phi),
            1,
            ["φ0", "φ0'", ""],
        ),
        (
            "Eq. (31) ψ(q/p) [°]",
            |r| (r.q_over_p, r.psi),
            1,
            ["ψ0", "ψ0'", ""],
        ),
    ];
    for (name, pick, degree, names) in linear_fits {
        let (x, y) = series(&pick, None);
        let pooled = fit::polynomial(&x, &y, degree)
            .map(|f| f.renamed(&names[..=degree]))
            .map_err(|e| e.to_string());
        let per_seed: Vec<Option<Fit>> = seeds
            .iter()
            .map(|&s| {
                let (x, y) = series(&pick, Some(s));
                fit::polynomial(&x, &y, degree)
                    .ok()
                    .map(|f| f.renamed(&names[..=degree]))
            })
            .collect();
        push_fit(&mut fits, &mut not_fitted, name, pooled, &per_seed);
    }
    // Eq. (32): h(p, q).
    let (mut hp, mut hq, mut hh) = (Vec::new(), Vec::new(), Vec::new());
    for r in probes.iter().filter(|r| r.h.is_finite() && r.h > 0.0) {
        hp.push(r.p);
        hq.push(r.q);
        hh.push(r.h);
    }
    let h_fit = fit::plastic_modulus(&hp, &hq, &hh, P0_MPA).map_err(|e| e.to_string());
    let h_per_seed: Vec<Option<Fit>> = seeds
        .iter()
        .map(|&seed| {
            let rows: Vec<&ProbeRow> = probes
                .iter()
                .filter(|r| r.seed == seed && r.h.is_finite() && r.h > 0.0)
                .collect();
            let p: Vec<f64> = rows.iter().map(|r| r.p).collect();
            let q: Vec<f64> = rows.iter().map(|r| r.q).collect();
            let h: Vec<f64> = rows.iter().map(|r| r.h).collect();
            fit::plastic_modulus(&p, &q, &h, P0_MPA).ok()
        })
        .collect();
    // Eq. (33), the plastic limit q_p = q0 (p/p0)^ϑ, is Eq. (32)'s q0 and ϑ.
    let limit = h_fit.as_ref().ok().map(|f| {
        (
            (f.params[1], f.std_errors[1]),
            (f.params[3], f.std_errors[3]),
        )
    });
    push_fit(
        &mut fits,
        &mut not_fitted,
        "Eq. (32) h(p, q) [MPa]",
        h_fit,
        &h_per_seed,
    );
    if let Some(((q0, dq0), (th, dth))) = limit {
        let per = |k: usize| -> Vec<f64> {
            h_per_seed
                .iter()
                .flatten()
                .filter(|f| determined(f, k))
                .map(|f| f.params[k])
                .collect()
        };
        for (name, value, err, values) in [("q0 [MPa]", q0, dq0, per(1)), ("ϑ", th, dth, per(3))] {
            let sc = scatter(&values);
            fits.push(FitRow {
                equation: "Eq. (33) plastic limit q_p = q0 (p/p0)^ϑ".into(),
                parameter: name.into(),
                value,
                std_error: err,
                seed_mean: sc.mean,
                seed_std: sc.std,
                seeds: values.len(),
            });
        }
    }

    let failure_localization = FailureLocalization::of(&pooled);
    let isotropy_limit = isotropy_limit(&probes, &seeds);
    let report_dir = dir.join("report");
    std::fs::create_dir_all(&report_dir).map_err(|e| super::io(&report_dir, e))?;
    let mut report = StudyReport {
        probes,
        probes_skipped,
        failures,
        failure_localization,
        fits,
        not_fitted,
        isotropy_limit,
        pending,
        figures: Vec::new(),
    };
    report.figures =
        figures(&report, &failed_trials, &report_dir).map_err(|e| super::io(&report_dir, e))?;
    write_tables(&report, dir)?;
    Ok(report)
}

/// Why a done probe task has no probe: its recording's PROBE_SKIPPED event, else what its
/// done.json says (recordings made before that event), else that no /probe message was recorded.
fn skip_reason(dir: &Path, task: &super::Task, recording: &Path) -> String {
    let from_events = crate::record::Recording::open(recording)
        .ok()
        .and_then(|rec| {
            rec.messages::<proto::Event>(crate::record::topic::EVENTS)
                .filter_map(Result::ok)
                .map(|(_, e)| e)
                .filter(|e| e.kind() == proto::EventKind::ProbeSkipped)
                .map(|e| e.message)
                .last()
        });
    from_events
        .or_else(|| {
            let done =
                std::fs::read_to_string(super::task_dir(dir, task).join("done.json")).ok()?;
            let v: serde_json::Value = serde_json::from_str(&done).ok()?;
            v.get("probe_skipped")?.as_str().map(str::to_owned)
        })
        .unwrap_or_else(|| "no /probe message recorded".into())
}

/// Whether a sample's own fit determines parameter k: finite, with a standard error below ten
/// times its size. Samples whose fit leaves it undetermined (too few or too similar stress
/// states) are left out of the scatter.
fn determined(f: &Fit, k: usize) -> bool {
    let (v, e) = (f.params[k], f.std_errors[k]);
    v.is_finite() && e.is_finite() && e <= 10.0 * v.abs()
}

fn push_fit(
    fits: &mut Vec<FitRow>,
    not_fitted: &mut Vec<String>,
    equation: &str,
    pooled: Result<Fit, String>,
    per_seed: &[Option<Fit>],
) {
    match pooled {
        Ok(f) => {
            for (k, name) in f.names.iter().enumerate() {
                let values: Vec<f64> = per_seed
                    .iter()
                    .flatten()
                    .filter(|s| determined(s, k))
                    .map(|s| s.params[k])
                    .collect();
                let sc = scatter(&values);
                fits.push(FitRow {
                    equation: equation.into(),
                    parameter: (*name).into(),
                    value: f.params[k],
                    std_error: f.std_errors[k],
                    seed_mean: sc.mean,
                    seed_std: sc.std,
                    seeds: values.len(),
                });
            }
        }
        Err(why) => not_fitted.push(format!("{equation}: {why}")),
    }
}

fn isotropy_limit(probes: &[ProbeRow], seeds: &[u64]) -> Option<(f64, f64, usize)> {
    let mut mids = Vec::new();
    for &seed in seeds {
        let mut rows: Vec<&ProbeRow> = probes
            .iter()
            .filter(|r| r.seed == seed && r.coordination.is_finite())
            .collect();
        rows.sort_by(|a, b| a.q_over_p.total_cmp(&b.q_over_p));
        let Some(first) = rows.first() else { continue };
        if first.q_over_p > 0.0 {
            continue;
        }
        // One contact fewer changes N by 2/n; anything below N(q = 0) by less is rounding.
        let n0 = first.coordination;
        if let Some(k) = rows.iter().position(|r| r.coordination < n0 - 1e-9) {
            mids.push(0.5 * (rows[k - 1].q_over_p + rows[k].q_over_p));
        }
    }
    if mids.is_empty() {
        return None;
    }
    let s = scatter(&mids);
    Some((s.mean, s.std, s.n))
}

fn figures(
    r: &StudyReport,
    failed_trials: &[(f64, f64)],
    dir: &Path,
) -> Result<Vec<PathBuf>, plot::PlotError> {
    let mut out = Vec::new();
    let pts = |f: &dyn Fn(&ProbeRow) -> (f64, f64)| -> Vec<(f64, f64)> {
        r.probes.iter().map(f).collect()
    };
    let fit_line = |equation: &str, x: &[f64]| -> Option<Vec<(f64, f64)>> {
        let params: Vec<f64> = r
            .fits
            .iter()
            .filter(|f| f.equation == equation)
            .map(|f| f.value)
            .collect();
        if params.is_empty() {
            return None;
        }
        let (lo, hi) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            return None;
        }
        Some(
            (0..=50)
                .map(|k| {
                    let x = lo + (hi - lo) * k as f64 / 50.0;
                    (x, params.iter().rev().fold(0.0, |acc, c| acc * x + c))
                })
                .collect(),
        )
    };
    let with_fit = |chart: Chart, equation: &str, x: Vec<f64>| -> Chart {
        match fit_line(equation, &x) {
            Some(line) => {
                chart.with_series(Series::new(format!("fit {equation}"), line, Style::Line))
            }
            None => chart,
        }
    };
    // Fig. 9.
    let n = Chart::new("coordination number", "q/p", "N").with_series(Series::new(
        "N",
        pts(&|p| (p.q_over_p, p.coordination)),
        Style::Points,
    ));
    let d = Chart::new("damage (Eq. (16))", "q/p", "d").with_series(Series::new(
        "d",
        pts(&|p| (p.q_over_p, p.damage)),
        Style::Points,
    ));
    out.extend(plot::write_grid(
        &[n, d],
        2,
        &dir.join("fig9_coordination"),
    )?);
    // Figs. 10–12.
    let dmg: Vec<f64> = r.probes.iter().map(|p| p.damage).collect();
    for (stem, title, y, equation, pick) in [
        (
            "fig10_young_modulus",
            "Young's modulus",
            "E [MPa]",
            "Eq. (23) E(d) [MPa]",
            (|p: &ProbeRow| (p.damage, p.e)) as fn(&ProbeRow) -> (f64, f64),
        ),
        (
            "fig11_poisson_ratio",
            "Poisson's ratio",
            "ν",
            "Eq. (23) ν(d)",
            |p: &ProbeRow| (p.damage, p.nu),
        ),
        (
            "fig12_anisotropy",
            "anisotropy parameter",
            "α",
            "Eq. (23) α(d)",
            |p: &ProbeRow| (p.damage, p.alpha),
        ),
    ] {
        let chart =
            Chart::new(title, "d", y).with_series(Series::new(y, pts(&pick), Style::Points));
        out.extend(plot::write(
            &with_fit(chart, equation, dmg.clone()),
            &dir.join(stem),
        )?);
    }
    // Fig. 14.
    let qp: Vec<f64> = r.probes.iter().map(|p| p.q_over_p).collect();
    let phi = Chart::new("yield and flow directions", "q/p", "angle [°]")
        .with_series(Series::new(
            "φ",
            pts(&|p| (p.q_over_p, p.phi)),
            Style::Points,
        ))
        .with_series(Series::new(
            "ψ",
            pts(&|p| (p.q_over_p, p.psi)),
            Style::Points,
        ));
    let phi = with_fit(
        with_fit(phi, "Eq. (31) φ(q/p) [°]", qp.clone()),
        "Eq. (31) ψ(q/p) [°]",
        qp,
    );
    out.extend(plot::write(&phi, &dir.join("fig14_yield_flow"))?);
    // Fig. 15: h against χ with the Eq. (32) fit.
    let h_params: Vec<f64> = r
        .fits
        .iter()
        .filter(|f| f.equation.starts_with("Eq. (32)"))
        .map(|f| f.value)
        .collect();
    let mut h_chart = Chart::new("plastic modulus", "χ = 1 − (q/q0)(p0/p)^ϑ", "h [MPa]");
    if let [h0, q0, eta, vartheta] = h_params[..] {
        let chi = |p: &ProbeRow| fit::plastic_chi(p.q, p.p, q0, vartheta, P0_MPA);
        h_chart = h_chart
            .with_series(Series::new("h", pts(&|p| (chi(p), p.h)), Style::Points))
            .with_series(Series::new(
                "h0 χ^η",
                (1..=50)
                    .map(|k| {
                        let c = k as f64 / 50.0;
                        (c, h0 * c.powf(eta))
                    })
                    .collect(),
                Style::Line,
            ));
    } else {
        h_chart = h_chart.with_series(Series::new(
            "h against q/p",
            pts(&|p| (p.q_over_p, p.h)),
            Style::Points,
        ));
    }
    out.extend(plot::write(&h_chart, &dir.join("fig15_plastic_modulus"))?);
    // Figs. 8 and 16.
    let qc: Vec<(f64, f64)> = r
        .failures
        .iter()
        .filter_map(|f| Some((f.p, f.q_c?)))
        .collect();
    let mut f8 = Chart::new("failure surface", "p [MPa]", "q_c [MPa]").with_series(Series::new(
        "q_c (each sample)",
        qc.clone(),
        Style::Points,
    ));
    let mu = r
        .fits
        .iter()
        .find(|f| f.equation.starts_with("Eq. (13)") && f.parameter == "mu_star")
        .map(|f| f.value);
    let beta = r
        .fits
        .iter()
        .find(|f| f.equation.starts_with("Eq. (13)") && f.parameter == "beta")
        .map(|f| f.value);
    let p_hi = r
        .probes
        .iter()
        .map(|p| p.p)
        .chain(qc.iter().map(|c| c.0))
        .fold(0.0, f64::max)
        * 1.1;
    let surface_line = |mu: f64, beta: f64| -> Vec<(f64, f64)> {
        (1..=50)
            .map(|k| {
                let p = p_hi * k as f64 / 50.0;
                (p, P0_MPA * mu * (p / P0_MPA).powf(beta))
            })
            .collect()
    };
    if let (Some(mu), Some(beta)) = (mu, beta) {
        f8 = f8.with_series(Series::new("Eq. (13)", surface_line(mu, beta), Style::Line));
    }
    out.extend(plot::write(&f8, &dir.join("fig8_failure_surface"))?);
    // Zone I: the contact network as at q = 0 of the same sample (damage unchanged); zone II:
    // contacts opened since.
    let isotropic = |p: &ProbeRow| {
        let at_zero = r
            .probes
            .iter()
            .find(|x| x.seed == p.seed && x.q_over_p == 0.0)
            .map_or(0.0, |x| x.damage);
        p.damage <= at_zero + 1e-9
    };
    let (zone1, zone2): (Vec<&ProbeRow>, Vec<&ProbeRow>) =
        r.probes.iter().partition(|p| isotropic(p));
    let at = |rows: Vec<&ProbeRow>| rows.iter().map(|p| (p.p, p.q)).collect::<Vec<_>>();
    let (zone1, zone2) = (at(zone1), at(zone2));
    let mut f16 = Chart::new("elastoplastic regimes", "p [MPa]", "q [MPa]")
        .with_series(Series::new(
            "I isotropic (N unchanged)",
            zone1,
            Style::Points,
        ))
        .with_series(Series::new(
            "II anisotropic (contacts opened)",
            zone2,
            Style::Points,
        ))
        .with_series(Series::new(
            "III unstable (failed trials)",
            failed_trials.to_vec(),
            Style::Points,
        ));
    if let (Some(mu), Some(beta)) = (mu, beta) {
        f16 = f16.with_series(Series::new(
            "failure surface, Eq. (13)",
            surface_line(mu, beta),
            Style::Line,
        ));
    }
    if let [_, q0, _, vartheta] = h_params[..] {
        let line = (1..=50)
            .map(|k| {
                let p = p_hi * k as f64 / 50.0;
                (p, fit::plastic_limit(q0, vartheta, p, P0_MPA))
            })
            .collect();
        f16 = f16.with_series(Series::new("plastic limit, Eq. (33)", line, Style::Dashed));
    }
    out.extend(plot::write(&f16, &dir.join("fig16_regimes"))?);
    Ok(out)
}

/// A row of `probes.csv`: a [`ProbeRow`] with the CSV's column names.
#[derive(Debug, Default, Serialize)]
pub struct ProbeCsv<'a> {
    seed: u64,
    p_mpa: Num,
    q_mpa: Num,
    q_over_p: Num,
    coordination: Num,
    damage: Num,
    #[serde(rename = "E_mpa")]
    e_mpa: Num,
    nu: Num,
    alpha: Num,
    #[serde(rename = "E_fourier_mpa")]
    e_fourier_mpa: Num,
    nu_fourier: Num,
    alpha_fourier: Num,
    ellipse_residual: Num,
    phi_deg: Num,
    psi_deg: Num,
    h_mpa: Num,
    noise_ratio: Num,
    incomplete: usize,
    plastic_part: &'a str,
}

/// `probes.csv`: one row per probe.
pub fn probes_rows(r: &StudyReport) -> Vec<ProbeCsv<'_>> {
    r.probes
        .iter()
        .map(|p| ProbeCsv {
            seed: p.seed,
            p_mpa: Num(p.p),
            q_mpa: Num(p.q),
            q_over_p: Num(p.q_over_p),
            coordination: Num(p.coordination),
            damage: Num(p.damage),
            e_mpa: Num(p.e),
            nu: Num(p.nu),
            alpha: Num(p.alpha),
            e_fourier_mpa: Num(p.e_fourier),
            nu_fourier: Num(p.nu_fourier),
            alpha_fourier: Num(p.alpha_fourier),
            ellipse_residual: Num(p.ellipse_residual),
            phi_deg: Num(p.phi),
            psi_deg: Num(p.psi),
            h_mpa: Num(p.h),
            noise_ratio: Num(p.noise_ratio),
            incomplete: p.incomplete,
            plastic_part: &p.plastic_part,
        })
        .collect()
}

/// A row of `failures.csv`: a [`FailureRow`]; a bound not found is an empty field.
#[derive(Debug, Default, Serialize)]
pub struct FailureCsv {
    seed: u64,
    p_mpa: Num,
    q_stable_mpa: Option<Num>,
    q_failed_mpa: Option<Num>,
    q_c_mpa: Option<Num>,
}

/// `failures.csv`: one row per failure search.
pub fn failures_rows(r: &StudyReport) -> Vec<FailureCsv> {
    r.failures
        .iter()
        .map(|f| FailureCsv {
            seed: f.seed,
            p_mpa: Num(f.p),
            q_stable_mpa: f.q_stable.map(Num),
            q_failed_mpa: f.q_failed.map(Num),
            q_c_mpa: f.q_c.map(Num),
        })
        .collect()
}

/// A row of `fits.csv`: a [`FitRow`].
#[derive(Debug, Default, Serialize)]
pub struct FitCsv<'a> {
    equation: &'a str,
    parameter: &'a str,
    value: Num,
    std_error: Num,
    seed_mean: Num,
    seed_std: Num,
    seeds: usize,
}

/// `fits.csv`: one row per fitted parameter.
pub fn fits_rows(r: &StudyReport) -> Vec<FitCsv<'_>> {
    r.fits
        .iter()
        .map(|f| FitCsv {
            equation: &f.equation,
            parameter: &f.parameter,
            value: Num(f.value),
            std_error: Num(f.std_error),
            seed_mean: Num(f.seed_mean),
            seed_std: Num(f.seed_std),
            seeds: f.seeds,
        })
        .collect()
}

fn write_tables(r: &StudyReport, dir: &Path) -> Result<(), StudyError> {
    let rd = dir.join("report");
    let put = |name: &str, text: String| -> Result<(), StudyError> {
        let path = rd.join(name);
        std::fs::write(&path, text).map_err(|e| super::io(&path, e))
    };
    put("probes.csv", csv_table::to_string(&probes_rows(r)))?;
    put("failures.csv", csv_table::to_string(&failures_rows(r)))?;
    put("fits.csv", csv_table::to_string(&fits_rows(r)))?;
    put(
        "study.json",
        serde_json::to_string_pretty(r).map_err(|e| super::io(&rd, e))?,
    )?;
    let path = dir.join("report.md");
    std::fs::write(&path, markdown(r)).map_err(|e| super::io(&path, e))
}

/// The report as Markdown: the tables, then the figures (PNG, relative links).
pub fn markdown(r: &StudyReport) -> String {
    let mut t = String::from("# polypack study report\n\n");
    let seeds: std::collections::BTreeSet<u64> = r
        .probes
        .iter()
        .map(|p| p.seed)
        .chain(r.failures.iter().map(|f| f.seed))
        .collect();
    let _ = writeln!(
        t,
        "{} samples (seeds {:?}), {} probes ({} skipped), {} failure searches. Stresses and moduli in MPa, angles in degrees; every value recomputed from the task recordings under `tasks/`.\n",
        seeds.len(),
        seeds,
        r.probes.len(),
        r.probes_skipped.len(),
        r.failures.len()
    );
    if !r.pending.is_empty() {
        let _ = writeln!(
            t,
            "**{} tasks not done yet** (run the study again to finish them): {}\n",
            r.pending.len(),
            r.pending.join(", ")
        );
    }
    t.push_str("## Fitted material parameters\n\nPooled over all samples with the fit's standard error; the scatter is the standard deviation of the same fit made sample by sample (a sample whose own fit leaves a parameter undetermined, with a standard error above ten times its value, is left out of that parameter's scatter).\n\n| equation | parameter | value | std. error | per-sample mean | per-sample std | samples |\n|---|---|---|---|---|---|---|\n");
    for f in &r.fits {
        let _ = writeln!(
            t,
            "| {} | {} | {:.5} | {:.5} | {:.5} | {:.5} | {} |",
            f.equation, f.parameter, f.value, f.std_error, f.seed_mean, f.seed_std, f.seeds
        );
    }
    if let Some((m, s, n)) = r.isotropy_limit {
        let _ = writeln!(
            t,
            "| Sec. IV B | isotropy limit q/p | {m:.4} | | {m:.4} | {s:.4} | {n} |"
        );
    }
    for why in &r.not_fitted {
        let _ = writeln!(t, "\nnot fitted: {why}");
    }
    t.push_str("\n## Probes\n\nφ, ψ, h are left out (NaN) where the remaining strain is a linear residue (the plastic part's parity, `docs/probe.md`): they are not the plastic law there, and the fits of Eqs. (31)–(32) do not use them.\n\n| seed | p | q | q/p | N | d | E | ν | α | E (Fourier) | ellipse residual | φ | ψ | h | noise / response | plastic part |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for p in &r.probes {
        let _ = writeln!(
            t,
            "| {} | {:.4} | {:.4} | {:.3} | {:.3} | {:.4} | {:.2} | {:.4} | {:.4} | {:.2} | {:.2e} | {:.1} | {:.1} | {:.4e} | {:.2e} | {} |",
            p.seed,
            p.p,
            p.q,
            p.q_over_p,
            p.coordination,
            p.damage,
            p.e,
            p.nu,
            p.alpha,
            p.e_fourier,
            p.ellipse_residual,
            p.phi,
            p.psi,
            p.h,
            p.noise_ratio,
            p.plastic_part
        );
    }
    t.push_str(
        "\n## Failure surface\n\n| seed | p | q stable | q failed | q_c |\n|---|---|---|---|---|\n",
    );
    let show = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.4}"));
    for f in &r.failures {
        let _ = writeln!(
            t,
            "| {} | {:.4} | {} | {} | {} |",
            f.seed,
            f.p,
            show(f.q_stable),
            show(f.q_failed),
            show(f.q_c)
        );
    }
    let fl = &r.failure_localization;
    if fl.failed > 0 {
        let _ = writeln!(
            t,
            "\nFailure diagnostic (Sec. IV A: a stable state has an exponentially decaying kinetic energy, a failing one does not): {}. A failure is the bulk's when the fastest 1 % of the particles carry less than half of its kinetic energy; localized at the membrane when they carry more and all of them touch the membrane or have left the packing through it. Fraction of failure trials whose failure is the bulk's: {}. Per trial: each task's `polypack analyze tasks/NAME/run.mcap` (failure_trials.csv).",
            fl.sentence(),
            fl.bulk_fraction()
                .map_or("n/a (no diagnosed failure)".to_string(), |f| format!(
                    "{f:.3}"
                ))
        );
    }
    if !r.probes_skipped.is_empty() {
        t.push_str("\n## Skipped probes\n\nProbe tasks done without a probe: the drive to (p, q) did not relax, or failed (a numerical blow-up counts as a failed drive, as it does in the failure search).\n\n| task | seed | p | q | why |\n|---|---|---|---|---|\n");
        for s in &r.probes_skipped {
            let _ = writeln!(
                t,
                "| {} | {} | {:.4} | {:.4} | {} |",
                s.task,
                s.seed,
                s.p,
                s.q,
                s.reason.replace('|', "\\|")
            );
        }
    }
    t.push_str("\n## Figures\n\n");
    for f in r
        .figures
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
    {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let _ = writeln!(t, "![{name}](report/{name})\n");
    }
    t
}
