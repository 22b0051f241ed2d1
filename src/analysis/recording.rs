//! One pass over a recording: every recorded state replayed ([`super::state`]), the probe
//! envelope if the run had one, the failure surface if it searched one. Streams the file: only
//! the latest frame of each raw topic is kept until the `/state` of its step arrives.

use serde::Serialize;

use crate::contact::law::ContactParameters;
use crate::record::{Frame, RecordError, Recording, proto, topic};
use crate::scene::Scene;

use super::envelope::{Envelope, EnvelopeAnalysis};
use super::fabric::tiling_coordination;
use super::failure::{
    Diagnosis, FailureLocalization, FailureSurface, TrialRow, surface, trial_rows,
};
use super::friction::{ProbeFriction, probe_friction};
use super::probe::{Increment, ProbeDataError, envelope};
use super::replay::strain_increment;
use super::state::{StateAnalysis, analyse_state};

/// Histogram bins of N(φ) (10° each).
pub const NORMAL_BINS: usize = 36;

/// Why a recording cannot be analysed.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(
        "{path} has no /sample message, which every analysis needs (it is written at t = 0 by \
         every polypack run; is this a polypack recording?)"
    )]
    NoSample { path: String },
    #[error(transparent)]
    Probe(#[from] ProbeDataError),
}

/// The strain increment of Eq. (6) between two consecutive relaxed states (compression positive),
/// measured on the earlier state's membrane, with the applied stress change.
#[derive(Clone, Debug, Serialize)]
pub struct StageIncrement {
    pub from_step: u64,
    pub to_step: u64,
    pub from_stage: String,
    pub to_stage: String,
    /// Over k_n.
    pub d_sigma1: f64,
    pub d_sigma3: f64,
    pub d_eps1: f64,
    pub d_eps3: f64,
    /// (dε_v, dε_γ) of Eq. (6).
    pub d_eps_v: f64,
    pub d_eps_gamma: f64,
}

/// A stage that failed or did not relax, with the diagnostic its stage-end event carries.
#[derive(Clone, Debug, Serialize)]
pub struct StageDiagnosis {
    pub stage: u32,
    pub stage_name: String,
    pub time: f64,
    /// "failed" or "not relaxed".
    pub outcome: String,
    pub message: String,
    pub diagnostic: Diagnosis,
}

/// Everything the analysis found in one recording.
#[derive(Debug, Serialize)]
pub struct RecordingAnalysis {
    pub path: String,
    pub k_n_mpa: f64,
    pub particles: usize,
    pub seed: u64,
    /// N0 of the tiling.
    pub n0: f64,
    pub states: Vec<StateAnalysis>,
    /// Between consecutive relaxed states that have particles and membrane recorded.
    pub increments_between_states: Vec<StageIncrement>,
    #[serde(skip)]
    pub envelope: Option<Envelope>,
    pub probe: Option<EnvelopeAnalysis>,
    #[serde(skip)]
    pub increments: Vec<Increment>,
    pub failure: Option<FailureSurface>,
    /// The friction of every probe state (sliding and near-cap contacts, margins).
    pub probe_friction: Vec<ProbeFriction>,
    /// Every failure trial with its diagnostic, and where the failed ones' motion was.
    pub failure_trials: Vec<TrialRow>,
    pub failure_localization: Option<FailureLocalization>,
    /// The stages that failed or did not relax, from their stage-end events.
    pub stage_diagnoses: Vec<StageDiagnosis>,
    /// What could not be computed, naming the topic and the scene setting that records it.
    pub missing: Vec<String>,
    /// The recording's truncation warning, if it was cut short.
    pub truncated: Option<String>,
    /// Frames the recorder dropped while it was behind the engine (`recording.drop_when_behind`):
    /// the states in these step ranges were analysed without those frames.
    pub gaps: Vec<GapReport>,
}

/// One run of frames of one topic that the recorder dropped (a `/gaps` message).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct GapReport {
    pub topic: String,
    pub frames: u64,
    pub first_step: u64,
    pub last_step: u64,
    pub first_time: f64,
    pub last_time: f64,
}

impl From<&proto::Gap> for GapReport {
    fn from(g: &proto::Gap) -> Self {
        GapReport {
            topic: g.topic.clone(),
            frames: g.frames,
            first_step: g.first_step,
            last_step: g.last_step,
            first_time: g.first_time,
            last_time: g.last_time,
        }
    }
}

/// One line per dropped topic: how many frames in how many gaps, over which steps.
pub fn gap_summary(gaps: &[GapReport]) -> Vec<String> {
    let mut topics: Vec<&str> = gaps.iter().map(|g| g.topic.as_str()).collect();
    topics.sort_unstable();
    topics.dedup();
    topics
        .iter()
        .map(|topic| {
            let of: Vec<&GapReport> = gaps.iter().filter(|g| g.topic == *topic).collect();
            let frames: u64 = of.iter().map(|g| g.frames).sum();
            let first = of.iter().map(|g| g.first_step).min().unwrap_or(0);
            let last = of.iter().map(|g| g.last_step).max().unwrap_or(0);
            format!(
                "{frames} frames of {topic} dropped in {} gaps between steps {first} and {last} \
                 (the recording was behind the engine; recording.drop_when_behind)",
                of.len()
            )
        })
        .collect()
}

/// Reads and analyses `path`.
pub fn analyse(path: &std::path::Path) -> Result<RecordingAnalysis, AnalysisError> {
    let rec = Recording::open(path)?;
    let law = contact_law(&rec);
    let topics = [
        topic::SAMPLE,
        topic::PARTICLES,
        topic::CONTACTS,
        topic::MEMBRANE,
        topic::STATE,
        topic::PROBE,
        topic::FAILURE,
        topic::GAPS,
        topic::EVENTS,
    ];
    let mut sample: Option<proto::Sample> = None;
    let mut n0 = 0.0;
    let (mut particles, mut contacts, mut membrane): (
        Option<proto::Particles>,
        Option<proto::Contacts>,
        Option<proto::Membrane>,
    ) = (None, None, None);
    let mut states = Vec::new();
    let mut probe_states = Vec::new();
    let mut trials = Vec::new();
    let mut gaps = Vec::new();
    let mut stage_diagnoses = Vec::new();
    let (mut seen_contacts, mut seen_state) = (false, false);
    let mut relaxed: Vec<(proto::SampleState, proto::Particles, proto::Membrane)> = Vec::new();
    for item in rec.frames(&topics) {
        match item?.frame {
            Frame::Sample(s) => {
                n0 = tiling_coordination(&s);
                sample = Some(s);
            }
            Frame::Particles(p) => particles = Some(p),
            Frame::Contacts(c) => {
                seen_contacts = true;
                contacts = Some(c);
            }
            Frame::Membrane(m) => membrane = Some(m),
            Frame::State(s) => {
                seen_state = true;
                let smp = sample.as_ref().ok_or_else(|| AnalysisError::NoSample {
                    path: path.display().to_string(),
                })?;
                let p = particles.as_ref().filter(|p| p.step == s.step);
                let c = contacts.as_ref().filter(|c| c.step == s.step);
                let m = membrane.as_ref().filter(|m| m.step == s.step);
                states.push(analyse_state(
                    &s,
                    smp,
                    n0,
                    p,
                    c,
                    m,
                    law.as_ref(),
                    NORMAL_BINS,
                ));
                if let (true, Some(p), Some(m)) = (s.relaxed, p, m) {
                    relaxed.push((s.clone(), p.clone(), m.clone()));
                }
            }
            Frame::Probe(p) => probe_states.push(*p),
            Frame::Trial(t) => trials.push(*t),
            Frame::Gap(g) => gaps.push(GapReport::from(&g)),
            Frame::Event(e) => {
                let outcome = match e.kind() {
                    proto::EventKind::Failed => "failed",
                    proto::EventKind::NotRelaxed => "not relaxed",
                    _ => continue,
                };
                if let Some(d) = &e.diagnostic {
                    stage_diagnoses.push(StageDiagnosis {
                        stage: e.stage,
                        stage_name: e.stage_name.clone(),
                        time: e.time,
                        outcome: outcome.into(),
                        message: e.message.clone(),
                        diagnostic: Diagnosis::from(d),
                    });
                }
            }
            _ => {}
        }
    }
    let sample = sample.ok_or_else(|| AnalysisError::NoSample {
        path: path.display().to_string(),
    })?;
    let k_n = sample.k_n_mpa;
    let mut missing = Vec::new();
    if !seen_state {
        missing.push(
            "no /state messages: stresses, strains and N against time need \
             recording.state = \"relaxed\" or \"every N steps\""
                .to_string(),
        );
    }
    if !seen_contacts && probe_states.is_empty() {
        missing.push(
            "no /contacts messages: N(φ), the fabric tensor and the replayed Love stress need \
             recording.contacts = \"relaxed\" or \"every N steps\""
                .to_string(),
        );
    }
    let (envelope_data, probe, increments) = if probe_states.is_empty() {
        (None, None, Vec::new())
    } else {
        let (env, inc) = envelope(&probe_states)?;
        let a = env.analyse();
        (Some(env), Some(a), inc)
    };
    let increments_between_states = relaxed
        .windows(2)
        .map(|w| {
            let ((sa, pa, ma), (sb, pb, _)) = (&w[0], &w[1]);
            let (d1, d3) = strain_increment(ma, pa, pb);
            StageIncrement {
                from_step: sa.step,
                to_step: sb.step,
                from_stage: sa.stage_name.clone(),
                to_stage: sb.stage_name.clone(),
                d_sigma1: sb.sigma1 - sa.sigma1,
                d_sigma3: sb.sigma3 - sa.sigma3,
                d_eps1: d1,
                d_eps3: d3,
                d_eps_v: d1 + d3,
                d_eps_gamma: d1 - d3,
            }
        })
        .collect();
    let probe_friction = law
        .as_ref()
        .map(|l| probe_friction(&probe_states, l))
        .unwrap_or_default();
    Ok(RecordingAnalysis {
        increments_between_states,
        probe_friction,
        path: path.display().to_string(),
        k_n_mpa: k_n,
        particles: sample.x.len(),
        seed: sample.seed,
        n0,
        states,
        envelope: envelope_data,
        probe,
        increments,
        failure: (!trials.is_empty()).then(|| surface(&trials, k_n)),
        failure_trials: trial_rows(&trials, k_n),
        failure_localization: (!trials.is_empty()).then(|| FailureLocalization::of(&trials)),
        stage_diagnoses,
        missing,
        truncated: rec.truncation().map(|t| t.to_string()),
        gaps,
    })
}

/// The recording's contact law, from the scene in its run metadata (None for a recording
/// without one: then margins are not counted).
fn contact_law(rec: &Recording) -> Option<ContactParameters> {
    let text = rec.run_metadata()?.get("resolved_config")?;
    let scene = Scene::from_toml_str(text, "<recording>").ok()?;
    Some(scene.engine_config().contact)
}
