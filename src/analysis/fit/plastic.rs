//! The plastic modulus h = h0 χ^η of Eq. (32), with χ = 1 − (q/q0)(p0/p)^ϑ, and the plastic
//! limit q_p = q0 (p/p0)^ϑ of Eq. (33) where it vanishes.

use nalgebra::DMatrix;

use super::lm::{Jacobian, LmOptions, levenberg_marquardt};
use super::{Fit, FitError, check_enough, check_finite, check_len, check_positive};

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

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::super::testing::{assert_close, assert_jacobian, monte_carlo, normal, plastic_data};
    use super::*;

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
    fn plastic_modulus_errors_match_monte_carlo_spread() {
        let truth = [250.0, 0.8, 1.6, 0.7];
        let (p, q, h) = plastic_data(&truth, 1.0);
        monte_carlo(500, 4, |rng| {
            let noisy: Vec<f64> = h.iter().map(|v| v + 0.5 * normal(rng)).collect();
            plastic_modulus(&p, &q, &noisy, 1.0).unwrap()
        });
    }

    #[test]
    fn analytic_jacobian_matches_central_differences() {
        let truth = [250.0, 0.8, 1.6, 0.7];
        let (p, q, _) = plastic_data(&truth, 1.3);
        let plastic = |b: &[f64]| plastic_predictions(b, &p, &q, 1.3).unwrap();
        assert_jacobian(plastic_jacobian(&truth, &p, &q, 1.3), &plastic, &truth);
    }
}
