//! The tradeoff table as CSV, Markdown and JSON, and where they were written.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::csv_table::{self, Fixed, Sci};
use crate::math::Real;

use super::pareto::{self, Cost};
use super::{Against, Row, Tradeoff};

/// Whether each row is on the Pareto front of `cost` against error (by [`pareto::point`] and
/// [`pareto::front`]).
pub fn on_front(rows: &[Row], cost: Cost) -> Vec<bool> {
    let indexed: Vec<(usize, (f64, f64))> = rows
        .iter()
        .enumerate()
        .filter_map(|(k, r)| pareto::point(r, cost).map(|p| (k, p)))
        .collect();
    let pts: Vec<(f64, f64)> = indexed.iter().map(|&(_, p)| p).collect();
    let mut out = vec![false; rows.len()];
    for j in pareto::front(&pts) {
        out[indexed[j].0] = true;
    }
    out
}

fn outcome(r: &Row) -> String {
    match &r.trial {
        Ok(t) => t.incomplete.clone().unwrap_or_else(|| "ok".into()),
        Err(e) => format!("stopped: {e}"),
    }
}

/// A row of `tradeoff.csv`: E and h in MPa, angles in degrees; the columns of a run that
/// stopped are empty.
#[derive(Debug, Default, Serialize)]
pub struct SettingRow<'a> {
    knob: &'a str,
    setting: &'a str,
    value: &'a str,
    is_base: bool,
    against: &'a str,
    outcome: String,
    wall_s: Option<Fixed<3>>,
    steps: Option<u64>,
    particle_steps: Option<u64>,
    love_residual: Option<Sci<6>>,
    err_envelope: Option<Sci<6>>,
    err_strain: Option<Sci<6>>,
    #[serde(rename = "err_E")]
    err_e: Option<Sci<6>>,
    err_nu: Option<Sci<6>>,
    err_alpha: Option<Sci<6>>,
    err_phi_deg: Option<Sci<6>>,
    err_psi_deg: Option<Sci<6>>,
    err_h: Option<Sci<6>>,
    #[serde(rename = "E_MPa")]
    e_mpa: Option<Sci<6>>,
    nu: Option<Sci<6>>,
    alpha: Option<Sci<6>>,
    phi_deg: Option<Sci<6>>,
    psi_deg: Option<Sci<6>>,
    #[serde(rename = "h_MPa")]
    h_mpa: Option<Sci<6>>,
    pareto: bool,
    pareto_steps: bool,
}

/// One row per setting (`k_n` in MPa).
pub fn rows(t: &Tradeoff, k_n: Real) -> Vec<SettingRow<'_>> {
    let front = on_front(&t.rows, Cost::Wall);
    let front_steps = on_front(&t.rows, Cost::ParticleSteps);
    let sci = |x: Option<Real>| x.map(Sci);
    t.rows
        .iter()
        .zip(&front)
        .zip(&front_steps)
        .map(|((r, &f), &fs)| {
            let tr = r.trial.as_ref().ok();
            let el = tr
                .and_then(|t| t.analysis.as_ref())
                .and_then(|a| a.elastic.as_ref())
                .map(|e| e.least_squares);
            let pl = tr
                .and_then(|t| t.analysis.as_ref())
                .and_then(|a| a.plastic.as_ref());
            let e = &r.errors;
            SettingRow {
                knob: r.knob.map_or("reference", |k| k.name()),
                setting: &r.label,
                value: &r.value,
                is_base: r.is_base,
                against: match r.against {
                    Against::Reference => "reference",
                    Against::LargestSample => "largest_sample",
                    Against::Itself => "itself",
                },
                outcome: outcome(r),
                wall_s: tr.map(|t| Fixed(t.wall.as_secs_f64())),
                steps: tr.map(|t| t.steps),
                particle_steps: tr.map(|t| t.particle_steps),
                love_residual: sci(tr.map(|t| t.love_residual)),
                err_envelope: sci(e.envelope),
                err_strain: sci(e.strain),
                err_e: sci(e.e),
                err_nu: sci(e.nu),
                err_alpha: sci(e.alpha),
                err_phi_deg: sci(e.phi_deg),
                err_psi_deg: sci(e.psi_deg),
                err_h: sci(e.h),
                e_mpa: sci(el.map(|x| x.e * k_n)),
                nu: sci(el.map(|x| x.nu)),
                alpha: sci(el.map(|x| x.alpha)),
                phi_deg: sci(pl.map(|p| p.phi.to_degrees())),
                psi_deg: sci(pl.map(|p| p.psi.to_degrees())),
                h_mpa: sci(pl.map(|p| p.h * k_n)),
                pareto: f,
                pareto_steps: fs,
            }
        })
        .collect()
}

/// `tradeoff.csv`: [`rows`].
pub fn csv(t: &Tradeoff, k_n: Real) -> String {
    csv_table::to_string(&rows(t, k_n))
}

fn pct(x: Option<Real>) -> String {
    x.map_or("–".into(), |v| format!("{:.2} %", 100.0 * v))
}

fn deg(x: Option<Real>) -> String {
    x.map_or("–".into(), |v| format!("{v:.1}°"))
}

/// The table as Markdown (the columns a reader compares; the CSV has them all).
pub fn markdown(t: &Tradeoff) -> String {
    let front = on_front(&t.rows, Cost::Wall);
    let mut out = String::from(
        "| knob | setting | value | wall (s) | particle-steps | envelope | strain | E | ν | α | \
         φ | ψ | h | Love residual | Pareto | outcome |\n\
         |---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n",
    );
    for (r, &f) in t.rows.iter().zip(&front) {
        let tr = r.trial.as_ref().ok();
        let e = &r.errors;
        let knob = r.knob.map_or("**reference**", |k| k.name());
        let setting = if r.is_base {
            format!("**{}**", r.label)
        } else {
            r.label.clone()
        };
        let against = match r.against {
            Against::LargestSample => " (vs largest)",
            _ => "",
        };
        let _ = writeln!(
            out,
            "| {knob} | {setting}{against} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.value,
            tr.map_or("–".into(), |t| format!("{:.1}", t.wall.as_secs_f64())),
            tr.map_or("–".into(), |t| format!("{:.3e}", t.particle_steps as f64)),
            pct(e.envelope),
            pct(e.strain),
            pct(e.e),
            pct(e.nu),
            pct(e.alpha),
            deg(e.phi_deg),
            deg(e.psi_deg),
            pct(e.h),
            tr.map_or("–".into(), |t| format!("{:.1e}", t.love_residual)),
            if f { "●" } else { "" },
            outcome(r).replace('|', "/"),
        );
    }
    out
}

/// Writes `tradeoff.csv`, `tradeoff.md`, `tradeoff.json` and the Pareto plots (`pareto.svg`,
/// `.png` against wall time; `pareto-steps.svg`, `.png` against particle-steps) into `dir`;
/// returns the paths.
pub fn write(t: &Tradeoff, k_n: Real, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: String| -> std::io::Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, text)?;
        written.push(path);
        Ok(())
    };
    put("tradeoff.csv", csv(t, k_n))?;
    let md = format!(
        "# Speed against accuracy\n\nErrors are relative to the reference run (every \
         numerical knob at its finest), except the size rows, which compare with the largest \
         sample. Bold: the scene as given. ●: on the Pareto front of wall time against the \
         envelope error.\n\n{}\n## Base scene\n\n```toml\n{}```\n\n## Reference scene\n\n\
         ```toml\n{}```\n",
        markdown(t),
        t.base,
        t.reference
    );
    put("tradeoff.md", md)?;
    let json = serde_json::to_string_pretty(t).map_err(std::io::Error::other)?;
    put("tradeoff.json", json)?;
    for (cost, name) in [
        (Cost::Wall, "pareto"),
        (Cost::ParticleSteps, "pareto-steps"),
    ] {
        let plots =
            pareto::write_plot(&t.rows, cost, &dir.join(name)).map_err(std::io::Error::other)?;
        written.extend(plots);
    }
    Ok(written)
}
