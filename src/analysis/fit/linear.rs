//! Linear least squares: a general design ([`linear`]) and polynomials ([`polynomial`]), the
//! Taylor expansions of Eq. (23) and the yield and flow directions of Eq. (31). The solver
//! ([`solve_least_squares`]) also gives the covariance of the nonlinear fits at their optimum.

use nalgebra::{DMatrix, DVector};

use super::{Fit, FitError, assemble, check_enough, check_finite, check_len};

/// General linear least squares, y ≈ Σ_j design[i][j] β_j, one design row per point.
///
/// Solved by SVD after scaling every column to unit norm, so the fit stays accurate for columns
/// of very different size (a polynomial in a damage parameter d ≈ 0.05, say).
pub fn linear(design: &[Vec<f64>], y: &[f64], names: &[&'static str]) -> Result<Fit, FitError> {
    let params = names.len();
    check_len("design", y.len(), design.len())?;
    for row in design {
        check_len("design row", params, row.len())?;
    }
    check_enough(y.len(), params)?;
    for (i, row) in design.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(FitError::NonFinite {
                    what: "design",
                    index: i * params + j,
                    value: v,
                });
            }
        }
    }
    check_finite("y", y)?;

    let a = DMatrix::from_fn(y.len(), params, |i, j| design[i][j]);
    let yv = DVector::from_column_slice(y);
    let solution = solve_least_squares(&a, &yv)?;
    let residuals = &yv - &a * &solution.params;
    Ok(assemble(
        solution.params.as_slice().to_vec(),
        &solution.inv_normal,
        residuals.norm_squared(),
        y.len(),
        names.to_vec(),
    ))
}

/// Polynomial least squares y = c0 + c1 x + … + c_degree x^degree; parameters "c0", "c1", ….
///
/// # Panics
/// For `degree` above 9 (a programming error: such fits are meaningless here).
pub fn polynomial(x: &[f64], y: &[f64], degree: usize) -> Result<Fit, FitError> {
    const NAMES: [&str; 10] = ["c0", "c1", "c2", "c3", "c4", "c5", "c6", "c7", "c8", "c9"];
    assert!(
        degree < NAMES.len(),
        "polynomial fits of degree above {} are not supported",
        NAMES.len() - 1
    );
    check_len("x", y.len(), x.len())?;
    check_finite("x", x)?;
    let design: Vec<Vec<f64>> = x
        .iter()
        .map(|&xi| {
            std::iter::successors(Some(1.0), |p| Some(p * xi))
                .take(degree + 1)
                .collect()
        })
        .collect();
    linear(&design, y, &NAMES[..=degree])
}

pub(super) struct LeastSquares {
    pub(super) params: DVector<f64>,
    /// (AᵀA)⁻¹.
    pub(super) inv_normal: DMatrix<f64>,
}

/// min ‖A β − y‖ by SVD of A with unit-norm columns: the column scaling removes the
/// ill-conditioning that only comes from the units of the parameters.
pub(super) fn solve_least_squares(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
) -> Result<LeastSquares, FitError> {
    let (n, k) = a.shape();
    let scale: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
    let nonzero = scale.iter().filter(|s| **s > 0.0).count();
    if nonzero < k {
        return Err(FitError::SingularDesign {
            params: k,
            rank: nonzero,
        });
    }
    let scaled = DMatrix::from_fn(n, k, |i, j| a[(i, j)] / scale[j]);
    let svd = scaled.svd(true, true);
    let sigma = &svd.singular_values;
    let tolerance = sigma.max() * f64::EPSILON * n.max(k) as f64;
    let rank = sigma.iter().filter(|s| **s > tolerance).count();
    if rank < k {
        return Err(FitError::SingularDesign { params: k, rank });
    }
    let u = svd.u.as_ref().expect("SVD computed with U");
    let v_t = svd.v_t.as_ref().expect("SVD computed with Vᵀ");
    let uty = u.tr_mul(y);
    let mut params = DVector::zeros(k);
    let mut inv_normal = DMatrix::zeros(k, k);
    for (m, s) in sigma.iter().enumerate() {
        let v = v_t.row(m).transpose();
        params += &v * (uty[m] / s);
        inv_normal += &v * v.transpose() / (s * s);
    }
    for j in 0..k {
        params[j] /= scale[j];
        for l in 0..k {
            inv_normal[(j, l)] /= scale[j] * scale[l];
        }
    }
    Ok(LeastSquares { params, inv_normal })
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_close, grid, monte_carlo, noisy};
    use super::*;

    #[test]
    fn linear_recovers_exact_coefficients() {
        let x = grid(-2.0, 3.0, 12);
        let design: Vec<Vec<f64>> = x.iter().map(|&v| vec![1.0, v, v.sin()]).collect();
        let truth = [0.7, -1.3, 2.5];
        let y: Vec<f64> = design
            .iter()
            .map(|r| r.iter().zip(&truth).map(|(a, b)| a * b).sum())
            .collect();
        let fit = linear(&design, &y, &["one", "x", "sin"]).unwrap();
        assert_close(&fit.params, &truth, 1e-12);
        assert_eq!(fit.dof, 9);
        assert_eq!(fit.names, ["one", "x", "sin"]);
        assert!(fit.rms_residual < 1e-14);
        assert!(fit.std_errors.iter().all(|s| *s < 1e-12));
    }

    #[test]
    fn polynomial_recovers_quadratic_in_small_damage() {
        // ν(d) of Eq. (23) on the small damage values of Fig. 11.
        let d = grid(0.0, 0.08, 9);
        let truth = [0.12, 1.9, -7.5];
        let nu: Vec<f64> = d
            .iter()
            .map(|v| truth[0] + truth[1] * v + truth[2] * v * v)
            .collect();
        let fit = polynomial(&d, &nu, 2).unwrap();
        assert_close(&fit.params, &truth, 1e-10);
        assert_eq!(fit.names, ["c0", "c1", "c2"]);
    }

    #[test]
    fn polynomial_on_exactly_as_many_points_as_parameters_has_nan_errors() {
        let fit = polynomial(&[1.0, 3.0], &[2.0, 8.0], 1).unwrap();
        assert_close(&fit.params, &[-1.0, 3.0], 1e-12);
        assert_eq!(fit.dof, 0);
        assert!(fit.std_errors.iter().all(|s| s.is_nan()));
    }

    #[test]
    fn polynomial_errors_match_monte_carlo_spread() {
        let d = grid(0.0, 0.1, 25);
        monte_carlo(500, 1, |rng| {
            let y = noisy(&d, |v| 0.1 + 2.0 * v - 6.0 * v * v, 0.003, rng);
            polynomial(&d, &y, 2).unwrap()
        });
    }
}
