//! Least-squares fits of the material laws of Sec. IV, with standard errors.
//!
//! - [`linear`] and [`polynomial`]: the Taylor expansions of Eq. (23) (E(d), α(d) linear, ν(d)
//!   quadratic) and the yield and flow directions of Eq. (31) (φ, ψ linear in q/p).
//! - [`power_law`]: the failure surface, Eq. (13).
//! - [`plastic_modulus`]: the plastic modulus, Eq. (32), and [`plastic_limit`], Eq. (33).
//! - [`scatter`]: the sample-to-sample spread of a quantity measured on several packings.
//! - [`levenberg_marquardt`]: the nonlinear least squares behind the power law and the plastic
//!   modulus.
//!
//! Every fit is unweighted least squares on `y` itself (never on its logarithm: the log-log
//! line only starts the iteration), and reports the covariance s² (JᵀJ)⁻¹ with s² = RSS/dof,
//! J the design matrix or the model Jacobian at the optimum.

use nalgebra::DMatrix;

mod linear;
mod lm;
mod plastic;
mod power_law;
#[cfg(test)]
mod testing;

pub use linear::{linear, polynomial};
pub use lm::{Jacobian, LmOptions, levenberg_marquardt};
pub use plastic::{plastic_chi, plastic_limit, plastic_modulus, plastic_modulus_model};
pub use power_law::power_law;

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("too few points: {points} for {params} parameters (need at least {params})")]
    TooFewPoints { points: usize, params: usize },
    #[error("length mismatch: {what} has {found} entries, expected {expected}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("non-finite data: {what}[{index}] = {value}")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("data outside the model's domain: {what}[{index}] = {value}, need {requirement}")]
    OutOfDomain {
        what: &'static str,
        index: usize,
        value: f64,
        requirement: &'static str,
    },
    #[error(
        "singular design: the {params} parameters are not all determined by the data \
         (numerical rank {rank})"
    )]
    SingularDesign { params: usize, rank: usize },
    #[error("the starting parameters {start:?} are outside the model's domain")]
    InfeasibleStart { start: Vec<f64> },
    #[error(
        "no convergence after {iterations} iterations (residual sum of squares {rss:e}, \
         parameters {params:?})"
    )]
    NoConvergence {
        iterations: usize,
        rss: f64,
        params: Vec<f64>,
    },
}

/// A least-squares estimate.
#[derive(Debug, Clone)]
pub struct Fit {
    /// Best-fit parameters, in the order of `names`.
    pub params: Vec<f64>,
    /// √diag(covariance). NaN when `dof == 0`: an exact interpolation carries no estimate of
    /// the noise.
    pub std_errors: Vec<f64>,
    /// s² (JᵀJ)⁻¹ with s² = RSS / dof (all NaN when `dof == 0`).
    pub covariance: DMatrix<f64>,
    /// √(RSS / n): the root mean square of the residuals y − f(x).
    pub rms_residual: f64,
    /// Degrees of freedom, points − parameters.
    pub dof: usize,
    pub names: Vec<&'static str>,
}

impl Fit {
    /// The value and standard error of the parameter called `name`.
    pub fn get(&self, name: &str) -> Option<(f64, f64)> {
        let i = self.names.iter().position(|n| *n == name)?;
        Some((self.params[i], self.std_errors[i]))
    }

    /// The same fit with its parameters renamed, e.g. `["mu_star", "beta"]` for Eq. (13).
    ///
    /// # Panics
    /// If `names` does not have one entry per parameter (a programming error).
    pub fn renamed(mut self, names: &[&'static str]) -> Self {
        assert_eq!(
            names.len(),
            self.params.len(),
            "Fit::renamed needs one name per parameter"
        );
        self.names = names.to_vec();
        self
    }

    /// Correlation coefficient between parameters `i` and `j`.
    pub fn correlation(&self, i: usize, j: usize) -> f64 {
        self.covariance[(i, j)] / (self.std_errors[i] * self.std_errors[j])
    }
}

/// Sample-to-sample scatter of one quantity (e.g. over the five packings of Sec. IV).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scatter {
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator); NaN for n < 2.
    pub std: f64,
    /// Standard error of the mean, std / √n.
    pub sem: f64,
    pub n: usize,
}

/// Mean, standard deviation and standard error of `values`, which must be NaN-free (a NaN
/// propagates into every field). An empty slice gives NaN everywhere.
pub fn scatter(values: &[f64]) -> Scatter {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    // Two passes: the corrected sum keeps the variance accurate when |mean| ≫ std.
    let (sum_sq, sum) = values.iter().fold((0.0, 0.0), |(sq, s), &v| {
        let d = v - mean;
        (sq + d * d, s + d)
    });
    let std = if n < 2 {
        f64::NAN
    } else {
        ((sum_sq - sum * sum / n as f64) / (n - 1) as f64)
            .max(0.0)
            .sqrt()
    };
    Scatter {
        mean,
        std,
        sem: std / (n as f64).sqrt(),
        n,
    }
}

fn assemble(
    params: Vec<f64>,
    inv_normal: &DMatrix<f64>,
    rss: f64,
    n: usize,
    names: Vec<&'static str>,
) -> Fit {
    let dof = n - params.len();
    let s2 = if dof == 0 { f64::NAN } else { rss / dof as f64 };
    let covariance = inv_normal * s2;
    let std_errors = covariance.diagonal().iter().map(|v| v.sqrt()).collect();
    Fit {
        params,
        std_errors,
        covariance,
        rms_residual: (rss / n as f64).sqrt(),
        dof,
        names,
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), FitError> {
    if expected == found {
        Ok(())
    } else {
        Err(FitError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

fn check_enough(points: usize, params: usize) -> Result<(), FitError> {
    if points < params || points == 0 {
        Err(FitError::TooFewPoints { points, params })
    } else {
        Ok(())
    }
}

fn check_finite(what: &'static str, values: &[f64]) -> Result<(), FitError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(FitError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

fn check_positive(what: &'static str, values: &[f64]) -> Result<(), FitError> {
    match values.iter().position(|v| *v <= 0.0) {
        Some(index) => Err(FitError::OutOfDomain {
            what,
            index,
            value: values[index],
            requirement: "a positive value",
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn too_few_points_is_reported() {
        assert_eq!(
            polynomial(&[1.0, 2.0], &[1.0, 2.0], 2).unwrap_err(),
            FitError::TooFewPoints {
                points: 2,
                params: 3
            }
        );
        assert!(matches!(
            plastic_modulus(&[1.0; 3], &[0.1, 0.2, 0.3], &[1.0; 3], 1.0),
            Err(FitError::TooFewPoints {
                points: 3,
                params: 4
            })
        ));
    }

    #[test]
    fn singular_designs_are_reported() {
        // All x equal: the slope is undetermined.
        assert!(matches!(
            polynomial(&[2.0; 5], &[1.0, 2.0, 3.0, 4.0, 5.0], 1),
            Err(FitError::SingularDesign { params: 2, rank: 1 })
        ));
        let design: Vec<Vec<f64>> = (0..6).map(|i| vec![i as f64, 2.0 * i as f64]).collect();
        assert!(matches!(
            linear(&design, &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], &["a", "b"]),
            Err(FitError::SingularDesign { .. })
        ));
        // Every stress on the hydrostatic axis: q0 and ϑ are undetermined.
        assert!(matches!(
            plastic_modulus(&[0.5, 1.0, 1.5, 2.0, 2.5], &[0.0; 5], &[3.0; 5], 1.0),
            Err(FitError::SingularDesign { .. })
        ));
    }

    #[test]
    fn non_finite_and_mismatched_data_are_reported() {
        assert!(matches!(
            polynomial(&[1.0, 2.0, 3.0], &[1.0, f64::NAN, 3.0], 1),
            Err(FitError::NonFinite { what: "y", index: 1, value }) if value.is_nan()
        ));
        assert!(matches!(
            power_law(&[1.0, f64::INFINITY, 3.0], &[1.0, 2.0, 3.0]),
            Err(FitError::NonFinite {
                what: "x",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            polynomial(&[1.0, 2.0], &[1.0, 2.0, 3.0], 1),
            Err(FitError::LengthMismatch { what: "x", .. })
        ));
    }

    #[test]
    fn data_outside_the_domain_is_reported() {
        assert!(matches!(
            power_law(&[1.0, 0.0, 3.0], &[1.0, 2.0, 3.0]),
            Err(FitError::OutOfDomain {
                what: "x",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            plastic_modulus(
                &[1.0; 5],
                &[0.1, 0.2, 0.3, 0.4, 0.5],
                &[1.0, 1.0, -1.0, 1.0, 1.0],
                1.0
            ),
            Err(FitError::OutOfDomain {
                what: "h",
                index: 2,
                ..
            })
        ));
    }

    #[test]
    fn scatter_uses_the_sample_standard_deviation() {
        let s = scatter(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.n, 8);
        assert!((s.mean - 5.0).abs() < 1e-15);
        assert!((s.std - (32.0_f64 / 7.0).sqrt()).abs() < 1e-14);
        assert!((s.sem - s.std / 8f64.sqrt()).abs() < 1e-15);
        let offset = scatter(&[1e9 + 1.0, 1e9 + 2.0, 1e9 + 3.0]);
        assert!((offset.std - 1.0).abs() < 1e-9);
        assert!(scatter(&[1.0]).std.is_nan());
        assert!(scatter(&[]).mean.is_nan());
    }
}
