//! The failure surface from recorded bisection trials (`/failure`, Sec. IV A): the bracket of
//! q_c at each pressure, recomputed from the trials themselves, and the power law of Eq. (13),
//! q_c/p0 = μ* (p/p0)^β with p0 = 1 MPa; and each trial's failure diagnostic as recorded
//! ([`crate::protocol::diagnostic`] computes it in the run): whether a failure is the bulk's.

use serde::Serialize;

use crate::record::proto;

use super::fit::{self, Fit, FitError};

/// The reference pressure p0 of Eq. (13), MPa.
pub const P0_MPA: f64 = 1.0;

/// q_c at one pressure (stresses in MPa).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CriticalPoint {
    pub pressure_index: u32,
    pub p: f64,
    /// The largest stable and the smallest unstable q tried; None when no trial was.
    pub q_stable: Option<f64>,
    pub q_failed: Option<f64>,
    pub trials: usize,
}

impl CriticalPoint {
    /// The middle of the bracket, when it is closed.
    pub fn q_c(&self) -> Option<f64> {
        Some(0.5 * (self.q_stable? + self.q_failed?))
    }

    /// Half the bracket width: the uncertainty of q_c from the bisection alone.
    pub fn half_width(&self) -> Option<f64> {
        Some(0.5 * (self.q_failed? - self.q_stable?))
    }
}

/// The surface: one point per pressure and the fit of Eq. (13) (None with fewer than 3 closed
/// brackets, or if the fit fails; the reason is kept).
#[derive(Clone, Debug, Serialize)]
pub struct FailureSurface {
    pub points: Vec<CriticalPoint>,
    /// Parameters ["mu_star", "beta"].
    #[serde(skip)]
    pub fit: Option<Fit>,
    pub mu_star: Option<(f64, f64)>,
    pub beta: Option<(f64, f64)>,
    pub fit_problem: Option<String>,
}

/// The brackets of `trials` (any order), stresses converted to MPa with `k_n`.
pub fn critical_points(trials: &[proto::FailureTrial], k_n: f64) -> Vec<CriticalPoint> {
    let mut points: Vec<CriticalPoint> = Vec::new();
    for t in trials {
        let k = match points
            .iter()
            .position(|c| c.pressure_index == t.pressure_index)
        {
            Some(k) => k,
            None => {
                points.push(CriticalPoint {
                    pressure_index: t.pressure_index,
                    p: t.p * k_n,
                    q_stable: None,
                    q_failed: None,
                    trials: 0,
                });
                points.len() - 1
            }
        };
        let c = &mut points[k];
        c.trials += 1;
        let q = t.q * k_n;
        if t.stable {
            c.q_stable = Some(c.q_stable.map_or(q, |s: f64| s.max(q)));
        } else {
            c.q_failed = Some(c.q_failed.map_or(q, |f: f64| f.min(q)));
        }
    }
    points.sort_by_key(|c| c.pressure_index);
    points
}

/// The surface with the Eq. (13) fit.
pub fn surface(trials: &[proto::FailureTrial], k_n: f64) -> FailureSurface {
    let points = critical_points(trials, k_n);
    let (x, y): (Vec<f64>, Vec<f64>) = points
        .iter()
        .filter_map(|c| Some((c.p / P0_MPA, c.q_c()? / P0_MPA)))
        .unzip();
    let fitted: Result<Fit, FitError> = if x.len() < 3 {
        Err(FitError::TooFewPoints {
            points: x.len(),
            params: 2,
        })
    } else {
        fit::power_law(&x, &y).map(|f| f.renamed(&["mu_star", "beta"]))
    };
    match fitted {
        Ok(f) => FailureSurface {
            mu_star: f.get("mu_star"),
            beta: f.get("beta"),
            fit: Some(f),
            points,
            fit_problem: None,
        },
        Err(e) => FailureSurface {
            points,
            fit: None,
            mu_star: None,
            beta: None,
            fit_problem: Some(e.to_string()),
        },
    }
}

/// A recorded [`proto::FailureDiagnostic`] for tables (stresses untouched: it has none).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Slope of ln E_kin against time, 1/t0 (negative: decaying), and its standard error.
    pub kinetic_rate: f64,
    pub kinetic_rate_std_error: f64,
    pub rate_checks: u32,
    pub rate_start: f64,
    pub rate_end: f64,
    pub rate_in_ramp: bool,
    pub rate_note: String,
    /// Kinetic energy at the end, and the share the top 1 % carry.
    pub kinetic: f64,
    pub top_share: f64,
    pub top_particles: Vec<u32>,
    pub top_touching: u32,
    pub top_detached: u32,
    /// "bulk", "localized at the membrane", "localized inside", ….
    pub localization: String,
}

impl From<&proto::FailureDiagnostic> for Diagnosis {
    fn from(d: &proto::FailureDiagnostic) -> Self {
        Diagnosis {
            kinetic_rate: d.kinetic_rate,
            kinetic_rate_std_error: d.kinetic_rate_std_error,
            rate_checks: d.rate_checks,
            rate_start: d.rate_start,
            rate_end: d.rate_end,
            rate_in_ramp: d.rate_in_ramp,
            rate_note: d.rate_note.clone(),
            kinetic: d.kinetic,
            top_share: d.top_share,
            top_particles: d.top_particles.clone(),
            top_touching: d.top_touching,
            top_detached: d.top_detached,
            localization: localization_label(verdict(d)).to_string(),
        }
    }
}

impl Diagnosis {
    /// One line for people: the rate with its window, and where the kinetic energy is.
    pub fn describe(&self) -> String {
        let rate = if self.kinetic_rate.is_finite() {
            let trend = if self.kinetic_rate < 0.0 {
                "decaying"
            } else {
                "growing"
            };
            let se = if self.kinetic_rate_std_error.is_finite() {
                format!(" ± {:.3}", self.kinetic_rate_std_error)
            } else {
                String::new()
            };
            format!(
                "E_kin {trend} at {:+.3}{se} /t0 over {} checks (t = {:.3}–{:.3} t0{})",
                self.kinetic_rate,
                self.rate_checks,
                self.rate_start,
                self.rate_end,
                if self.rate_in_ramp {
                    ", in the ramp"
                } else {
                    ""
                }
            )
        } else {
            "E_kin rate n/a".to_string()
        };
        let note = if self.rate_note.is_empty() {
            String::new()
        } else {
            format!(" [{}]", self.rate_note)
        };
        let share = if self.top_share.is_finite() {
            format!("{:.1} %", 100.0 * self.top_share)
        } else {
            "n/a".into()
        };
        format!(
            "{rate}{note}; top 1 % {:?} carry {share} of E_kin = {:.3e} ({} touch the membrane, \
             {} left the packing): {}",
            self.top_particles,
            self.kinetic,
            self.top_touching,
            self.top_detached,
            self.localization
        )
    }
}

/// One failure trial with its diagnostic (stresses in MPa).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialRow {
    pub pressure_index: u32,
    pub trial: u32,
    pub p: f64,
    pub q: f64,
    pub stable: bool,
    pub outcome: String,
    /// None for a trial recorded before the diagnostic existed.
    pub diagnostic: Option<Diagnosis>,
}

/// Every trial as recorded, in recording order.
pub fn trial_rows(trials: &[proto::FailureTrial], k_n: f64) -> Vec<TrialRow> {
    trials
        .iter()
        .map(|t| TrialRow {
            pressure_index: t.pressure_index,
            trial: t.trial,
            p: t.p * k_n,
            q: t.q * k_n,
            stable: t.stable,
            outcome: t.outcome.clone(),
            diagnostic: t.diagnostic.as_ref().map(Diagnosis::from),
        })
        .collect()
}

/// Where the failed (not stable) trials' kinetic energy was, counted by verdict.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct FailureLocalization {
    pub failed: usize,
    /// Failed trials without a diagnostic (recorded before it existed).
    pub undiagnosed: usize,
    pub bulk: usize,
    pub at_membrane: usize,
    pub inside: usize,
    /// At rest or not finite (a numerical blow-up).
    pub other: usize,
}

impl FailureLocalization {
    /// The share of the diagnosed failures that are the bulk's (None without any).
    pub fn bulk_fraction(&self) -> Option<f64> {
        let n = self.failed - self.undiagnosed;
        (n > 0).then(|| self.bulk as f64 / n as f64)
    }

    /// Counts of `trials`' failed ones.
    pub fn of(trials: &[proto::FailureTrial]) -> Self {
        let mut c = FailureLocalization::default();
        for t in trials.iter().filter(|t| !t.stable) {
            c.failed += 1;
            match t.diagnostic.as_ref().map(verdict) {
                None | Some(proto::Localization::Unspecified) => c.undiagnosed += 1,
                Some(proto::Localization::Bulk) => c.bulk += 1,
                Some(proto::Localization::AtMembrane) => c.at_membrane += 1,
                Some(proto::Localization::Inside) => c.inside += 1,
                Some(_) => c.other += 1,
            }
        }
        c
    }

    /// One sentence: "3 failed trials: 1 in the bulk (33 %), 2 localized at the membrane".
    pub fn sentence(&self) -> String {
        if self.failed == 0 {
            return "no failed trial".into();
        }
        let mut parts = vec![format!(
            "{} in the bulk{}",
            self.bulk,
            self.bulk_fraction().map_or(String::new(), |f| format!(
                " ({:.0} % of the diagnosed)",
                100.0 * f
            ))
        )];
        for (n, what) in [
            (self.at_membrane, "localized at the membrane"),
            (self.inside, "localized inside"),
            (self.other, "at rest or not finite"),
            (
                self.undiagnosed,
                "without a diagnostic (recorded before it existed)",
            ),
        ] {
            if n > 0 {
                parts.push(format!("{n} {what}"));
            }
        }
        format!("{} failed trials: {}", self.failed, parts.join(", "))
    }
}

/// The verdict as words: "bulk", "localized at the membrane", ….
pub fn localization_label(l: proto::Localization) -> &'static str {
    match l {
        proto::Localization::Unspecified => "not computed",
        proto::Localization::Bulk => "bulk",
        proto::Localization::AtMembrane => "localized at the membrane",
        proto::Localization::Inside => "localized inside",
        proto::Localization::AtRest => "at rest",
        proto::Localization::NotFinite => "not finite",
    }
}

/// The verdict of a recorded diagnostic (an unknown value reads as not computed).
pub fn verdict(d: &proto::FailureDiagnostic) -> proto::Localization {
    proto::Localization::try_from(d.localization).unwrap_or(proto::Localization::Unspecified)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(k: u32, p: f64, q: f64, stable: bool) -> proto::FailureTrial {
        proto::FailureTrial {
            pressure_index: k,
            p,
            q,
            stable,
            ..Default::default()
        }
    }

    #[test]
    fn brackets_are_the_tightest_stable_and_failed_trials() {
        let t = [
            trial(0, 1.0, 0.5, true),
            trial(0, 1.0, 0.75, false),
            trial(0, 1.0, 0.625, true),
            trial(1, 2.0, 1.0, false),
        ];
        let c = critical_points(&t, 2.0);
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].q_stable, c[0].q_failed), (Some(1.25), Some(1.5)));
        assert_eq!(c[0].q_c(), Some(1.375));
        assert_eq!((c[1].q_stable, c[1].q_failed), (None, Some(2.0)));
        assert_eq!(c[1].q_c(), None);
    }

    #[test]
    fn failures_are_counted_by_where_their_kinetic_energy_was() {
        let with = |stable: bool, l: Option<proto::Localization>| proto::FailureTrial {
            stable,
            diagnostic: l.map(|l| proto::FailureDiagnostic {
                localization: l as i32,
                ..Default::default()
            }),
            ..trial(0, 1.0, 0.5, stable)
        };
        use proto::Localization as L;
        let t = [
            with(true, Some(L::Bulk)),
            with(false, Some(L::Bulk)),
            with(false, Some(L::AtMembrane)),
            with(false, Some(L::AtMembrane)),
            with(false, Some(L::Inside)),
            // A trial recorded before the diagnostic existed.
            with(false, None),
        ];
        let c = FailureLocalization::of(&t);
        assert_eq!(
            (c.failed, c.bulk, c.at_membrane, c.inside, c.undiagnosed),
            (5, 1, 2, 1, 1)
        );
        assert_eq!(c.bulk_fraction(), Some(0.25));
        let s = c.sentence();
        assert!(s.starts_with("5 failed trials: 1 in the bulk (25 %"), "{s}");
        assert!(s.contains("2 localized at the membrane"), "{s}");
        let rows = trial_rows(&t, 2.0);
        assert!(rows[5].diagnostic.is_none());
        assert_eq!(
            rows[2].diagnostic.as_ref().map(|d| d.localization.as_str()),
            Some("localized at the membrane")
        );
        let none = FailureLocalization::of(&[]);
        assert_eq!(
            (none.bulk_fraction(), none.sentence()),
            (None, "no failed trial".into())
        );
    }

    #[test]
    fn the_power_law_of_eq_13_is_recovered() {
        let (mu, beta) = (0.62, 0.83);
        let t: Vec<_> = [0.25, 0.5, 1.0, 2.0, 4.0]
            .iter()
            .enumerate()
            .flat_map(|(k, &p)| {
                let q = mu * f64::powf(p, beta);
                [
                    trial(k as u32, p, q - 1e-9, true),
                    trial(k as u32, p, q + 1e-9, false),
                ]
            })
            .collect();
        let s = surface(&t, 1.0);
        let (m, _) = s.mu_star.expect("fit");
        let (b, _) = s.beta.expect("fit");
        assert!((m - mu).abs() < 1e-7, "{m}");
        assert!((b - beta).abs() < 1e-7, "{b}");
    }
}
