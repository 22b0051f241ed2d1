//! Plain-text summaries of analysis results, in the paper's units (stresses and moduli in MPa,
//! angles in degrees).

use std::fmt::Write as _;

use super::envelope::EnvelopeAnalysis;
use super::recording::RecordingAnalysis;

/// Degrees of an angle in radians.
pub fn deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// What a probe found at one stress state: E, ν, α by both routes, φ, ψ, h, the noise floor.
pub fn envelope_summary(a: &EnvelopeAnalysis, k_n: f64) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "stress state p = {:.4} MPa, q = {:.4} MPa (q/p = {:.3})",
        a.p * k_n,
        a.q * k_n,
        a.q / a.p
    );
    match &a.elastic {
        Some(el) => {
            let ls = el.least_squares;
            let _ = writeln!(
                t,
                "elastic (least squares, {} directions): E = {:.2} MPa, ν = {:.4}, α = {:.4}",
                el.directions,
                ls.e * k_n,
                ls.nu,
                ls.alpha
            );
            if let Some(f) = el.fourier {
                let _ = writeln!(
                    t,
                    "elastic (Fourier, Eqs. (20)–(22)):     E = {:.2} MPa, ν = {:.4}, α = {:.4}",
                    f.e * k_n,
                    f.nu,
                    f.alpha
                );
            }
            let _ = writeln!(
                t,
                "elastic envelope: ellipse fit residual {:.2} %, |dε^e(θ+π) + dε^e(θ)| ≤ {} of max",
                100.0 * el.ellipse_residual,
                el.antisymmetry
                    .map_or("n/a".into(), |x| format!("{:.2} %", 100.0 * x))
            );
        }
        None => {
            let _ = writeln!(t, "elastic: not enough complete directions");
        }
    }
    match &a.plastic {
        Some(p) => {
            let _ = writeln!(
                t,
                "plastic (rank-one fit, {} directions): φ = {:.1}°, ψ = {:.1}°, h = {:.2} MPa (fit residual {:.1} %)",
                p.fit_directions,
                deg(p.phi),
                deg(p.psi),
                p.h * k_n,
                100.0 * p.fit_residual
            );
            let _ = writeln!(
                t,
                "plastic (Eqs. (24)–(26) at the largest response): φ = {:.1}°, ψ = {:.1}°, h = {:.2} MPa",
                deg(p.phi_at_max),
                deg(p.psi_at_max),
                p.h_at_max * k_n
            );
        }
        None => {
            let _ = writeln!(t, "plastic: no plastic response recorded");
        }
    }
    if let Some(n) = &a.noise {
        let _ = writeln!(
            t,
            "noise floor (|dσ| = 0): |dε| = {:.3e} = {:.2} % of the median response {:.3e}; |dε^p| = {:.3e} = {:.2} % of the median plastic {:.3e}",
            n.d_eps,
            100.0 * n.ratio,
            n.median_d_eps,
            n.d_eps_p,
            100.0 * n.ratio_plastic,
            n.median_d_eps_p
        );
    }
    if let Some(c) = &a.creep {
        let _ = writeln!(
            t,
            "creep of the base (the noise probe, subtracted from every direction before the fits above): |dε| = {:.3e} by the loaded state, |dε^p| = {:.3e} by the unloaded one",
            c.d_eps.norm(),
            c.d_eps_p.norm()
        );
    }
    if let Some(p) = &a.parity {
        let _ = writeln!(
            t,
            "plastic part by parity in dσ (docs/probe.md; the noise probe's {:.3e} subtracted): largest one-sided (even) part {:.3e} at θ = {:.1}°, largest odd part {:.3e}, even/odd = {:.2e}: {}",
            p.creep,
            p.even,
            deg(p.theta_even),
            p.odd,
            p.ratio(),
            if p.is_linear() {
                "linear — the remaining strain is a relaxation residue, not plasticity, and φ, ψ, h above are not the plastic law"
            } else {
                "one-sided, as plasticity is"
            }
        );
    }
    for (k, why) in &a.incomplete {
        let _ = writeln!(t, "direction {k} incomplete: {why}");
    }
    t
}

/// Where the friction is at each relaxed state and in the probe's states: how many contacts
/// slide or sit near the Coulomb cap, and the sliding dissipation against the external work
/// (what decides whether a probe has a plastic part; see `docs/probe.md`). Empty when the
/// recording has neither.
pub fn friction_summary(a: &RecordingAnalysis) -> String {
    let mut t = String::new();
    for s in a.states.iter().filter(|s| s.relaxed) {
        let share = if s.external_work != 0.0 {
            format!(
                "; sliding has dissipated {:.1} % of the external work",
                100.0 * s.dissipated_sliding / s.external_work
            )
        } else {
            String::new()
        };
        let margins = s.friction_replayed.map_or(String::new(), |f| {
            format!(
                "; margin 1 − ζ|ξ|/(μδ) below 1e-3: {}, below 1e-2: {} of {} contacts",
                f.below[4], f.below[5], f.contacts
            )
        });
        let _ = writeln!(
            t,
            "friction relaxed after {} (t = {:.3}): {} sliding, {} near the cap (margin < 1e-4){margins}{share}",
            s.stage_name, s.time, s.sliding_live, s.near_cap_live
        );
    }
    for phase in ["base", "loaded", "unloaded"] {
        let near: Vec<usize> = a
            .probe_friction
            .iter()
            .filter(|p| p.phase == phase)
            .map(|p| p.counts.near_cap)
            .collect();
        if let (Some(lo), Some(hi)) = (near.iter().min(), near.iter().max()) {
            let _ = writeln!(
                t,
                "friction in the probe's {phase} states ({}): {lo}–{hi} contacts near the cap",
                near.len()
            );
        }
    }
    t
}
