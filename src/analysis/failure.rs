//! The failure surface from recorded bisection trials (`/failure`, Sec. IV A): the bracket of
//! q_c at each pressure, recomputed from the trials themselves, and the power law of Eq. (13),
//! q_c/p0 = μ* (p/p0)^β with p0 = 1 MPa.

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
