//! Least-squares fits of the material laws of Sec. IV, with standard errors.
//!
//! - [`linear`] and [`polynomial`]: the Taylor expansions of Eq. (23) (E(d), α(d) linear, ν(d)
//!   quadratic) and the yield and flow directions of Eq. (31) (φ, ψ linear in q/p).
//! - [`power_law`]: the failure surface, Eq. (13).
//! - [`plastic_modulus`]: the plastic modulus, Eq. (32), and [`plastic_limit`], Eq. (33).
//! - [`scatter`]: the sample-to-sample spread of a quantity measured on several packings.
//!
//! Every fit is unweighted least squares on `y` itself (never on its logarithm: the log-log
//! line only starts the iteration), and reports the covariance s² (JᵀJ)⁻¹ with s² = RSS/dof,
//! J the design matrix or the model Jacobian at the optimum.

use nalgebra::{DMatrix, DVector};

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

/// The plastic limit surface, Eq. (33): q_p = q0 (p/p0)^ϑ, where the plastic modulus of
/// Eq. (32) vanishes.
pub fn plastic_limit(q0: f64, vartheta: f64, p: f64, p0: f64) -> f64 {
    q0 * (p / p0).powf(vartheta)
}

/// χ = 1 − (q/q0)(p0/p)^ϑ, the variable of Fig. 15 (written there with p/p0 inverted; the
/// form of Eq. (32) is the one consistent with Eq. (33)).
pub fn plastic_chi(q: f64, p: f64, q0: f64, vartheta: f64, p0: f64) -> f64 {
    1.0 - q / plastic_limit(q0, vartheta, p, p0)
}

/// The plastic modulus of Eq. (32), h = h0 χ^η, for `params` = [h0, q0, eta, vartheta].
pub fn plastic_modulus_model(params: &[f64], q: f64, p: f64, p0: f64) -> f64 {
    let [h0, q0, eta, vartheta] = params else {
        panic!("plastic_modulus_model takes [h0, q0, eta, vartheta]");
    };
    h0 * plastic_chi(q, p, *q0, *vartheta, p0).powf(*eta)
}

/// Fits Eq. (32), h = h0 [1 − (q/q0)(p0/p)^ϑ]^η, to plastic moduli h measured at stresses
/// (p, q); parameters [h0, q0, eta, vartheta].
///
/// The start is the best, in RSS on h, of log-linear fits ln h = ln h0 + η ln χ over a grid in
/// ϑ ∈ [−1, 3] and in q0 just above the smallest value that keeps every χ > 0; Levenberg–
/// Marquardt then refines all four parameters, rejecting any step that would make some χ ≤ 0.
/// Needs p > 0, h > 0 and p0 > 0, and stresses that vary in both p and q (otherwise ϑ or q0 is
/// undetermined: [`FitError::SingularDesign`]).
pub fn plastic_modulus(p: &[f64], q: &[f64], h: &[f64], p0: f64) -> Result<Fit, FitError> {
    check_len("p", h.len(), p.len())?;
    check_len("q", h.len(), q.len())?;
    check_finite("p", p)?;
    check_finite("q", q)?;
    check_finite("h", h)?;
    check_finite("p0", &[p0])?;
    check_enough(h.len(), 4)?;
    check_positive("p", p)?;
    check_positive("h", h)?;
    check_positive("p0", &[p0])?;

    let start = plastic_modulus_start(p, q, h, p0)?;
    let model = |b: &[f64]| plastic_predictions(b, p, q, p0);
    let jacobian = |b: &[f64]| plastic_jacobian(b, p, q, p0);
    levenberg_marquardt(
        h,
        &start,
        &["h0", "q0", "eta", "vartheta"],
        &model,
        Jacobian::Analytic(&jacobian),
        &LmOptions::default(),
    )
}

/// Eq. (32) at every stress (p, q), or `None` if some χ ≤ 0 (past the plastic limit).
fn plastic_predictions(b: &[f64], p: &[f64], q: &[f64], p0: f64) -> Option<Vec<f64>> {
    if b[1] == 0.0 {
        return None;
    }
    p.iter()
        .zip(q)
        .map(|(&pi, &qi)| {
            let chi = plastic_chi(qi, pi, b[1], b[3], p0);
            (chi > 0.0 && chi.is_finite()).then(|| b[0] * chi.powf(b[2]))
        })
        .collect()
}

/// ∂h/∂[h0, q0, η, ϑ] of Eq. (32), with s = (q/q0)(p0/p)^ϑ and χ = 1 − s.
fn plastic_jacobian(b: &[f64], p: &[f64], q: &[f64], p0: f64) -> DMatrix<f64> {
    let (h0, q0, eta, vartheta) = (b[0], b[1], b[2], b[3]);
    let mut jac = DMatrix::zeros(p.len(), 4);
    for i in 0..p.len() {
        let s = q[i] / plastic_limit(q0, vartheta, p[i], p0);
        let chi = 1.0 - s;
        let chi_eta = chi.powf(eta);
        // ∂h/∂χ; then ∂χ/∂q0 = s/q0 and ∂χ/∂ϑ = −s ln(p0/p).
        let d_chi = h0 * eta * chi_eta / chi;
        jac[(i, 0)] = chi_eta;
        jac[(i, 1)] = d_chi * s / q0;
        jac[(i, 2)] = h0 * chi_eta * chi.ln();
        jac[(i, 3)] = -d_chi * s * (p0 / p[i]).ln();
    }
    jac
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

/// Grid start for [`plastic_modulus`]: see there.
fn plastic_modulus_start(p: &[f64], q: &[f64], h: &[f64], p0: f64) -> Result<[f64; 4], FitError> {
    const VARTHETA: (f64, f64, usize) = (-1.0, 3.0, 81);
    const GAP_DECADES: (f64, f64, usize) = (-4.0, 2.0, 49);
    let log_h: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let mut best: Option<(f64, [f64; 4])> = None;
    for iv in 0..VARTHETA.2 {
        let vartheta = VARTHETA.0 + (VARTHETA.1 - VARTHETA.0) * iv as f64 / (VARTHETA.2 - 1) as f64;
        // s_i q0 = q_i (p0/p_i)^ϑ: χ_i > 0 for all i iff q0 > max_i s_i q0 (when that is > 0).
        let scaled: Vec<f64> = (0..h.len())
            .map(|i| q[i] * (p0 / p[i]).powf(vartheta))
            .collect();
        let largest = scaled.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v));
        let magnitude = scaled.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        if magnitude == 0.0 || !magnitude.is_finite() {
            continue;
        }
        for ig in 0..GAP_DECADES.2 {
            let decade = GAP_DECADES.0
                + (GAP_DECADES.1 - GAP_DECADES.0) * ig as f64 / (GAP_DECADES.2 - 1) as f64;
            let q0 = if largest > 0.0 {
                largest * (1.0 + 10f64.powf(decade))
            } else {
                magnitude * 10f64.powf(decade)
            };
            let log_chi: Vec<f64> = scaled.iter().map(|s| (1.0 - s / q0).ln()).collect();
            let Some((log_h0, eta)) = line_through(&log_chi, &log_h) else {
                continue;
            };
            let h0 = log_h0.exp();
            let rss: f64 = log_chi
                .iter()
                .zip(h)
                .map(|(lc, hi)| (hi - h0 * (eta * lc).exp()).powi(2))
                .sum();
            if rss.is_finite() && best.as_ref().is_none_or(|(b, _)| rss < *b) {
                best = Some((rss, [h0, q0, eta, vartheta]));
            }
        }
    }
    // Only with q = 0 everywhere does no grid point qualify: then χ = 1 and only h0 is determined.
    best.map(|(_, start)| start)
        .ok_or(FitError::SingularDesign { params: 4, rank: 1 })
}

/// Intercept and slope of the ordinary least-squares line y = a + b x; `None` if all x are
/// equal. Closed form, for the thousands of trial lines of the [`plastic_modulus`] start.
fn line_through(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len() as f64;
    let (mean_x, mean_y) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (sxx, sxy) = x.iter().zip(y).fold((0.0, 0.0), |(sxx, sxy), (xi, yi)| {
        let dx = xi - mean_x;
        (sxx + dx * dx, sxy + dx * (yi - mean_y))
    });
    let slope = sxy / sxx;
    (sxx > 0.0 && slope.is_finite()).then_some((mean_y - slope * mean_x, slope))
}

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

struct LeastSquares {
    params: DVector<f64>,
    /// (AᵀA)⁻¹.
    inv_normal: DMatrix<f64>,
}

/// min ‖A β − y‖ by SVD of A with unit-norm columns: the column scaling removes the
/// ill-conditioning that only comes from the units of the parameters.
fn solve_least_squares(a: &DMatrix<f64>, y: &DVector<f64>) -> Result<LeastSquares, FitError> {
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
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A standard normal deviate (Box–Muller), so the tests need no distribution crate.
    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn assert_close(found: &[f64], expected: &[f64], relative: f64) {
        for (f, e) in found.iter().zip(expected) {
            assert!(
                (f - e).abs() <= relative * e.abs().max(1.0),
                "found {found:?}, expected {expected:?}"
            );
        }
    }

    /// Reported standard errors against the spread of `trials` refits on fresh noise.
    fn monte_carlo(trials: usize, seed: u64, fit: impl Fn(&mut ChaCha8Rng) -> Fit) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let fits: Vec<Fit> = (0..trials).map(|_| fit(&mut rng)).collect();
        for j in 0..fits[0].params.len() {
            let estimates: Vec<f64> = fits.iter().map(|f| f.params[j]).collect();
            let spread = scatter(&estimates).std;
            let reported =
                (fits.iter().map(|f| f.std_errors[j].powi(2)).sum::<f64>() / trials as f64).sqrt();
            assert!(
                (reported / spread - 1.0).abs() < 0.15,
                "{}: reported std error {reported:e}, Monte Carlo spread {spread:e}",
                fits[0].names[j]
            );
        }
    }

    fn grid(from: f64, to: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
            .collect()
    }

    /// Stress states (p, q) below the plastic limit of Eq. (33), and their h from Eq. (32).
    fn plastic_data(truth: &[f64; 4], p0: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (mut p, mut q, mut h) = (vec![], vec![], vec![]);
        for &pi in &[0.25, 0.5, 1.0, 2.0, 4.0] {
            for &fraction in &[0.0, 0.15, 0.3, 0.45, 0.6, 0.7, 0.8, 0.9] {
                let qi = fraction * plastic_limit(truth[1], truth[3], pi, p0);
                p.push(pi);
                q.push(qi);
                h.push(plastic_modulus_model(truth, qi, pi, p0));
            }
        }
        (p, q, h)
    }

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
    fn finite_difference_jacobian_agrees_with_analytic() {
        let x = grid(0.5, 4.0, 20);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let y: Vec<f64> = x
            .iter()
            .map(|v| 2.0 * v.powf(-0.6) + 0.01 * normal(&mut rng))
            .collect();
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
    fn analytic_jacobians_match_central_differences() {
        let truth = [250.0, 0.8, 1.6, 0.7];
        let (p, q, _) = plastic_data(&truth, 1.3);
        let check = |analytic: DMatrix<f64>, f: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64]| {
            for j in 0..b.len() {
                let step = 1e-6 * b[j].abs();
                let (mut up, mut down) = (b.to_vec(), b.to_vec());
                up[j] += step;
                down[j] -= step;
                let (fu, fd) = (f(&up), f(&down));
                for i in 0..fu.len() {
                    let numeric = (fu[i] - fd[i]) / (2.0 * step);
                    let scale = analytic.column(j).amax();
                    assert!(
                        (analytic[(i, j)] - numeric).abs() <= 1e-6 * scale,
                        "column {j}, point {i}: {} vs {numeric}",
                        analytic[(i, j)]
                    );
                }
            }
        };
        let plastic = |b: &[f64]| plastic_predictions(b, &p, &q, 1.3).unwrap();
        check(plastic_jacobian(&truth, &p, &q, 1.3), &plastic, &truth);
        let x = grid(0.2, 3.0, 9);
        let power = |b: &[f64]| x.iter().map(|v| b[0] * v.powf(b[1])).collect();
        check(power_law_jacobian(&[0.45, 0.83], &x), &power, &[0.45, 0.83]);
    }

    #[test]
    fn plastic_modulus_recovers_exact_parameters() {
        let truth = [250.0, 0.8, 1.6, 0.7];
        let (p, q, h) = plastic_data(&truth, 1.0);
        let fit = plastic_modulus(&p, &q, &h, 1.0).unwrap();
        assert_close(&fit.params, &truth, 1e-10);
        assert_eq!(fit.names, ["h0", "q0", "eta", "vartheta"]);
    }

    #[test]
    fn plastic_modulus_vanishes_on_the_plastic_limit() {
        let params = [250.0, 0.8, 1.6, 0.7];
        for p in [0.3, 1.0, 2.5] {
            let qp = plastic_limit(params[1], params[3], p, 1.0);
            assert!(plastic_modulus_model(&params, qp, p, 1.0).abs() < 1e-9);
            assert!(plastic_modulus_model(&params, 0.9 * qp, p, 1.0) > 0.0);
        }
        assert_eq!(plastic_limit(0.8, 0.7, 1.0, 1.0), 0.8);
    }

    #[test]
    fn plastic_modulus_keeps_every_chi_positive_near_the_limit() {
        // Points up to 99 % of the limit, with noise: a careless step would cross χ = 0.
        let truth = [250.0, 0.8, 1.6, 0.7];
        let (p, mut q, _) = plastic_data(&truth, 1.0);
        for (i, qi) in q.iter_mut().enumerate() {
            if i % 8 == 7 {
                *qi *= 0.99 / 0.9;
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let h: Vec<f64> = p
            .iter()
            .zip(&q)
            .map(|(pi, qi)| {
                plastic_modulus_model(&truth, *qi, *pi, 1.0) * (1.0 + 0.05 * normal(&mut rng))
            })
            .map(|v: f64| v.abs())
            .collect();
        let fit = plastic_modulus(&p, &q, &h, 1.0).unwrap();
        for (pi, qi) in p.iter().zip(&q) {
            assert!(plastic_chi(*qi, *pi, fit.params[1], fit.params[3], 1.0) > 0.0);
        }
    }

    #[test]
    fn polynomial_errors_match_monte_carlo_spread() {
        let d = grid(0.0, 0.1, 25);
        monte_carlo(500, 1, |rng| {
            let y: Vec<f64> = d
                .iter()
                .map(|v| 0.1 + 2.0 * v - 6.0 * v * v + 0.003 * normal(rng))
                .collect();
            polynomial(&d, &y, 2).unwrap()
        });
    }

    #[test]
    fn power_law_errors_match_monte_carlo_spread() {
        let p = grid(0.1, 3.0, 20);
        monte_carlo(500, 2, |rng| {
            let y: Vec<f64> = p
                .iter()
                .map(|v| 0.45 * v.powf(0.83) + 0.01 * normal(rng))
                .collect();
            power_law(&p, &y).unwrap()
        });
    }

    #[test]
    fn plastic_modulus_errors_match_monte_carlo_spread() {
        let truth = [250.0, 0.8, 1.6, 0.7];
        let (p, q, h) = plastic_data(&truth, 1.0);
        monte_carlo(500, 4, |rng| {
            let noisy: Vec<f64> = h.iter().map(|v| v + 0.5 * normal(rng)).collect();
            plastic_modulus(&p, &q, &noisy, 1.0).unwrap()
        });
    }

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
