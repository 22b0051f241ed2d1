//! The contact force of Eq. (4) with the Brendel–Cundall tangential spring of Eq. (1), in the
//! dimensionless units of Sec. II C (k_n ℓ0 = 1, time in units of the loading time t0).
//!
//! # Sign conventions
//! The relative velocity at the contact is that of i's material point with respect to j's,
//! `v = (v_i + ω_i × ℓ_i) − (v_j + ω_j × ℓ_j)` — Eq. (2) with the rotation terms written so
//! that both are material-point velocities (the printed signs of the ω terms make the expression
//! depend on where the branch vectors start, which a relative velocity must not). With n̂ from i
//! into j, `v_n = v·n̂ > 0` is approach. The force acting on j is
//! `F = (δ + λγ m* v_n) n̂ + ζ(ξ + λγ m* v_t) t̂` and the force on i is −F (Eq. 3 carries
//! `+Σ f_i^c` on the left, so f^c is the reaction). The tangential damping is written with the
//! sign that dissipates: the printed `ξ − λγ m v_t` would pump energy in through sliding contacts
//! for the elastic part's sign `f_t^e = −k_t ξ` (Sec. II A). The energy ledger shows the result is
//! dissipative; [`ContactForce::viscous_power`] is never negative.
//!
//! # Tangential spring (Eq. 1, read with the sentence before it)
//! ξ accumulates the tangential relative displacement while ζ|ξ| < μδ and is held at the
//! Coulomb cap ζ|ξ| = μδ while sliding. It is a scalar coordinate along the current t̂, so it
//! follows the rotation of the contact frame by construction: the spring force is always
//! tangent to the current contact line. The increment uses the trapezoidal rule on v_t between
//! force evaluations, which keeps the history second-order accurate in dt.

use crate::geometry::Overlap;
use crate::math::{Real, Vector, cross};

/// The dimensionless microscopic parameters of Table I that enter the contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParameters {
    /// Viscosity γ (Table I: 0.1).
    pub gamma: Real,
    /// Friction coefficient μ (Table I: 0.25).
    pub mu: Real,
    /// Stiffness ratio ζ = k_t/k_n (Table I: 0.33).
    pub zeta: Real,
    /// Time ratio λ = t_s/t0 (Table I: 8e-4).
    pub lambda: Real,
}

impl Default for ContactParameters {
    /// Table I.
    fn default() -> Self {
        ContactParameters {
            gamma: 0.1,
            mu: 0.25,
            zeta: 0.33,
            lambda: 8e-4,
        }
    }
}

impl ContactParameters {
    /// Whether the tangential spring can carry load at all (μ > 0 and ζ > 0). When it cannot,
    /// no tangential history is kept.
    #[inline]
    pub fn has_friction(&self) -> bool {
        self.mu > 0.0 && self.zeta > 0.0
    }
}

/// What a contact remembers from one step to the next.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactHistory {
    /// Tangential spring ξ along the current t̂ (Eq. 1).
    pub xi: Real,
    /// Tangential relative velocity at the previous force evaluation (for the trapezoidal rule).
    pub vt: Real,
}

/// The force of one contact and the quantities the energy ledger and the recorder need.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce {
    /// Force on the second polygon (j); the first (i) receives −force.
    pub force: Vector,
    /// Elastic normal force δ (Eq. 4).
    pub fn_elastic: Real,
    /// Normal force including damping, F·n̂.
    pub normal: Real,
    /// Tangential force including damping, F·t̂.
    pub tangential: Real,
    /// Whether the spring is at the Coulomb cap this step.
    pub sliding: bool,
    /// Power dissipated by the dashpots, λγ m* (v_n² + ζ v_t²) ≥ 0.
    pub viscous_power: Real,
    /// Power put into the elastic normal force, δ v_n (v_n > 0 approach).
    pub elastic_power: Real,
    /// Energy dissipated by sliding during this step, μδ·(slip beyond the cap) ≥ 0.
    pub sliding_loss: Real,
    /// Energy stored in the two springs after this step, ½δ² + ½ζξ².
    pub elastic_energy: Real,
    /// Torque on i (about its centroid) and on j.
    pub torque_i: Real,
    pub torque_j: Real,
}

/// Eq. (4) for the overlap `ov` of polygons i (first) and j (second) with relative
/// material-point velocity `v` (i with respect to j, Eq. 2), reduced mass `m_eff`, and the
/// pair's history (`None` for a contact that has just closed). `dt` is the time since the
/// previous force evaluation. Returns the force and the updated history.
#[inline]
pub fn contact_force(
    ov: &Overlap,
    v: &Vector,
    m_eff: Real,
    p: &ContactParameters,
    history: Option<&ContactHistory>,
    dt: Real,
) -> (ContactForce, ContactHistory) {
    let v_n = v.dot(&ov.normal);
    let v_t = v.dot(&ov.tangent);
    let damping = p.lambda * p.gamma * m_eff;
    let delta = ov.delta;

    let (xi, sliding, sliding_loss) = if p.has_friction() {
        let (xi0, vt0) = match history {
            Some(h) => (h.xi, h.vt),
            // The contact closed somewhere during the last interval: count half of it.
            None => (0.0, 0.0),
        };
        let trial = xi0 + 0.5 * (vt0 + v_t) * dt;
        let cap = p.mu * delta.max(0.0) / p.zeta;
        if trial.abs() > cap {
            let capped = cap.copysign(trial);
            (capped, true, p.zeta * cap * (trial.abs() - cap))
        } else {
            (trial, false, 0.0)
        }
    } else {
        (0.0, false, 0.0)
    };

    let normal = delta + damping * v_n;
    let tangential = p.zeta * (xi + damping * v_t);
    let force = ov.normal * normal + ov.tangent * tangential;
    let torque_i = -cross(&ov.branch_a, &force);
    let torque_j = cross(&ov.branch_b, &force);
    (
        ContactForce {
            force,
            fn_elastic: delta,
            normal,
            tangential,
            sliding,
            viscous_power: damping * (v_n * v_n + p.zeta * v_t * v_t),
            elastic_power: delta * v_n,
            sliding_loss,
            elastic_energy: 0.5 * delta * delta + 0.5 * p.zeta * xi * xi,
            torque_i,
            torque_j,
        },
        ContactHistory { xi, vt: v_t },
    )
}

/// The friction margin of a contact, 1 − ζ|ξ|/(μδ): 0 at the Coulomb cap (sliding, or stuck
/// exactly at the cap), 1 for an unloaded spring. `None` when the contact carries no friction
/// (δ ≤ 0, or μ or ζ zero). A probe of |dσ| changes a contact's forces by about |dσ|/p of
/// themselves, so only contacts with a margin below that can slide in it: the margin is what
/// decides whether a small increment has a plastic part (Sec. III B).
#[inline]
pub fn friction_margin(delta: Real, xi: Real, p: &ContactParameters) -> Option<Real> {
    (p.has_friction() && delta > 0.0).then(|| 1.0 - p.zeta * xi.abs() / (p.mu * delta))
}

/// The margin below which [`friction_margin`] counts a contact as near the cap: the default
/// probe's |dσ|/p (Sec. III B: 10⁻⁴).
pub const NEAR_CAP_MARGIN: Real = 1e-4;

/// Whether a contact is near the Coulomb cap: sliding in its last step, or with a friction margin
/// below [`NEAR_CAP_MARGIN`] (stuck at or just under the cap).
#[inline]
pub fn near_cap(sliding: bool, delta: Real, xi: Real, p: &ContactParameters) -> bool {
    sliding || friction_margin(delta, xi, p).is_some_and(|m| m < NEAR_CAP_MARGIN)
}

/// Reduced mass m* = (1/m_i + 1/m_j)⁻¹ from inverse masses (0 for a fixed body). Two fixed
/// bodies get m* = 0: neither moves, and their dashpot must not produce an infinite force.
#[inline]
pub fn reduced_mass(inv_mass_i: Real, inv_mass_j: Real) -> Real {
    let s = inv_mass_i + inv_mass_j;
    if s > 0.0 { 1.0 / s } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point;

    fn flat_overlap(delta: Real) -> Overlap {
        Overlap {
            area: delta,
            point: Point::new(0.0, 0.0),
            c1: Point::new(0.0, -0.5),
            c2: Point::new(0.0, 0.5),
            crossings: 2,
            chord: 1.0,
            tangent: Vector::y(),
            normal: Vector::x(),
            delta,
            branch_a: Vector::new(0.5, 0.0),
            branch_b: Vector::new(-0.5, 0.0),
        }
    }

    #[test]
    fn elastic_normal_force_repels() {
        let p = ContactParameters::default();
        let (f, _) = contact_force(&flat_overlap(0.01), &Vector::zeros(), 0.5, &p, None, 1e-5);
        assert!(f.force.x > 0.0, "force on j points from i into j");
        assert!((f.force.x - 0.01).abs() < 1e-15);
    }

    #[test]
    fn damping_resists_approach_and_separation() {
        let p = ContactParameters::default();
        let ov = flat_overlap(0.01);
        let (approach, _) = contact_force(&ov, &Vector::new(1.0, 0.0), 0.5, &p, None, 1e-5);
        let (separate, _) = contact_force(&ov, &Vector::new(-1.0, 0.0), 0.5, &p, None, 1e-5);
        assert!(approach.normal > 0.01 && separate.normal < 0.01);
        assert!(approach.viscous_power > 0.0 && separate.viscous_power > 0.0);
    }

    #[test]
    fn tangential_spring_is_capped_at_coulomb() {
        let p = ContactParameters::default();
        let ov = flat_overlap(0.01);
        let mut h = ContactHistory::default();
        let dt = 1e-3;
        let mut slid = false;
        for _ in 0..1000 {
            // i moves along +t̂ relative to j: the spring on i pulls back (force on j along +t̂).
            let (f, next) = contact_force(&ov, &Vector::new(0.0, 1.0), 0.5, &p, Some(&h), dt);
            assert!(p.zeta * next.xi.abs() <= p.mu * ov.delta * (1.0 + 1e-12));
            slid |= f.sliding;
            h = next;
        }
        assert!(slid);
        assert!((p.zeta * h.xi - p.mu * ov.delta).abs() < 1e-15);
    }

    #[test]
    fn friction_margin_is_zero_at_the_cap_and_one_unloaded() {
        let p = ContactParameters::default();
        let delta = 0.01;
        let cap = p.mu * delta / p.zeta;
        assert_eq!(friction_margin(delta, 0.0, &p), Some(1.0));
        assert!(friction_margin(delta, -cap, &p).unwrap().abs() < 1e-15);
        assert!((friction_margin(delta, 0.5 * cap, &p).unwrap() - 0.5).abs() < 1e-15);
        assert_eq!(friction_margin(0.0, 0.0, &p), None);
        let frictionless = ContactParameters { mu: 0.0, ..p };
        assert_eq!(friction_margin(delta, 0.0, &frictionless), None);
    }

    #[test]
    fn no_history_without_friction() {
        let p = ContactParameters {
            mu: 0.0,
            ..Default::default()
        };
        let (f, h) = contact_force(
            &flat_overlap(0.01),
            &Vector::new(0.0, 1.0),
            0.5,
            &p,
            None,
            1e-3,
        );
        assert_eq!(h.xi, 0.0);
        assert!(!f.sliding);
    }
}
