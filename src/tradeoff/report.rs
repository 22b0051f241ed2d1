//! The tradeoff table as CSV, Markdown and JSON, and where they were written.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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

fn opt(x: Option<Real>) -> String {
    x.map_or(String::new(), |v| format!("{v:.6e}"))
}

fn outcome(r: &Row) -> String {
    match &r.trial {
        Ok(t) => t.incomplete.clone().unwrap_or_else(|| "ok".into()),
        Err(e) => format!("stopped: {e}"),
    }
}

/// One CSV field, quoted when it holds a comma, quote or newline.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV, one row per setting; E and h in MPa (`k_n` in MPa), angles in degrees.
pub fn csv(t: &Tradeoff, k_n: Real) -> String {
    let front = on_front(&t.rows, Cost::Wall);
    let front_steps = on_front(&t.rows, Cost::ParticleSteps);
    let mut out = String::from(
        "knob,setting,value,is_base,against,outcome,wall_s,steps,particle_steps,love_residual,\
         err_envelope,err_strain,err_E,err_nu,err_alpha,err_phi_deg,err_psi_deg,err_h,\
         E_MPa,nu,alpha,phi_deg,psi_deg,h_MPa,pareto,pareto_steps\n",
    );
    for ((r, &f), &fs) in t.rows.iter().zip(&front).zip(&front_steps) {
        let tr = r.trial.as_ref().ok();
        let el = tr
            .and_then(|t| t.analysis.as_ref())
            .and_then(|a| a.elastic.as_ref())
            .map(|e| e.least_squares);
        let pl = tr
            .and_then(|t| t.analysis.as_ref())
            .and_then(|a| a.plastic.as_ref());
        let e = &r.errors;
        let cells = [
            r.knob.map_or("reference".into(), |k| k.name().to_string()),
            r.label.clone(),
            r.value.clone(),
            r.is_base.to_string(),
            match r.against {
                Against::Reference => "reference",
                Against::LargestSample => "largest_sample",
                Against::Itself => "itself",
            }
            .to_string(),
            outcome(r),
            tr.map_or(String::new(), |t| format!("{:.3}", t.wall.as_secs_f64())),
            tr.map_or(String::new(), |t| t.steps.to_string()),
            tr.map_or(String::new(), |t| t.particle_steps.to_string()),
            opt(tr.map(|t| t.love_residual)),
            opt(e.envelope),
            opt(e.strain),
            opt(e.e),
            opt(e.nu),
            opt(e.alpha),
            opt(e.phi_deg),
            opt(e.psi_deg),
            opt(e.h),
            opt(el.map(|x| x.e * k_n)),
            opt(el.map(|x| x.nu)),
            opt(el.map(|x| x.alpha)),
            opt(pl.map(|p| p.phi.to_degrees())),
            opt(pl.map(|p| p.psi.to_degrees())),
            opt(pl.map(|p| p.h * k_n)),
            f.to_string(),
            fs.to_string(),
        ];
        let line: Vec<String> = cells.iter().map(|c| field(c)).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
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
