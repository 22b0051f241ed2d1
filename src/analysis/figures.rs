//! The paper's figures from one recording's analysis, each as SVG and PNG: the response
//! envelopes in stress and strain space (Figs. 6, 7), the plastic profiles (Fig. 13), the failure
//! surface (Fig. 8), N and d along the stress path (Fig. 9) and the contact-normal distribution
//! N(φ) with the fit of Eq. (14). Strains and stresses are drawn as the analysis has them:
//! stresses in MPa, strains dimensionless, angles in degrees.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use super::envelope::{Envelope, EnvelopeAnalysis};
use super::fabric::Fabric;
use super::failure::FailureSurface;
use super::plot::{self, Chart, PlotError, Series, Style};
use super::recording::RecordingAnalysis;

/// Rays from the origin to every point (one polyline that returns through the origin).
fn rays(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    points
        .iter()
        .flat_map(|&p| [(0.0, 0.0), p])
        .chain([(0.0, 0.0)])
        .collect()
}

fn closed(mut points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if let Some(&first) = points.first() {
        points.push(first);
    }
    points
}

/// Fig. 6: load paths in stress space and the strain and plastic envelopes in strain space.
pub fn envelope_figure(env: &Envelope, k_n: f64, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let stress: Vec<(f64, f64)> = env
        .responses
        .iter()
        .map(|r| (r.d_sigma.x * k_n, r.d_sigma.y * k_n))
        .collect();
    let strain: Vec<(f64, f64)> = env
        .responses
        .iter()
        .filter_map(|r| r.d_eps.map(|e| (e.x, e.y)))
        .collect();
    let plastic: Vec<(f64, f64)> = env
        .responses
        .iter()
        .filter_map(|r| r.d_eps_p.map(|e| (e.x, e.y)))
        .collect();
    let title = format!("q/p = {:.3}", env.q / env.p);
    let left = Chart {
        equal_aspect: true,
        ..Chart::new(
            format!("stress increments dσ ({title})"),
            "dp [MPa]",
            "dq [MPa]",
        )
    }
    .with_series(Series::new("load paths", rays(&stress), Style::Dashed))
    .with_series(Series::new("dσ(θ)", closed(stress), Style::LinePoints));
    let right = Chart {
        equal_aspect: true,
        ..Chart::new("strain response", "dε_v", "dε_γ")
    }
    .with_series(Series::new("strain paths", rays(&strain), Style::Dashed))
    .with_series(Series::new("dε(θ)", closed(strain), Style::LinePoints))
    .with_series(Series::new("dε^p(θ)", closed(plastic), Style::LinePoints));
    plot::write_grid(&[left, right], 2, stem)
}

/// Fig. 7: the elastic envelope with the ellipse of the fitted D, and the plastic envelope.
pub fn elastic_plastic_figure(
    env: &Envelope,
    a: &EnvelopeAnalysis,
    stem: &Path,
) -> Result<[PathBuf; 2], PlotError> {
    let elastic: Vec<(f64, f64)> = env
        .responses
        .iter()
        .filter_map(|r| r.d_eps_e().map(|e| (e.x, e.y)))
        .collect();
    let plastic: Vec<(f64, f64)> = env
        .responses
        .iter()
        .filter_map(|r| r.d_eps_p.map(|e| (e.x, e.y)))
        .collect();
    let mut chart = Chart {
        equal_aspect: true,
        ..Chart::new(
            format!("elastic and plastic response, q/p = {:.3}", env.q / env.p),
            "dε_v",
            "dε_γ",
        )
    }
    .with_series(Series::new("dε^e(θ)", closed(elastic), Style::Points))
    .with_series(Series::new("dε^p(θ)", closed(plastic), Style::LinePoints));
    if let (Some(el), Some(m)) = (&a.elastic, env.responses.first()) {
        let d = nalgebra::Matrix2::new(el.d[0][0], el.d[0][1], el.d[1][0], el.d[1][1]);
        let radius = m.d_sigma.norm();
        let ellipse = (0..=180)
            .map(|k| {
                let t = 2.0 * PI * k as f64 / 180.0;
                let e = d * nalgebra::Vector2::new(t.cos(), t.sin()) * radius;
                (e.x, e.y)
            })
            .collect();
        chart = chart.with_series(Series::new("D dσ (least squares)", ellipse, Style::Line));
    }
    plot::write(&chart, stem)
}

/// Fig. 13: the plastic profiles f(θ), g(θ) of Eq. (27) and the truncated cosine of Eq. (28).
pub fn profiles_figure(
    a: &EnvelopeAnalysis,
    stem: &Path,
) -> Option<Result<[PathBuf; 2], PlotError>> {
    let p = a.plastic.as_ref()?;
    let f = p
        .profiles
        .iter()
        .map(|&(t, f, _)| (t.to_degrees(), f))
        .collect();
    let g = p
        .profiles
        .iter()
        .map(|&(t, _, g)| (t.to_degrees(), g))
        .collect();
    let model = (0..=360)
        .map(|d| {
            let t = (d as f64).to_radians();
            (d as f64, (t - p.phi).cos().max(0.0))
        })
        .collect();
    let chart = Chart::new(
        format!("plastic profiles, q/p = {:.3}", a.q / a.p),
        "θ [°]",
        "f, g",
    )
    .with_series(Series::new("f(θ)", f, Style::LinePoints))
    .with_series(Series::new("g(θ)", g, Style::LinePoints))
    .with_series(Series::new("[[cos(θ − φ)]]", model, Style::Dashed));
    Some(plot::write(&chart, stem))
}

/// Fig. 8: the brackets of q_c and the power law of Eq. (13).
pub fn failure_figure(s: &FailureSurface, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let stable = s
        .points
        .iter()
        .filter_map(|c| Some((c.p, c.q_stable?)))
        .collect();
    let failed = s
        .points
        .iter()
        .filter_map(|c| Some((c.p, c.q_failed?)))
        .collect();
    let qc: Vec<(f64, f64)> = s
        .points
        .iter()
        .filter_map(|c| Some((c.p, c.q_c()?)))
        .collect();
    let mut chart = Chart::new("failure surface", "p [MPa]", "q [MPa]")
        .with_series(Series::new("stable", stable, Style::Points))
        .with_series(Series::new("failed", failed, Style::Points))
        .with_series(Series::new("q_c", qc.clone(), Style::Points));
    if let (Some((mu, _)), Some((beta, _))) = (s.mu_star, s.beta) {
        let hi = qc.iter().map(|c| c.0).fold(0.0, f64::max) * 1.1;
        let line = (0..=100)
            .map(|k| {
                let p = hi * k as f64 / 100.0;
                (p, mu * p.powf(beta))
            })
            .collect();
        chart = chart.with_series(Series::new(
            format!("Eq. (13): μ* = {mu:.3}, β = {beta:.3}"),
            line,
            Style::Line,
        ));
    }
    plot::write(&chart, stem)
}

/// Fig. 9 along one recording: N and d against q/p at the relaxed states.
pub fn coordination_figure(
    a: &RecordingAnalysis,
    stem: &Path,
) -> Option<Result<[PathBuf; 2], PlotError>> {
    let relaxed: Vec<_> = a.states.iter().filter(|s| s.relaxed && s.p > 0.0).collect();
    if relaxed.len() < 2 {
        return None;
    }
    let n = relaxed
        .iter()
        .map(|s| (s.q / s.p, s.coordination))
        .collect();
    let d = relaxed.iter().map(|s| (s.q / s.p, s.damage)).collect();
    let left = Chart::new("coordination number", "q/p", "N").with_series(Series::new(
        "N",
        n,
        Style::LinePoints,
    ));
    let right = Chart::new("damage (Eq. (16))", "q/p", "d").with_series(Series::new(
        "d = (N0 − N)/N0",
        d,
        Style::LinePoints,
    ));
    Some(plot::write_grid(&[left, right], 2, stem))
}

/// Where the plasticity goes (issue 15, `docs/probe.md`): the sliding and near-cap contacts
/// against time, and the share of the external work that sliding has dissipated.
pub fn friction_figure(
    a: &RecordingAnalysis,
    stem: &Path,
) -> Option<Result<[PathBuf; 2], PlotError>> {
    if a.states.len() < 2 {
        return None;
    }
    let series = |f: &dyn Fn(&super::state::StateAnalysis) -> f64| {
        a.states.iter().map(|s| (s.time, f(s))).collect::<Vec<_>>()
    };
    let left = Chart::new("friction at the Coulomb cap", "t / t0", "contacts")
        .with_series(Series::new(
            "sliding",
            series(&|s| s.sliding_live as f64),
            Style::Line,
        ))
        .with_series(Series::new(
            "near the cap (margin < 1e-4)",
            series(&|s| s.near_cap_live as f64),
            Style::Dashed,
        ));
    let right = Chart::new(
        "sliding dissipation",
        "t / t0",
        "dissipated / external work",
    )
    .with_series(Series::new(
        "sliding",
        series(&|s| {
            if s.external_work != 0.0 {
                s.dissipated_sliding / s.external_work
            } else {
                0.0
            }
        }),
        Style::Line,
    ));
    Some(plot::write_grid(&[left, right], 2, stem))
}

/// N(φ) as a polar curve (x = N(φ) sin φ, y = N(φ) cos φ: φ from the vertical), with Eq. (14).
pub fn fabric_figure(f: &Fabric, n0: f64, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let polar = |phi: f64, r: f64| (r * phi.sin(), r * phi.cos());
    let data = closed(f.bins.iter().map(|&(phi, r)| polar(phi, r)).collect());
    let eq14 = (0..=180)
        .map(|k| {
            let phi = 2.0 * PI * k as f64 / 180.0;
            polar(
                phi,
                (f.coordination + (n0 - f.coordination) * (2.0 * phi).cos()) / (2.0 * PI),
            )
        })
        .collect();
    let free = (0..=180)
        .map(|k| {
            let phi = 2.0 * PI * k as f64 / 180.0;
            polar(phi, f.a + f.b * (2.0 * (phi - f.phi0)).cos())
        })
        .collect();
    let chart = Chart {
        equal_aspect: true,
        ..Chart::new(
            format!("contact normals N(φ), N = {:.3}", f.coordination),
            "N(φ) sin φ",
            "N(φ) cos φ",
        )
    }
    .with_series(Series::new("histogram", data, Style::LinePoints))
    .with_series(Series::new(
        "Eq. (14) with N0 of the tiling",
        eq14,
        Style::Dashed,
    ))
    .with_series(Series::new(
        format!("a + b cos 2(φ − φ0), φ0 = {:.1}°", f.phi0.to_degrees()),
        free,
        Style::Line,
    ));
    plot::write(&chart, stem)
}

/// Every figure the recording has data for, into `dir`; returns the files written.
pub fn write_all(a: &RecordingAnalysis, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let mut out = Vec::new();
    if let (Some(env), Some(pa)) = (&a.envelope, &a.probe) {
        out.extend(envelope_figure(env, a.k_n_mpa, &dir.join("fig6_envelope"))?);
        out.extend(elastic_plastic_figure(
            env,
            pa,
            &dir.join("fig7_elastic_plastic"),
        )?);
        if let Some(r) = profiles_figure(pa, &dir.join("fig13_plastic_profiles")) {
            out.extend(r?);
        }
    }
    if let Some(s) = &a.failure {
        out.extend(failure_figure(s, &dir.join("fig8_failure_surface"))?);
    }
    if let Some(r) = coordination_figure(a, &dir.join("fig9_coordination")) {
        out.extend(r?);
    }
    if let Some(r) = friction_figure(a, &dir.join("friction")) {
        out.extend(r?);
    }
    if let Some(f) = a.states.iter().rev().find_map(|s| s.fabric.as_ref()) {
        out.extend(fabric_figure(f, a.n0, &dir.join("fabric_normals"))?);
    }
    Ok(out)
}
