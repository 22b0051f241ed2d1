//! Nonlinear least squares by Levenberg–Marquardt, the solver behind [`power_law`] and
//! [`plastic_modulus`], and open to any model with [`levenberg_marquardt`].
//!
//! [`power_law`]: super::power_law
//! [`plastic_modulus`]: super::plastic_modulus

use nalgebra::{DMatrix, DVector};

use super::linear::solve_least_squares;
use super::{Fit, FitError, assemble, check_enough, check_finite, check_len};

/// How [`levenberg_marquardt`] gets the model's Jacobian ∂f_i/∂β_j (rows: points).
pub enum Jacobian<'a> {
    Analytic(&'a dyn Fn(&[f64]) -> DMatrix<f64>),
    /// Central differences with step ε^(1/3) max(|β_j|, 1e-8), one-sided at a domain edge.
    FiniteDifference,
}

/// Stopping rules of [`levenberg_marquardt`].
#[derive(Debug, Clone, Copy)]
pub struct LmOptions {
    /// Jacobian evaluations before giving up with [`FitError::NoConvergence`].
    pub max_iterations: usize,
    /// Converged when an accepted step changes no parameter by more than this, relatively.
    pub x_tolerance: f64,
    /// Converged when the full Gauss–Newton step would lower the RSS by less than this
    /// fraction (gᵀ(JᵀJ)⁻¹g / RSS, g = Jᵀr): the iterate is that close to the minimum.
    pub f_tolerance: f64,
    /// Converged, once no step lowers the RSS in floating point, when the residual is this
    /// close to orthogonal to every Jacobian column (cosine), or when it is below
    /// √ε ‖y‖, an exact fit to rounding.
    pub g_tolerance: f64,
    /// Initial damping, relative to the (unit) diagonal of the column-scaled JᵀJ.
    pub initial_lambda: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            x_tolerance: 1e-12,
            f_tolerance: 1e-12,
            g_tolerance: 1e-6,
            initial_lambda: 1e-3,
        }
    }
}

/// Nonlinear least squares, min_β Σ_i (y_i − f_i(β))², by Levenberg–Marquardt with Marquardt's
/// diagonal scaling.
///
/// `model` returns all n predictions f_i(β), or `None` where β is outside the model's domain:
/// such a trial step is rejected and the damping raised, so the iterate never leaves the domain.
/// The covariance comes from the Jacobian at the optimum.
pub fn levenberg_marquardt(
    y: &[f64],
    start: &[f64],
    names: &[&'static str],
    model: &dyn Fn(&[f64]) -> Option<Vec<f64>>,
    jacobian: Jacobian<'_>,
    options: &LmOptions,
) -> Result<Fit, FitError> {
    let (n, k) = (y.len(), start.len());
    check_len("names", k, names.len())?;
    check_finite("y", y)?;
    check_enough(n, k)?;
    let yv = DVector::from_column_slice(y);
    let evaluate = |b: &[f64]| -> Option<DVector<f64>> {
        if b.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let f = model(b)?;
        if f.len() != n || f.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(&yv - DVector::from_vec(f))
    };
    let jacobian_at = |b: &[f64], r: &DVector<f64>| -> Result<DMatrix<f64>, FitError> {
        let jac = match &jacobian {
            Jacobian::Analytic(j) => j(b),
            Jacobian::FiniteDifference => finite_difference_jacobian(b, r, &evaluate)?,
        };
        if jac.nrows() != n || jac.ncols() != k {
            return Err(FitError::LengthMismatch {
                what: "Jacobian entries",
                expected: n * k,
                found: jac.len(),
            });
        }
        if let Some(index) = jac.iter().position(|v| !v.is_finite()) {
            return Err(FitError::NonFinite {
                what: "Jacobian",
                index,
                value: jac[index],
            });
        }
        Ok(jac)
    };

    let mut params = start.to_vec();
    let mut residuals = evaluate(&params).ok_or_else(|| FitError::InfeasibleStart {
        start: params.clone(),
    })?;
    let mut rss = residuals.norm_squared();
    let floor = (f64::EPSILON * yv.norm()).powi(2);
    let mut lambda = options.initial_lambda;
    let mut converged = rss <= floor;
    let mut iterations = 0;
    while !converged {
        if iterations == options.max_iterations {
            return Err(FitError::NoConvergence {
                iterations,
                rss,
                params,
            });
        }
        iterations += 1;
        let jac = jacobian_at(&params, &residuals)?;
        let scale: Vec<f64> = jac.column_iter().map(|c| c.norm()).collect();
        let rank = scale.iter().filter(|s| **s > 0.0).count();
        if rank < k {
            return Err(FitError::SingularDesign { params: k, rank });
        }
        let scaled = DMatrix::from_fn(n, k, |i, j| jac[(i, j)] / scale[j]);
        let gradient = scaled.tr_mul(&residuals);
        let normal = scaled.tr_mul(&scaled);
        let gauss_newton = normal.clone().cholesky().map(|c| c.solve(&gradient));
        let predicted_gain = gauss_newton
            .as_ref()
            .map_or(f64::INFINITY, |step| gradient.dot(step) / rss);
        if predicted_gain <= options.f_tolerance {
            // One last undamped Gauss–Newton step: quadratic convergence makes the remaining
            // error negligible, so the optimum does not depend on where the test fired.
            if let Some(step) = gauss_newton {
                let trial: Vec<f64> = (0..k).map(|j| params[j] + step[j] / scale[j]).collect();
                if let Some(r) = evaluate(&trial)
                    && r.norm_squared() <= rss
                {
                    params = trial;
                    rss = r.norm_squared();
                    residuals = r;
                }
            }
            break;
        }

        // Raise the damping until a step lowers the RSS inside the domain.
        let mut accepted = None;
        while lambda < 1e16 {
            let mut damped = normal.clone();
            for j in 0..k {
                damped[(j, j)] += lambda;
            }
            if let Some(step) = damped.cholesky().map(|c| c.solve(&gradient)) {
                let trial: Vec<f64> = (0..k).map(|j| params[j] + step[j] / scale[j]).collect();
                if let Some(r) = evaluate(&trial)
                    && r.norm_squared() < rss
                {
                    accepted = Some((trial, r));
                    break;
                }
            }
            lambda *= 10.0;
        }
        let Some((trial, r)) = accepted else {
            // No step helps: a minimum to working precision, if the gradient vanishes there
            // or the fit is already exact to rounding.
            let cosine = gradient.amax() / rss.sqrt();
            if cosine <= options.g_tolerance || rss <= f64::EPSILON * yv.norm_squared() {
                break;
            }
            return Err(FitError::NoConvergence {
                iterations,
                rss,
                params,
            });
        };
        let small_step = trial
            .iter()
            .zip(&params)
            .all(|(t, b)| (t - b).abs() <= options.x_tolerance * b.abs().max(options.x_tolerance));
        params = trial;
        rss = r.norm_squared();
        residuals = r;
        lambda = (lambda / 10.0).max(1e-15);
        converged = small_step || rss <= floor;
    }

    let jac = jacobian_at(&params, &residuals)?;
    let solution = solve_least_squares(&jac, &residuals)?;
    Ok(assemble(
        params,
        &solution.inv_normal,
        rss,
        n,
        names.to_vec(),
    ))
}

fn finite_difference_jacobian(
    b: &[f64],
    r: &DVector<f64>,
    evaluate: &dyn Fn(&[f64]) -> Option<DVector<f64>>,
) -> Result<DMatrix<f64>, FitError> {
    let mut jac = DMatrix::zeros(r.len(), b.len());
    let mut probe = b.to_vec();
    for j in 0..b.len() {
        let step = f64::EPSILON.cbrt() * b[j].abs().max(1e-8);
        probe[j] = b[j] + step;
        let forward = evaluate(&probe);
        probe[j] = b[j] - step;
        let backward = evaluate(&probe);
        probe[j] = b[j];
        // The residuals are y − f, so ∂f/∂β = −∂r/∂β.
        let column = match (forward, backward) {
            (Some(f), Some(bk)) => (bk - f) / (2.0 * step),
            (Some(f), None) => (r - f) / step,
            (None, Some(bk)) => (bk - r) / step,
            (None, None) => {
                return Err(FitError::InfeasibleStart { start: b.to_vec() });
            }
        };
        jac.set_column(j, &column);
    }
    Ok(jac)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::super::power_law;
    use super::super::testing::{assert_close, grid, noisy};
    use super::*;

    #[test]
    fn finite_difference_jacobian_agrees_with_analytic() {
        let x = grid(0.5, 4.0, 20);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let y = noisy(&x, |v| 2.0 * v.powf(-0.6), 0.01, &mut rng);
        let analytic = power_law(&x, &y).unwrap();
        let model = |b: &[f64]| Some(x.iter().map(|v| b[0] * v.powf(b[1])).collect());
        let numeric = levenberg_marquardt(
            &y,
            &[1.0, 0.0],
            &["a", "b"],
            &model,
            Jacobian::FiniteDifference,
            &LmOptions::default(),
        )
        .unwrap();
        assert_close(&numeric.params, &analytic.params, 1e-9);
        assert_close(&numeric.std_errors, &analytic.std_errors, 1e-6);
    }

    #[test]
    fn exhausted_iterations_are_reported_as_no_convergence() {
        let x = grid(0.5, 4.0, 20);
        let y: Vec<f64> = x.iter().map(|v| 3.0 * (-1.7 * v).exp()).collect();
        let model = |b: &[f64]| Some(x.iter().map(|v| b[0] * (b[1] * v).exp()).collect());
        let options = LmOptions {
            max_iterations: 2,
            ..LmOptions::default()
        };
        let outcome = levenberg_marquardt(
            &y,
            &[1.0, 1.0],
            &["a", "k"],
            &model,
            Jacobian::FiniteDifference,
            &options,
        );
        assert!(matches!(
            outcome,
            Err(FitError::NoConvergence { iterations: 2, .. })
        ));
        let converged = levenberg_marquardt(
            &y,
            &[1.0, 1.0],
            &["a", "k"],
            &model,
            Jacobian::FiniteDifference,
            &LmOptions::default(),
        )
        .unwrap();
        assert_close(&converged.params, &[3.0, -1.7], 1e-10);
    }

    #[test]
    fn an_infeasible_start_is_reported() {
        let model = |b: &[f64]| (b[0] > 0.0).then(|| vec![b[0]; 3]);
        assert!(matches!(
            levenberg_marquardt(
                &[1.0, 1.0, 1.0],
                &[-1.0],
                &["a"],
                &model,
                Jacobian::FiniteDifference,
                &LmOptions::default()
            ),
            Err(FitError::InfeasibleStart { .. })
        ));
    }
}
