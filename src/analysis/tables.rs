//! CSV tables of one recording's analysis (stresses in MPa, angles in degrees), and the
//! replay-against-live comparison.
//!
//! Strains here are compression positive, as the paper's soil-mechanics convention has them
//! (ε1 = −dH/H > 0 when the sample shortens, so that E > 0): the negated displacement gradient.
//! `polypack run`'s stage table and stages.csv print the gradient itself (extension positive).

use std::fmt::Write as _;

use serde::Serialize;

use super::failure::Diagnosis;
use super::friction::{FrictionCounts, MARGIN_THRESHOLDS};
use super::recording::RecordingAnalysis;

/// One row per recorded state.
pub fn states_csv(a: &RecordingAnalysis) -> String {
    let k = a.k_n_mpa;
    let mut t = String::from(
        "step,time,stage,stage_name,relaxed,sigma1_mpa,sigma3_mpa,p_mpa,q_mpa,q_over_p,eps1_compressive,eps3_compressive,\
         coordination,damage,love_sigma1_mpa,love_sigma3_mpa,love_xy_mpa,void_ratio,\
         fabric_phi0_deg,fabric_b_over_a,eq14_amplitude,contacts_sliding,contacts_near_cap,\
         dissipated_sliding_over_work\n",
    );
    for s in &a.states {
        let (phi0, ba, amp) = s
            .fabric
            .as_ref()
            .map_or((f64::NAN, f64::NAN, f64::NAN), |f| {
                (f.phi0.to_degrees(), f.b / f.a, f.eq14_amplitude.0)
            });
        let _ = writeln!(
            t,
            "{},{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.step,
            s.time,
            s.stage,
            s.stage_name.replace('"', "'"),
            s.relaxed,
            s.sigma1 * k,
            s.sigma3 * k,
            s.p * k,
            s.q * k,
            if s.p > 0.0 { s.q / s.p } else { f64::NAN },
            s.eps1,
            s.eps3,
            s.coordination,
            s.damage,
            s.love_live[0] * k,
            s.love_live[1] * k,
            s.love_live[2] * k,
            s.void_ratio_live,
            phi0,
            ba,
            amp,
            s.sliding_live,
            s.near_cap_live,
            if s.external_work != 0.0 {
                s.dissipated_sliding / s.external_work
            } else {
                f64::NAN
            }
        );
    }
    t
}

/// One row per state whose contacts were recorded (`/state` with `/contacts` of its step, and
/// every probe state): contacts, sliding, near the cap, and the margins' histogram.
pub fn friction_csv(a: &RecordingAnalysis) -> Option<String> {
    let mut t = String::from(
        "source,step,time,stage_or_direction,theta_deg,phase,relaxed,contacts,sliding,near_cap",
    );
    for m in MARGIN_THRESHOLDS {
        let _ = write!(t, ",margin_below_{m:e}");
    }
    t.push('\n');
    let row = |t: &mut String, head: String, f: &FrictionCounts| {
        let _ = write!(t, "{head},{},{},{}", f.contacts, f.sliding, f.near_cap);
        for n in f.below {
            let _ = write!(t, ",{n}");
        }
        t.push('\n');
    };
    let mut rows = 0;
    for s in &a.states {
        if let Some(f) = &s.friction_replayed {
            row(
                &mut t,
                format!(
                    "state,{},{},\"{}\",,,{}",
                    s.step,
                    s.time,
                    s.stage_name.replace('"', "'"),
                    s.relaxed
                ),
                f,
            );
            rows += 1;
        }
    }
    for p in &a.probe_friction {
        row(
            &mut t,
            format!("probe,,,{},{},{},true", p.direction, p.theta_deg, p.phase),
            &p.counts,
        );
        rows += 1;
    }
    (rows > 0).then_some(t)
}

/// One row per probe direction: dσ, dε, dε^p, dε^e and the plastic profiles.
pub fn envelope_csv(a: &RecordingAnalysis) -> Option<String> {
    let env = a.envelope.as_ref()?;
    let k = a.k_n_mpa;
    let mut t = String::from(
        "direction,theta_deg,dp_mpa,dq_mpa,d_eps_v,d_eps_gamma,d_eps_p_v,d_eps_p_gamma,\
         d_eps_e_v,d_eps_e_gamma,loaded,unloaded,creep_p_v,creep_p_gamma,plastic_v,plastic_gamma\n",
    );
    let nan = nalgebra::Vector2::new(f64::NAN, f64::NAN);
    // Per direction, the remaining strain's two parts: the creep the noise probe measured (the
    // same in every direction) and the rest, the response to dσ (Envelope::without_creep).
    let creep = env
        .creep()
        .map_or(nalgebra::Vector2::zeros(), |c| c.d_eps_p);
    for r in env.responses.iter().chain(env.noise.iter()) {
        let (e, p, el) = (
            r.d_eps.unwrap_or(nan),
            r.d_eps_p.unwrap_or(nan),
            r.d_eps_e().unwrap_or(nan),
        );
        let plastic = p - creep;
        let _ = writeln!(
            t,
            "{},{},{},{},{},{},{},{},{},{},\"{}\",\"{}\",{},{},{},{}",
            r.index,
            r.theta.to_degrees(),
            r.d_sigma.x * k,
            r.d_sigma.y * k,
            e.x,
            e.y,
            p.x,
            p.y,
            el.x,
            el.y,
            r.loaded.replace('"', "'"),
            r.unloaded.replace('"', "'"),
            creep.x,
            creep.y,
            plastic.x,
            plastic.y
        );
    }
    Some(t)
}

/// One row per pair of consecutive relaxed states: the strain increment of Eq. (6).
pub fn increments_csv(a: &RecordingAnalysis) -> String {
    let k = a.k_n_mpa;
    let mut t = String::from(
        "from_step,to_step,from_stage,to_stage,d_sigma1_mpa,d_sigma3_mpa,d_eps1,d_eps3,d_eps_v,d_eps_gamma\n",
    );
    for i in &a.increments_between_states {
        let _ = writeln!(
            t,
            "{},{},\"{}\",\"{}\",{},{},{},{},{},{}",
            i.from_step,
            i.to_step,
            i.from_stage.replace('"', "'"),
            i.to_stage.replace('"', "'"),
            i.d_sigma1 * k,
            i.d_sigma3 * k,
            i.d_eps1,
            i.d_eps3,
            i.d_eps_v,
            i.d_eps_gamma
        );
    }
    t
}

/// One row per failure-search pressure.
pub fn failure_csv(a: &RecordingAnalysis) -> Option<String> {
    let s = a.failure.as_ref()?;
    let mut t = String::from("p_mpa,q_stable_mpa,q_failed_mpa,q_c_mpa,q_c_over_p,trials\n");
    let show = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    for c in &s.points {
        let _ = writeln!(
            t,
            "{},{},{},{},{},{}",
            c.p,
            show(c.q_stable),
            show(c.q_failed),
            show(c.q_c()),
            show(c.q_c().map(|q| q / c.p)),
            c.trials
        );
    }
    Some(t)
}

/// One row per failure trial with its failure diagnostic (None without trials). Empty cells for
/// a trial recorded before the diagnostic existed; `top_particles` separated by spaces.
pub fn failure_trials_csv(a: &RecordingAnalysis) -> Option<String> {
    if a.failure_trials.is_empty() {
        return None;
    }
    let mut t = String::from(
        "pressure_index,trial,p_mpa,q_mpa,q_over_p,stable,outcome,kinetic_rate,kinetic_rate_std_error,\
         rate_checks,rate_start,rate_end,rate_in_ramp,rate_note,kinetic,top_share,top_particles,\
         top_touching,top_detached,localization\n",
    );
    for r in &a.failure_trials {
        let _ = write!(
            t,
            "{},{},{},{},{},{},\"{}\",",
            r.pressure_index,
            r.trial,
            r.p,
            r.q,
            r.q / r.p,
            r.stable,
            r.outcome.replace('"', "'")
        );
        let _ = match &r.diagnostic {
            Some(d) => writeln!(t, "{}", diagnosis_cells(d)),
            None => writeln!(t, ",,,,,,,,,,,,"),
        };
    }
    Some(t)
}

/// One row per stage that failed or did not relax, with its diagnostic (None without any).
pub fn stage_diagnoses_csv(a: &RecordingAnalysis) -> Option<String> {
    if a.stage_diagnoses.is_empty() {
        return None;
    }
    let mut t = String::from(
        "stage,stage_name,time,outcome,message,kinetic_rate,kinetic_rate_std_error,rate_checks,\
         rate_start,rate_end,rate_in_ramp,rate_note,kinetic,top_share,top_particles,top_touching,\
         top_detached,localization\n",
    );
    for s in &a.stage_diagnoses {
        let _ = writeln!(
            t,
            "{},\"{}\",{},{},\"{}\",{}",
            s.stage,
            s.stage_name.replace('"', "'"),
            s.time,
            s.outcome,
            s.message.replace('"', "'"),
            diagnosis_cells(&s.diagnostic)
        );
    }
    Some(t)
}

/// The 13 CSV cells of a diagnosis, from `kinetic_rate` to `localization`.
fn diagnosis_cells(d: &Diagnosis) -> String {
    format!(
        "{},{},{},{},{},{},\"{}\",{},{},{},{},{},{}",
        d.kinetic_rate,
        d.kinetic_rate_std_error,
        d.rate_checks,
        d.rate_start,
        d.rate_end,
        d.rate_in_ramp,
        d.rate_note.replace('"', "'"),
        d.kinetic,
        d.top_share,
        d.top_particles
            .iter()
            .map(u32::to_string)
            .collect::<Vec<_>>()
            .join(" "),
        d.top_touching,
        d.top_detached,
        d.localization
    )
}

/// How far the replayed values are from the live ones, over every state that could be replayed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ReplayCheck {
    /// States with the raw frames needed for each comparison.
    pub love_states: usize,
    pub coordination_states: usize,
    pub increments: usize,
    /// Largest |replayed − live|, relative to the largest |live| of the quantity.
    pub love: f64,
    pub void_ratio: f64,
    pub coordination: f64,
    pub increment: f64,
    /// Strain since t = 0 (the displacement gradient), membrane extents and area, kinetic energy.
    pub gradient_states: usize,
    pub gradient: f64,
    pub extents: f64,
    pub kinetic_states: usize,
    pub kinetic: f64,
    /// States whose recorded contacts were counted for friction, and how many of them disagree
    /// with the live sliding or near-cap count (0: the counts replay exactly).
    pub friction_states: usize,
    pub friction_mismatches: usize,
}

/// Compares every replayed quantity with the live one.
pub fn replay_check(a: &RecordingAnalysis) -> ReplayCheck {
    let mut c = ReplayCheck::default();
    let rel = |d: f64, scale: f64| if scale > 0.0 { d / scale } else { d };
    for s in &a.states {
        if let Some(l) = s.love_replayed {
            c.love_states += 1;
            let scale = s.love_live.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let d = (0..3)
                .map(|k| (l[k] - s.love_live[k]).abs())
                .fold(0.0, f64::max);
            c.love = c.love.max(rel(d, scale));
        }
        if let Some(v) = s.void_ratio_replayed {
            c.void_ratio = c
                .void_ratio
                .max(rel((v - s.void_ratio_live).abs(), s.void_ratio_live.abs()));
        }
        if let Some(g) = s.gradient_replayed {
            c.gradient_states += 1;
            let scale = s.gradient_live.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let d = (0..4)
                .map(|k| (g[k] - s.gradient_live[k]).abs())
                .fold(0.0, f64::max);
            c.gradient = c.gradient.max(rel(d, scale));
        }
        if let Some((w, h, area)) = s.extents_replayed {
            let (lw, lh, la) = s.extents_live;
            let d = [(w, lw), (h, lh), (area, la)]
                .iter()
                .map(|(r, l)| rel((r - l).abs(), l.abs()))
                .fold(0.0, f64::max);
            c.extents = c.extents.max(d);
        }
        if let Some((t, r)) = s.kinetic_replayed {
            c.kinetic_states += 1;
            let (lt, lr) = s.kinetic_live;
            let scale = (lt + lr).abs();
            c.kinetic = c
                .kinetic
                .max(rel((t - lt).abs().max((r - lr).abs()), scale));
        }
        if let Some(f) = s.friction_replayed {
            c.friction_states += 1;
            if f.sliding != s.sliding_live as usize || f.near_cap != s.near_cap_live as usize {
                c.friction_mismatches += 1;
            }
        }
        if let Some(n) = s.coordination_replayed {
            c.coordination_states += 1;
            c.coordination = c.coordination.max((n - s.coordination).abs());
        }
    }
    for i in &a.increments {
        c.increments += 1;
        let scale = i.live.0.abs().max(i.live.1.abs());
        let d = (i.replayed.0 - i.live.0)
            .abs()
            .max((i.replayed.1 - i.live.1).abs());
        c.increment = c.increment.max(rel(d, scale));
    }
    c
}
