//! CSV tables of one recording's analysis (stresses in MPa, angles in degrees), and the
//! replay-against-live comparison.
//!
//! Strains here are compression positive, as the paper's soil-mechanics convention has them
//! (ε1 = −dH/H > 0 when the sample shortens, so that E > 0): the negated displacement gradient.
//! `polypack run`'s stage table and stages.csv print the gradient itself (extension positive).

use std::sync::LazyLock;

use serde::Serialize;

use crate::csv_table::{self, Num};

use super::failure::Diagnosis;
use super::friction::{FrictionCounts, MARGIN_THRESHOLDS};
use super::recording::RecordingAnalysis;

/// A row of `states.csv`.
#[derive(Debug, Default, Serialize)]
pub struct StateRow<'a> {
    step: u64,
    time: Num,
    stage: u32,
    stage_name: &'a str,
    relaxed: bool,
    sigma1_mpa: Num,
    sigma3_mpa: Num,
    p_mpa: Num,
    q_mpa: Num,
    q_over_p: Num,
    eps1_compressive: Num,
    eps3_compressive: Num,
    coordination: Num,
    damage: Num,
    love_sigma1_mpa: Num,
    love_sigma3_mpa: Num,
    love_xy_mpa: Num,
    void_ratio: Num,
    fabric_phi0_deg: Num,
    fabric_b_over_a: Num,
    eq14_amplitude: Num,
    contacts_sliding: u32,
    contacts_near_cap: u32,
    dissipated_sliding_over_work: Num,
}

/// One row per recorded state.
pub fn states_rows(a: &RecordingAnalysis) -> Vec<StateRow<'_>> {
    let k = a.k_n_mpa;
    a.states
        .iter()
        .map(|s| {
            let (phi0, ba, amp) = s
                .fabric
                .as_ref()
                .map_or((f64::NAN, f64::NAN, f64::NAN), |f| {
                    (f.phi0.to_degrees(), f.b / f.a, f.eq14_amplitude.0)
                });
            StateRow {
                step: s.step,
                time: Num(s.time),
                stage: s.stage,
                stage_name: &s.stage_name,
                relaxed: s.relaxed,
                sigma1_mpa: Num(s.sigma1 * k),
                sigma3_mpa: Num(s.sigma3 * k),
                p_mpa: Num(s.p * k),
                q_mpa: Num(s.q * k),
                q_over_p: Num(if s.p > 0.0 { s.q / s.p } else { f64::NAN }),
                eps1_compressive: Num(s.eps1),
                eps3_compressive: Num(s.eps3),
                coordination: Num(s.coordination),
                damage: Num(s.damage),
                love_sigma1_mpa: Num(s.love_live[0] * k),
                love_sigma3_mpa: Num(s.love_live[1] * k),
                love_xy_mpa: Num(s.love_live[2] * k),
                void_ratio: Num(s.void_ratio_live),
                fabric_phi0_deg: Num(phi0),
                fabric_b_over_a: Num(ba),
                eq14_amplitude: Num(amp),
                contacts_sliding: s.sliding_live,
                contacts_near_cap: s.near_cap_live,
                dissipated_sliding_over_work: Num(if s.external_work != 0.0 {
                    s.dissipated_sliding / s.external_work
                } else {
                    f64::NAN
                }),
            }
        })
        .collect()
}

/// `states.csv`: [`states_rows`].
pub fn states_csv(a: &RecordingAnalysis) -> String {
    csv_table::to_string(&states_rows(a))
}

/// The columns `margin_below_{m:e}`, one per threshold of [`MARGIN_THRESHOLDS`].
static MARGIN_COLUMNS: LazyLock<[&'static str; MARGIN_THRESHOLDS.len()]> =
    LazyLock::new(|| MARGIN_THRESHOLDS.map(|m| &*format!("margin_below_{m:e}").leak()));

/// The contacts with a margin below each of [`MARGIN_THRESHOLDS`], in the columns
/// [`MARGIN_COLUMNS`] named after the same list.
#[derive(Debug, Default)]
pub struct MarginCounts([usize; MARGIN_THRESHOLDS.len()]);

impl Serialize for MarginCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct as _;
        let mut row = s.serialize_struct("MarginCounts", self.0.len())?;
        for (name, n) in MARGIN_COLUMNS.iter().zip(&self.0) {
            row.serialize_field(name, n)?;
        }
        row.end()
    }
}

/// The columns of a `friction.csv` row before its margin counts.
#[derive(Debug, Default, Serialize)]
pub struct FrictionHead<'a> {
    source: &'a str,
    step: Option<u64>,
    time: Option<Num>,
    stage_or_direction: String,
    theta_deg: Option<Num>,
    phase: &'a str,
    relaxed: bool,
    contacts: usize,
    sliding: usize,
    near_cap: usize,
}

/// A row of `friction.csv`.
pub type FrictionRow<'a> = (FrictionHead<'a>, MarginCounts);

/// One row per state whose contacts were recorded (`/state` with `/contacts` of its step, and
/// every probe state): contacts, sliding, near the cap, and the margins' histogram.
pub fn friction_rows(a: &RecordingAnalysis) -> Vec<FrictionRow<'_>> {
    let states = a.states.iter().filter_map(|s| {
        let f = s.friction_replayed.as_ref()?;
        let head = FrictionHead {
            source: "state",
            step: Some(s.step),
            time: Some(Num(s.time)),
            stage_or_direction: s.stage_name.clone(),
            relaxed: s.relaxed,
            ..FrictionHead::counts(f)
        };
        Some((head, MarginCounts(f.below)))
    });
    let probes = a.probe_friction.iter().map(|p| {
        let head = FrictionHead {
            source: "probe",
            stage_or_direction: p.direction.to_string(),
            theta_deg: Some(Num(p.theta_deg)),
            phase: &p.phase,
            relaxed: true,
            ..FrictionHead::counts(&p.counts)
        };
        (head, MarginCounts(p.counts.below))
    });
    states.chain(probes).collect()
}

impl FrictionHead<'_> {
    fn counts(f: &FrictionCounts) -> Self {
        FrictionHead {
            contacts: f.contacts,
            sliding: f.sliding,
            near_cap: f.near_cap,
            ..FrictionHead::default()
        }
    }
}

/// `friction.csv`: [`friction_rows`] (None without any).
pub fn friction_csv(a: &RecordingAnalysis) -> Option<String> {
    csv_table::unless_empty(&friction_rows(a))
}

/// A row of `envelope.csv`.
#[derive(Debug, Default, Serialize)]
pub struct EnvelopeRow<'a> {
    direction: u32,
    theta_deg: Num,
    dp_mpa: Num,
    dq_mpa: Num,
    d_eps_v: Num,
    d_eps_gamma: Num,
    d_eps_p_v: Num,
    d_eps_p_gamma: Num,
    d_eps_e_v: Num,
    d_eps_e_gamma: Num,
    loaded: &'a str,
    unloaded: &'a str,
    creep_p_v: Num,
    creep_p_gamma: Num,
    plastic_v: Num,
    plastic_gamma: Num,
}

/// One row per probe direction: dσ, dε, dε^p, dε^e and the plastic profiles (None without a
/// probe).
pub fn envelope_rows(a: &RecordingAnalysis) -> Option<Vec<EnvelopeRow<'_>>> {
    let env = a.envelope.as_ref()?;
    let k = a.k_n_mpa;
    let nan = nalgebra::Vector2::new(f64::NAN, f64::NAN);
    // Per direction, the remaining strain's two parts: the creep the noise probe measured (the
    // same in every direction) and the rest, the response to dσ (Envelope::without_creep).
    let creep = env
        .creep()
        .map_or(nalgebra::Vector2::zeros(), |c| c.d_eps_p);
    let rows = env.responses.iter().chain(env.noise.iter()).map(|r| {
        let (e, p, el) = (
            r.d_eps.unwrap_or(nan),
            r.d_eps_p.unwrap_or(nan),
            r.d_eps_e().unwrap_or(nan),
        );
        let plastic = p - creep;
        EnvelopeRow {
            direction: r.index,
            theta_deg: Num(r.theta.to_degrees()),
            dp_mpa: Num(r.d_sigma.x * k),
            dq_mpa: Num(r.d_sigma.y * k),
            d_eps_v: Num(e.x),
            d_eps_gamma: Num(e.y),
            d_eps_p_v: Num(p.x),
            d_eps_p_gamma: Num(p.y),
            d_eps_e_v: Num(el.x),
            d_eps_e_gamma: Num(el.y),
            loaded: &r.loaded,
            unloaded: &r.unloaded,
            creep_p_v: Num(creep.x),
            creep_p_gamma: Num(creep.y),
            plastic_v: Num(plastic.x),
            plastic_gamma: Num(plastic.y),
        }
    });
    Some(rows.collect())
}

/// `envelope.csv`: [`envelope_rows`].
pub fn envelope_csv(a: &RecordingAnalysis) -> Option<String> {
    envelope_rows(a).map(|rows| csv_table::to_string(&rows))
}

/// A row of `increments.csv`.
#[derive(Debug, Default, Serialize)]
pub struct IncrementRow<'a> {
    from_step: u64,
    to_step: u64,
    from_stage: &'a str,
    to_stage: &'a str,
    d_sigma1_mpa: Num,
    d_sigma3_mpa: Num,
    d_eps1: Num,
    d_eps3: Num,
    d_eps_v: Num,
    d_eps_gamma: Num,
}

/// One row per pair of consecutive relaxed states: the strain increment of Eq. (6).
pub fn increments_rows(a: &RecordingAnalysis) -> Vec<IncrementRow<'_>> {
    let k = a.k_n_mpa;
    a.increments_between_states
        .iter()
        .map(|i| IncrementRow {
            from_step: i.from_step,
            to_step: i.to_step,
            from_stage: &i.from_stage,
            to_stage: &i.to_stage,
            d_sigma1_mpa: Num(i.d_sigma1 * k),
            d_sigma3_mpa: Num(i.d_sigma3 * k),
            d_eps1: Num(i.d_eps1),
            d_eps3: Num(i.d_eps3),
            d_eps_v: Num(i.d_eps_v),
            d_eps_gamma: Num(i.d_eps_gamma),
        })
        .collect()
}

/// `increments.csv`: [`increments_rows`].
pub fn increments_csv(a: &RecordingAnalysis) -> String {
    csv_table::to_string(&increments_rows(a))
}

/// A row of `failure.csv`; a bound not found is an empty field.
#[derive(Debug, Default, Serialize)]
pub struct FailureRow {
    p_mpa: Num,
    q_stable_mpa: Option<Num>,
    q_failed_mpa: Option<Num>,
    q_c_mpa: Option<Num>,
    q_c_over_p: Option<Num>,
    trials: usize,
}

/// One row per failure-search pressure (None without a failure search).
pub fn failure_rows(a: &RecordingAnalysis) -> Option<Vec<FailureRow>> {
    let s = a.failure.as_ref()?;
    let rows = s.points.iter().map(|c| FailureRow {
        p_mpa: Num(c.p),
        q_stable_mpa: c.q_stable.map(Num),
        q_failed_mpa: c.q_failed.map(Num),
        q_c_mpa: c.q_c().map(Num),
        q_c_over_p: c.q_c().map(|q| Num(q / c.p)),
        trials: c.trials,
    });
    Some(rows.collect())
}

/// `failure.csv`: [`failure_rows`].
pub fn failure_csv(a: &RecordingAnalysis) -> Option<String> {
    failure_rows(a).map(|rows| csv_table::to_string(&rows))
}

/// The 13 cells of a failure diagnostic, from `kinetic_rate` to `localization`: empty for a
/// trial recorded before the diagnostic existed; `top_particles` separated by spaces.
#[derive(Debug, Default, Serialize)]
pub struct DiagnosisCells<'a> {
    kinetic_rate: Option<Num>,
    kinetic_rate_std_error: Option<Num>,
    rate_checks: Option<u32>,
    rate_start: Option<Num>,
    rate_end: Option<Num>,
    rate_in_ramp: Option<bool>,
    rate_note: Option<&'a str>,
    kinetic: Option<Num>,
    top_share: Option<Num>,
    top_particles: Option<String>,
    top_touching: Option<u32>,
    top_detached: Option<u32>,
    localization: Option<&'a str>,
}

impl<'a> DiagnosisCells<'a> {
    fn of(d: Option<&'a Diagnosis>) -> Self {
        let Some(d) = d else {
            return DiagnosisCells::default();
        };
        let particles: Vec<String> = d.top_particles.iter().map(u32::to_string).collect();
        DiagnosisCells {
            kinetic_rate: Some(Num(d.kinetic_rate)),
            kinetic_rate_std_error: Some(Num(d.kinetic_rate_std_error)),
            rate_checks: Some(d.rate_checks),
            rate_start: Some(Num(d.rate_start)),
            rate_end: Some(Num(d.rate_end)),
            rate_in_ramp: Some(d.rate_in_ramp),
            rate_note: Some(&d.rate_note),
            kinetic: Some(Num(d.kinetic)),
            top_share: Some(Num(d.top_share)),
            top_particles: Some(particles.join(" ")),
            top_touching: Some(d.top_touching),
            top_detached: Some(d.top_detached),
            localization: Some(&d.localization),
        }
    }
}

/// The columns of a `failure_trials.csv` row before its diagnostic.
#[derive(Debug, Default, Serialize)]
pub struct TrialCells<'a> {
    pressure_index: u32,
    trial: u32,
    p_mpa: Num,
    q_mpa: Num,
    q_over_p: Num,
    stable: bool,
    outcome: &'a str,
}

/// A row of `failure_trials.csv`.
pub type FailureTrialRow<'a> = (TrialCells<'a>, DiagnosisCells<'a>);

/// One row per failure trial with its failure diagnostic.
pub fn failure_trials_rows(a: &RecordingAnalysis) -> Vec<FailureTrialRow<'_>> {
    a.failure_trials
        .iter()
        .map(|r| {
            let trial = TrialCells {
                pressure_index: r.pressure_index,
                trial: r.trial,
                p_mpa: Num(r.p),
                q_mpa: Num(r.q),
                q_over_p: Num(r.q / r.p),
                stable: r.stable,
                outcome: &r.outcome,
            };
            (trial, DiagnosisCells::of(r.diagnostic.as_ref()))
        })
        .collect()
}

/// `failure_trials.csv`: [`failure_trials_rows`] (None without trials).
pub fn failure_trials_csv(a: &RecordingAnalysis) -> Option<String> {
    csv_table::unless_empty(&failure_trials_rows(a))
}

/// The columns of a `stage_diagnoses.csv` row before its diagnostic.
#[derive(Debug, Default, Serialize)]
pub struct StageCells<'a> {
    stage: u32,
    stage_name: &'a str,
    time: Num,
    outcome: &'a str,
    message: &'a str,
}

/// A row of `stage_diagnoses.csv`.
pub type StageDiagnosisRow<'a> = (StageCells<'a>, DiagnosisCells<'a>);

/// One row per stage that failed or did not relax, with its diagnostic.
pub fn stage_diagnoses_rows(a: &RecordingAnalysis) -> Vec<StageDiagnosisRow<'_>> {
    a.stage_diagnoses
        .iter()
        .map(|s| {
            let stage = StageCells {
                stage: s.stage,
                stage_name: &s.stage_name,
                time: Num(s.time),
                outcome: &s.outcome,
                message: &s.message,
            };
            (stage, DiagnosisCells::of(Some(&s.diagnostic)))
        })
        .collect()
}

/// `stage_diagnoses.csv`: [`stage_diagnoses_rows`] (None without any).
pub fn stage_diagnoses_csv(a: &RecordingAnalysis) -> Option<String> {
    csv_table::unless_empty(&stage_diagnoses_rows(a))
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
