//! The failure surface q_c/p0 = μ* (p/p0)^β, Eq. (13), as a power law fitted on y itself.

use nalgebra::DMatrix;

use super::lm::{Jacobian, LmOptions, levenberg_marquardt};
use super::{Fit, FitError, check_enough, check_finite, check_len, polynomial};

/// Power law y = a x^b (parameters "a", "b"), Eq. (13) with y = q_c/p0 and x = p/p0, where
/// a = μ* and b = β: rename with [`Fit::renamed`].
///
/// Levenberg–Marquardt on y, started from the linear fit of ln y on ln x over the points with
/// y > 0 (at least two are needed). Every x must be positive.
pub fn power_law(x: &[f64], y: &[f64]) -> Result<Fit, FitError> {
    check_len("x", y.len(), x.len())?;
    check_finite("x", x)?;
    check_finite("y", y)?;
    check_enough(y.len(), 2)?;
    if let Some((i, &v)) = x.iter().enumerate().find(|(_, v)| **v <= 0.0) {
        return Err(FitError::OutOfDomain {
            what: "x",
            index: i,
            value: v,
            requirement: "x > 0",
        });
    }
    let (log_x, log_y): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(_, yi)| **yi > 0.0)
        .map(|(xi, yi)| (xi.ln(), yi.ln()))
        .unzip();
    if log_y.len() < 2 {
        let (i, &v) = y
            .iter()
            .enumerate()
            .find(|(_, v)| **v <= 0.0)
            .expect("fewer than two positive y among at least two points");
        return Err(FitError::OutOfDomain {
            what: "y",
            index: i,
            value: v,
            requirement: "at least two points with y > 0 to start the fit",
        });
    }
    let start = polynomial(&log_x, &log_y, 1)?;
    let start = [start.params[0].exp(), start.params[1]];

    let model = |b: &[f64]| -> Option<Vec<f64>> {
        Some(x.iter().map(|&xi| b[0] * xi.powf(b[1])).collect())
    };
    let jacobian = |b: &[f64]| power_law_jacobian(b, x);
    levenberg_marquardt(
        y,
        &start,
        &["a", "b"],
        &model,
        Jacobian::Analytic(&jacobian),
        &LmOptions::default(),
    )
}

/// ∂(a x^b)/∂[a, b].
fn power_law_jacobian(b: &[f64], x: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(x.len(), 2, |i, j| {
        let power = x[i].powf(b[1]);
        if j == 0 {
            power
        } else {
            b[0] * power * x[i].ln()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_close, assert_jacobian, grid, monte_carlo, noisy};
    use super::*;

    #[test]
    fn power_law_recovers_failure_surface_exactly() {
        let p = grid(0.1, 3.0, 15);
        let qc: Vec<f64> = p.iter().map(|v| 0.45 * v.powf(0.83)).collect();
        let fit = power_law(&p, &qc).unwrap().renamed(&["mu_star", "beta"]);
        assert_close(&fit.params, &[0.45, 0.83], 1e-10);
        let (mu_star, _) = fit.get("mu_star").unwrap();
        assert!((mu_star - 0.45).abs() < 1e-10);
        assert!(fit.get("a").is_none());
    }

    #[test]
    fn power_law_errors_match_monte_carlo_spread() {
        let p = grid(0.1, 3.0, 20);
        monte_carlo(500, 2, |rng| {
            let y = noisy(&p, |v| 0.45 * v.powf(0.83), 0.01, rng);
            power_law(&p, &y).unwrap()
        });
    }

    #[test]
    fn analytic_jacobian_matches_central_differences() {
        let x = grid(0.2, 3.0, 9);
        let power = |b: &[f64]| x.iter().map(|v| b[0] * v.powf(b[1])).collect();
        assert_jacobian(power_law_jacobian(&[0.45, 0.83], &x), &power, &[0.45, 0.83]);
    }
}
