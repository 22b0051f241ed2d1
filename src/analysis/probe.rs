//! A probe's envelope from its recorded `/probe` states: every strain increment is recomputed
//! from the recorded particle poses on the base state's membrane, and compared with the value
//! the engine measured live.

use crate::math::{Real, Vector, pq, theta_hat};
use crate::record::proto::{self, ProbePhase};

use super::envelope::{Envelope, Response};
use super::replay::{strain_increment, strain_vector};

/// Why recorded probe states cannot make an envelope.
#[derive(Debug, thiserror::Error)]
pub enum ProbeDataError {
    #[error(
        "the recording has no /probe messages: it is not a probe run (add a [probe] table to \
         the scene; see scenes/README.md)"
    )]
    NoProbe,
    #[error("the /probe topic has no BASE state before its directions")]
    NoBase,
    #[error("/probe state of direction {direction} ({phase}) lacks its {field}")]
    Missing {
        direction: u32,
        phase: &'static str,
        field: &'static str,
    },
}

/// One recorded state's increment: replayed from poses, and as recorded live.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Increment {
    pub direction: u32,
    pub loaded: bool,
    /// (dε1, dε3), compression positive, recomputed from the recording.
    pub replayed: (Real, Real),
    /// (dε1, dε3) as the engine measured them during the run.
    pub live: (Real, Real),
}

/// The envelope of recorded probe states (in recording order: BASE, then LOADED / UNLOADED by
/// direction), and every increment's replayed and live values.
pub fn envelope(
    states: &[proto::ProbeState],
) -> Result<(Envelope, Vec<Increment>), ProbeDataError> {
    if states.is_empty() {
        return Err(ProbeDataError::NoProbe);
    }
    let base = states
        .iter()
        .find(|s| s.phase == ProbePhase::Base as i32)
        .ok_or(ProbeDataError::NoBase)?;
    let missing = |s: &proto::ProbeState, field: &'static str| ProbeDataError::Missing {
        direction: s.direction,
        phase: match ProbePhase::try_from(s.phase) {
            Ok(ProbePhase::Base) => "BASE",
            Ok(ProbePhase::Loaded) => "LOADED",
            Ok(ProbePhase::Unloaded) => "UNLOADED",
            _ => "unspecified",
        },
        field,
    };
    let base_state = base.state.as_ref().ok_or_else(|| missing(base, "state"))?;
    let base_particles = base
        .particles
        .as_ref()
        .ok_or_else(|| missing(base, "particles"))?;
    let base_membrane = base
        .membrane
        .as_ref()
        .ok_or_else(|| missing(base, "membrane"))?;
    let (p, q) = pq(base_state.sigma1, base_state.sigma3);
    let n = base.directions;

    let mut responses: Vec<Response> = Vec::new();
    let mut noise: Option<Response> = None;
    let mut increments = Vec::new();
    for s in states.iter().filter(|s| s.phase != ProbePhase::Base as i32) {
        let loaded = s.phase == ProbePhase::Loaded as i32;
        let particles = s
            .particles
            .as_ref()
            .ok_or_else(|| missing(s, "particles"))?;
        let replayed = strain_increment(base_membrane, base_particles, particles);
        increments.push(Increment {
            direction: s.direction,
            loaded,
            replayed,
            live: (s.d_eps1, s.d_eps3),
        });
        let relaxed = s.outcome == "relaxed";
        let eps = relaxed.then(|| strain_vector(replayed.0, replayed.1));
        let slot = if s.direction >= n {
            &mut noise
        } else {
            if responses.last().is_none_or(|r| r.index != s.direction) {
                responses.push(new_response(s));
            }
            // Stays Some: pushed just above when missing.
            let last = responses.len() - 1;
            fill(&mut responses[last], loaded, eps, &s.outcome);
            continue;
        };
        let r = slot.get_or_insert_with(|| new_response(s));
        fill(r, loaded, eps, &s.outcome);
    }
    Ok((
        Envelope {
            p,
            q,
            responses,
            noise,
        },
        increments,
    ))
}

fn new_response(s: &proto::ProbeState) -> Response {
    Response {
        index: s.direction,
        theta: s.theta,
        d_sigma: theta_hat(s.theta) * s.magnitude,
        d_eps: None,
        d_eps_p: None,
        loaded: "not reached".into(),
        unloaded: "not reached".into(),
    }
}

fn fill(r: &mut Response, loaded: bool, eps: Option<Vector>, outcome: &str) {
    if loaded {
        r.d_eps = eps;
        r.loaded = outcome.to_string();
    } else {
        r.d_eps_p = eps;
        r.unloaded = outcome.to_string();
    }
}
