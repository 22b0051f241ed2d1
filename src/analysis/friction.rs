//! Where the plasticity of a stress increment can come from (Sec. III B): contacts whose
//! tangential spring slides at the Coulomb cap, and how far below the cap the others are.
//! The friction margin 1 − ζ|ξ|/(μδ) ([`friction_margin`]) is 0 at the cap; a probe of |dσ|
//! changes a contact's forces by about |dσ|/p of themselves, so only contacts with a smaller
//! margin than that can slide in it, and a probe from a state without them is elastic.

use serde::Serialize;

use crate::contact::law::{ContactParameters, friction_margin, near_cap};
use crate::record::proto;

/// The margins the histogram counts below: 10⁻⁸ (at the cap, to rounding), 10⁻⁶ … 10⁻¹.
pub const MARGIN_THRESHOLDS: [f64; 7] = [1e-8, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1];

/// The friction of one recorded contact state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct FrictionCounts {
    pub contacts: usize,
    /// Contacts flagged sliding (at the cap in the step recorded).
    pub sliding: usize,
    /// Sliding, or with a margin below 10⁻⁴ ([`near_cap`]): as the engine counts
    /// `contacts_near_cap` live.
    pub near_cap: usize,
    /// Contacts with a margin below each of [`MARGIN_THRESHOLDS`] (cumulative).
    pub below: [usize; 7],
}

/// Counts a recorded `/contacts` frame (or a probe state's contacts) against the scene's
/// contact law.
pub fn friction_counts(c: &proto::Contacts, p: &ContactParameters) -> FrictionCounts {
    let mut f = FrictionCounts {
        contacts: c.i.len(),
        ..Default::default()
    };
    for k in 0..c.i.len() {
        let sliding = c.sliding.get(k).copied().unwrap_or(false);
        let (delta, xi) = (
            c.delta.get(k).copied().unwrap_or(0.0),
            c.xi.get(k).copied().unwrap_or(0.0),
        );
        f.sliding += usize::from(sliding);
        f.near_cap += usize::from(near_cap(sliding, delta, xi, p));
        if let Some(m) = friction_margin(delta, xi, p) {
            for (n, t) in f.below.iter_mut().zip(MARGIN_THRESHOLDS) {
                *n += usize::from(m < t);
            }
        }
    }
    f
}

/// The friction of one probe state (its phase and direction).
#[derive(Clone, Debug, Serialize)]
pub struct ProbeFriction {
    pub direction: u32,
    pub theta_deg: f64,
    pub magnitude: f64,
    /// "base", "loaded" or "unloaded".
    pub phase: String,
    pub counts: FrictionCounts,
}

/// One row per probe state that carries contacts.
pub fn probe_friction(states: &[proto::ProbeState], p: &ContactParameters) -> Vec<ProbeFriction> {
    states
        .iter()
        .filter_map(|s| {
            let c = s.contacts.as_ref()?;
            Some(ProbeFriction {
                direction: s.direction,
                theta_deg: s.theta.to_degrees(),
                magnitude: s.magnitude,
                phase: match s.phase() {
                    proto::ProbePhase::Base => "base",
                    proto::ProbePhase::Loaded => "loaded",
                    proto::ProbePhase::Unloaded => "unloaded",
                    _ => "unspecified",
                }
                .into(),
                counts: friction_counts(c, p),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_margins_from_the_cap() {
        let p = ContactParameters::default();
        let delta = 0.01;
        let cap = p.mu * delta / p.zeta;
        // At the cap and sliding; stuck at the cap; 2e-5, 2e-3 and 0.5 below; no overlap.
        let xi = [
            cap,
            -cap,
            cap * (1.0 - 2e-5),
            cap * (1.0 - 2e-3),
            0.5 * cap,
            0.0,
        ];
        let c = proto::Contacts {
            i: vec![0; 6],
            j: vec![1; 6],
            delta: vec![delta, delta, delta, delta, delta, 0.0],
            xi: xi.to_vec(),
            sliding: vec![true, false, false, false, false, false],
            ..Default::default()
        };
        let f = friction_counts(&c, &p);
        assert_eq!(f.contacts, 6);
        assert_eq!(f.sliding, 1);
        assert_eq!(f.near_cap, 3);
        assert_eq!(f.below, [2, 2, 2, 3, 3, 4, 4]);
    }
}
