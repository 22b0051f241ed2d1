//! What the fits' unit tests share: noise, grids, the data of Eq. (32), and the checks of a
//! fit against the truth, of its standard errors against refits, and of a Jacobian against
//! central differences.

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::plastic::{plastic_limit, plastic_modulus_model};
use super::{Fit, scatter};

/// A standard normal deviate (Box–Muller), so the tests need no distribution crate.
pub(super) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// `model` at every x, plus Gaussian noise of standard deviation `sigma`.
pub(super) fn noisy(
    x: &[f64],
    model: impl Fn(f64) -> f64,
    sigma: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    x.iter().map(|&v| model(v) + sigma * normal(rng)).collect()
}

pub(super) fn assert_close(found: &[f64], expected: &[f64], relative: f64) {
    for (f, e) in found.iter().zip(expected) {
        assert!(
            (f - e).abs() <= relative * e.abs().max(1.0),
            "found {found:?}, expected {expected:?}"
        );
    }
}

/// Reported standard errors against the spread of `trials` refits on fresh noise.
pub(super) fn monte_carlo(trials: usize, seed: u64, fit: impl Fn(&mut ChaCha8Rng) -> Fit) {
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

pub(super) fn grid(from: f64, to: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Stress states (p, q) below the plastic limit of Eq. (33), and their h from Eq. (32).
pub(super) fn plastic_data(truth: &[f64; 4], p0: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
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

/// Every entry of the `analytic` Jacobian of `f` at `b` against central differences.
pub(super) fn assert_jacobian(analytic: DMatrix<f64>, f: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64]) {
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
}
