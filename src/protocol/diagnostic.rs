//! The failure diagnostic of a stage end (issue 14): whether the packing is failing as the paper's
//! criterion has it, or one particle is. Sec. IV A: below q_c "the sample reaches a stable state
//! with an exponential decay of its kinetic energy"; above it "the sample develops an instability
//! and fails". Two numbers read that criterion off a run:
//!
//! - the **kinetic-energy rate**: the least-squares slope of ln E_kin against time over the
//!   relaxation checks of the last [`RATE_WINDOW`] of the stage (negative: decaying, positive:
//!   growing), with its standard error;
//! - the **localization** of the motion at the stage end: the share of the kinetic energy carried
//!   by the top 1 % ([`TOP_ONE_IN`]) of the particles ranked by kinetic energy, and whether those touch
//!   the membrane — a failure carried by a corner particle slipping out is not the packing's.
//!
//! Everything here is computed once per stage end from what the runner keeps (the kinetic energy
//! at each relaxation check, the particle state and the membrane at the end) and recorded as
//! [`proto::FailureDiagnostic`] (proto/ is the contract; readers take it from the recording).

use crate::dynamics::Particles;
use crate::math::Real;
use crate::record::proto;

/// Span of the rate fit, t0: the relaxation checks of the last t0 of the stage. Long enough to
/// hold a few hundred checks at the default check interval (100 steps of λ/20: 250 checks per
/// t0), so a stage that ends by running out of time is judged on its late behaviour, not on the
/// transient right after the ramp; a relaxation shorter than this is fitted whole.
pub const RATE_WINDOW: Real = 1.0;

/// Checks needed for a standard error of the rate (two give a slope, with no error).
pub const MIN_RATE_CHECKS: usize = 3;

/// The top is one particle in this many, rounded up: 1 % (at least one particle). For the
/// paper's 10 × 10 sample that is the single fastest particle; 4 for 20 × 20.
pub const TOP_ONE_IN: usize = 100;

/// The top carrying at least this share of the kinetic energy is *localized* motion. If the
/// energy were spread evenly the top 1 % would carry about 1 %; a packing failing in the bulk
/// (a shear band, a collapse) moves many particles, and its top 1 % carry a few to a few tens of
/// per cent (3–18 % in the twelve failed trials of `scenes/failure.toml`), while one corner
/// particle slipping out carries almost all of it (95 % for the bundled biaxial scene with
/// seed 1). Half of all the energy in 1 % of the particles is unmistakably a few particles
/// moving on their own.
pub const LOCALIZED_SHARE: Real = 0.5;

/// The kinetic energy at one relaxation (or ramp) check of a stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KineticCheck {
    pub time: Real,
    /// Translational + rotational kinetic energy of the packing (the ledger's).
    pub kinetic: Real,
    /// Whether the check was made during the ramp.
    pub ramping: bool,
}

/// The fit of ln E_kin = a + rate · t.
#[derive(Clone, Debug, PartialEq)]
pub struct RateFit {
    /// 1/t0; NaN with fewer than 2 checks.
    pub rate: Real,
    /// NaN with fewer than [`MIN_RATE_CHECKS`] checks.
    pub std_error: Real,
    pub checks: usize,
    /// Time of the first and the last check fitted (NaN without checks).
    pub start: Real,
    pub end: Real,
    /// The stage ended in its ramp: the window holds ramp checks.
    pub in_ramp: bool,
    /// Why the rate is missing or short; empty when it is a full fit.
    pub note: String,
}

/// The rate over the last [`RATE_WINDOW`] of `history` (checks in time order): its relaxation
/// checks, or its ramp checks when the stage never left the ramp. Checks with E_kin ≤ 0 or not
/// finite have no logarithm and are left out (and counted in the note).
pub fn kinetic_rate(history: &[KineticCheck]) -> RateFit {
    let relaxing: Vec<&KineticCheck> = history.iter().filter(|c| !c.ramping).collect();
    let in_ramp = relaxing.is_empty() && !history.is_empty();
    let phase: Vec<&KineticCheck> = if in_ramp {
        history.iter().collect()
    } else {
        relaxing
    };
    let end_time = phase.last().map_or(Real::NAN, |c| c.time);
    let window: Vec<&KineticCheck> = phase
        .into_iter()
        .filter(|c| c.time >= end_time - RATE_WINDOW)
        .collect();
    let usable: Vec<(Real, Real)> = window
        .iter()
        .filter(|c| c.kinetic > 0.0 && c.kinetic.is_finite())
        .map(|c| (c.time, c.kinetic.ln()))
        .collect();
    let dropped = window.len() - usable.len();
    let mut notes = Vec::new();
    if in_ramp {
        notes.push("the stage ended during its ramp: ramp checks fitted".to_string());
    }
    if dropped > 0 {
        notes.push(format!(
            "{dropped} check(s) with no finite positive kinetic energy left out"
        ));
    }
    let (rate, std_error) = match usable.len() {
        0 => {
            notes.push(if history.is_empty() {
                "no check: the stage ended before its first check".to_string()
            } else {
                "no check with a kinetic energy to fit".to_string()
            });
            (Real::NAN, Real::NAN)
        }
        1 => {
            notes.push(
                "1 check (e.g. relaxed at the first check after the ramp): no rate".to_string(),
            );
            (Real::NAN, Real::NAN)
        }
        n => {
            let (slope, se) = least_squares_slope(&usable);
            if n < MIN_RATE_CHECKS {
                notes.push(format!("{n} checks: no standard error"));
            }
            (slope, se)
        }
    };
    RateFit {
        rate,
        std_error,
        checks: usable.len(),
        start: usable.first().map_or(Real::NAN, |p| p.0),
        end: usable.last().map_or(Real::NAN, |p| p.0),
        in_ramp,
        note: notes.join("; "),
    }
}

/// Slope of y on x and its standard error (NaN below [`MIN_RATE_CHECKS`] points or when the
/// x do not spread).
fn least_squares_slope(points: &[(Real, Real)]) -> (Real, Real) {
    let n = points.len() as Real;
    let mx = points.iter().map(|p| p.0).sum::<Real>() / n;
    let my = points.iter().map(|p| p.1).sum::<Real>() / n;
    let sxx: Real = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: Real = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return (Real::NAN, Real::NAN);
    }
    let slope = sxy / sxx;
    if points.len() < MIN_RATE_CHECKS {
        return (slope, Real::NAN);
    }
    let intercept = my - slope * mx;
    let ssr: Real = points
        .iter()
        .map(|p| (p.1 - intercept - slope * p.0).powi(2))
        .sum();
    (slope, (ssr / (n - 2.0) / sxx).sqrt())
}

/// How localized the motion is, and the verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// Total kinetic energy.
    pub kinetic: Real,
    /// Share of it carried by the top particles.
    pub share: Real,
    /// The top particles, largest kinetic energy first, and their kinetic energies.
    pub top: Vec<u32>,
    pub top_kinetic: Vec<Real>,
    /// How many of the top touch the membrane, and how many have left the packing.
    pub touching: usize,
    pub detached: usize,
    pub verdict: proto::Localization,
}

/// The kinetic energy of each particle, λ² m v²/2 + λ² I ω²/2 (the engine's convention, Eq. (3)
/// in the paper's units); 0 for fixed particles, which the ledger leaves out too.
pub fn particle_kinetic(particles: &Particles, lambda: Real) -> Vec<Real> {
    let l2 = lambda * lambda;
    (0..particles.len())
        .map(|k| {
            if particles.is_fixed(k) {
                0.0
            } else {
                0.5 * l2
                    * (particles.mass[k] * particles.velocity[k].norm_squared()
                        + particles.inertia[k] * particles.omega[k] * particles.omega[k])
            }
        })
        .collect()
}

/// The number of particles in the top 1 % of `n` ([`TOP_ONE_IN`]; at least one, at most n).
pub fn top_count(n: usize) -> usize {
    n.div_ceil(TOP_ONE_IN).clamp(1.min(n), n)
}

/// The localization of `kinetic` (per particle): the top [`top_count`] particles by kinetic
/// energy, the share they carry, and how many of them are at the membrane (`touching`, ascending
/// ids) or have left the packing through it (`detached`, any order).
pub fn localization(kinetic: &[Real], touching: &[u32], detached: &[u32]) -> Motion {
    let mut order: Vec<usize> = (0..kinetic.len()).collect();
    // A non-finite energy ranks first: it is the blow-up.
    let key = |k: usize| {
        let e = kinetic[k];
        if e.is_finite() { e } else { Real::INFINITY }
    };
    order.sort_by(|&a, &b| key(b).total_cmp(&key(a)).then(a.cmp(&b)));
    let top: Vec<usize> = order[..top_count(kinetic.len())].to_vec();
    let total: Real = kinetic.iter().sum();
    let top_sum: Real = top.iter().map(|&k| kinetic[k]).sum();
    let ids: Vec<u32> = top.iter().map(|&k| k as u32).collect();
    let touching_n = ids
        .iter()
        .filter(|id| touching.binary_search(id).is_ok())
        .count();
    let detached_n = ids.iter().filter(|id| detached.contains(id)).count();
    let at_membrane = ids
        .iter()
        .filter(|id| touching.binary_search(id).is_ok() || detached.contains(id))
        .count();
    let (share, verdict) = if !total.is_finite() {
        (Real::NAN, proto::Localization::NotFinite)
    } else if total <= 0.0 {
        (Real::NAN, proto::Localization::AtRest)
    } else {
        let share = top_sum / total;
        let verdict = if share < LOCALIZED_SHARE {
            proto::Localization::Bulk
        } else if at_membrane == ids.len() {
            proto::Localization::AtMembrane
        } else {
            proto::Localization::Inside
        };
        (share, verdict)
    };
    Motion {
        kinetic: total,
        share,
        top_kinetic: top.iter().map(|&k| kinetic[k]).collect(),
        top: ids,
        touching: touching_n,
        detached: detached_n,
        verdict,
    }
}

/// The recorded diagnostic of a rate fit and a localization.
pub fn diagnostic(rate: &RateFit, motion: &Motion) -> proto::FailureDiagnostic {
    proto::FailureDiagnostic {
        kinetic_rate: rate.rate,
        kinetic_rate_std_error: rate.std_error,
        rate_checks: rate.checks as u32,
        rate_start: rate.start,
        rate_end: rate.end,
        rate_in_ramp: rate.in_ramp,
        rate_note: rate.note.clone(),
        kinetic: motion.kinetic,
        top_share: motion.share,
        top_particles: motion.top.clone(),
        top_kinetic: motion.top_kinetic.clone(),
        top_touching: motion.touching as u32,
        top_detached: motion.detached as u32,
        localization: motion.verdict as i32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn history(rate: Real, t_ramp: Real, t_end: Real, dt: Real) -> Vec<KineticCheck> {
        let n = (t_end / dt).round() as usize;
        (1..=n)
            .map(|k| {
                let t = k as Real * dt;
                KineticCheck {
                    time: t,
                    kinetic: 1e-3 * (rate * t).exp(),
                    ramping: t <= t_ramp,
                }
            })
            .collect()
    }

    #[test]
    fn the_rate_of_an_exponential_decay_is_recovered_over_the_last_window() {
        // A ramp with growing energy, then decay at −7/t0: only the relaxation counts.
        let mut h = history(3.0, 1.0, 1.0, 4e-3);
        let t1 = h.last().unwrap().time;
        let e1 = h.last().unwrap().kinetic;
        for k in 1..=750 {
            let t = t1 + k as Real * 4e-3;
            h.push(KineticCheck {
                time: t,
                kinetic: e1 * (-7.0 * (t - t1)).exp(),
                ramping: false,
            });
        }
        let f = kinetic_rate(&h);
        assert!((f.rate + 7.0).abs() < 1e-9, "{f:?}");
        assert!(f.std_error < 1e-9, "{f:?}");
        assert!(!f.in_ramp && f.note.is_empty(), "{f:?}");
        // The last t0 only: 250 or 251 checks of 4e-3 t0 (the first one by rounding).
        assert!((250..=251).contains(&f.checks), "{f:?}");
        assert!(
            (f.end - f.start - RATE_WINDOW).abs() <= 4e-3 + 1e-9,
            "{f:?}"
        );
    }

    #[test]
    fn growth_gives_a_positive_rate_and_noise_a_standard_error() {
        let mut h = history(2.5, 0.5, 2.0, 1e-2);
        // Multiplicative noise: the slope stays near 2.5, the error is no longer zero.
        for (k, c) in h.iter_mut().enumerate() {
            c.kinetic *= if k % 2 == 0 { 1.1 } else { 1.0 / 1.1 };
        }
        let f = kinetic_rate(&h);
        assert!((f.rate - 2.5).abs() < 0.05, "{f:?}");
        assert!(f.std_error > 1e-4 && f.std_error < 0.1, "{f:?}");
    }

    #[test]
    fn short_windows_say_what_they_lack_and_never_panic() {
        let check = |t: Real, e: Real, ramping: bool| KineticCheck {
            time: t,
            kinetic: e,
            ramping,
        };
        let none = kinetic_rate(&[]);
        assert!(none.rate.is_nan() && none.checks == 0 && none.note.contains("no check"));
        // Relaxed at the first check after the ramp.
        let one = kinetic_rate(&[
            check(0.9, 1.0, true),
            check(1.0, 0.5, true),
            check(1.1, 0.2, false),
        ]);
        assert!(one.rate.is_nan() && one.checks == 1, "{one:?}");
        assert!(one.note.contains("1 check"), "{one:?}");
        let two = kinetic_rate(&[
            check(1.0, 1.0, false),
            check(2.0, (-1.0 as Real).exp(), false),
        ]);
        assert!(
            (two.rate + 1.0).abs() < 1e-12 && two.std_error.is_nan(),
            "{two:?}"
        );
        assert!(two.note.contains("no standard error"), "{two:?}");
        // Ended in the ramp: the ramp checks are fitted and flagged.
        let ramp = kinetic_rate(&[
            check(0.1, 1.0, true),
            check(0.2, 2.0, true),
            check(0.3, 4.0, true),
        ]);
        assert!(
            ramp.in_ramp && (ramp.rate - 2.0_f64.ln() / 0.1).abs() < 1e-9,
            "{ramp:?}"
        );
        // Zero kinetic energy has no logarithm.
        let zero = kinetic_rate(&[check(1.0, 0.0, false), check(2.0, 0.0, false)]);
        assert!(
            zero.rate.is_nan() && zero.note.contains("left out"),
            "{zero:?}"
        );
    }

    #[test]
    fn one_fast_particle_on_the_membrane_is_localized_at_the_membrane() {
        let mut e = vec![1e-9; 100];
        e[9] = 1e-6;
        let touching: Vec<u32> = (0..10).chain([19, 29]).collect();
        let m = localization(&e, &touching, &[]);
        assert_eq!(m.top, vec![9]);
        assert!(m.share > 0.9, "{m:?}");
        assert_eq!((m.touching, m.detached), (1, 0));
        assert_eq!(m.verdict, proto::Localization::AtMembrane);
        // The same particle after it has left the packing still counts as the membrane's.
        let m = localization(&e, &[0, 1, 2], &[9]);
        assert_eq!((m.touching, m.detached), (0, 1));
        assert_eq!(m.verdict, proto::Localization::AtMembrane);
        // The same energy on an interior particle is localized inside.
        let m = localization(&e, &[0, 1, 2], &[]);
        assert_eq!(m.verdict, proto::Localization::Inside);
    }

    #[test]
    fn spread_motion_is_the_bulk() {
        // 400 particles (top 4), energy spread with a mild gradient: the top carry ~1 %.
        let e: Vec<Real> = (0..400).map(|k| 1e-6 * (1.0 + k as Real / 400.0)).collect();
        let touching: Vec<u32> = (396..400).collect();
        let m = localization(&e, &touching, &[]);
        assert_eq!(m.top, vec![399, 398, 397, 396]);
        assert_eq!(m.touching, 4);
        assert!(m.share < 0.05, "{m:?}");
        assert_eq!(m.verdict, proto::Localization::Bulk);
    }

    #[test]
    fn the_top_is_one_percent_and_at_least_one_particle() {
        assert_eq!(
            [
                top_count(0),
                top_count(1),
                top_count(100),
                top_count(101),
                top_count(700),
                top_count(900)
            ],
            [0, 1, 1, 2, 7, 9]
        );
        let m = localization(&[0.0, 0.0], &[], &[]);
        assert_eq!(m.verdict, proto::Localization::AtRest);
        let m = localization(&[1.0, Real::NAN, 2.0], &[], &[]);
        assert_eq!(
            (m.top.clone(), m.verdict),
            (vec![1], proto::Localization::NotFinite)
        );
    }

    #[test]
    fn the_kinetic_energy_follows_the_engines_convention() {
        let mut p = Particles::new();
        let shape = crate::geometry::ConvexPolygon::from_world_vertices(&[
            crate::math::Point::new(0.0, 0.0),
            crate::math::Point::new(1.0, 0.0),
            crate::math::Point::new(1.0, 1.0),
            crate::math::Point::new(0.0, 1.0),
        ])
        .expect("a square")
        .0;
        let k = p.push(shape, crate::math::Point::new(0.5, 0.5), 0.0);
        p.velocity[k] = crate::math::Vector::new(3.0, 4.0);
        p.omega[k] = 2.0;
        let lambda = 0.1;
        let e = particle_kinetic(&p, lambda)[k];
        let want = 0.5 * lambda * lambda * (p.mass[k] * 25.0 + p.inertia[k] * 4.0);
        assert!((e - want).abs() < 1e-15 * want, "{e} vs {want}");
    }
}
