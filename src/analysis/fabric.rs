//! The contact network of one recorded state (Sec. IV B): coordination number N, the
//! distribution of contact normals N(φ) with the fit of Eq. (14) and a free fit
//! a + b cos 2(φ − φ0), the fabric tensor, and the damage d of Eq. (16).
//!
//! φ is measured from the loading (vertical, axis-1) direction: φ = atan2(n_x, n_y). Each
//! contact contributes its normal n̂ to one particle and −n̂ to the other, so N(φ)Δφ counts the
//! contacts per particle oriented in [φ, φ + Δφ) and ∫N(φ)dφ = N over [0, 2π).

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::Matrix2;
use serde::Serialize;

use crate::math::{Real, Vector};
use crate::record::proto;

use super::fit;

/// N0 of the tiling: the mean number of neighbours sharing an edge, from the recorded polygons in
/// their initial poses (the paper's N0 = 6.0 is the interior value; the boundary cells have
/// fewer). Two edges are the same when their midpoints agree to 1e-7 ℓ0.
pub fn tiling_coordination(sample: &proto::Sample) -> Real {
    let n = sample.x.len();
    if n == 0 {
        return 0.0;
    }
    let key = |p: Vector| ((p.x * 1e7).round() as i64, (p.y * 1e7).round() as i64);
    let mut edges: HashMap<(i64, i64), u32> = HashMap::new();
    for k in 0..n {
        let (lo, hi) = (
            sample.vertex_offset[k] as usize,
            sample.vertex_offset[k + 1] as usize,
        );
        let (c, s) = (sample.angle[k].cos(), sample.angle[k].sin());
        let world = |v: usize| {
            let (x, y) = (sample.vertex_x[v], sample.vertex_y[v]);
            Vector::new(sample.x[k] + c * x - s * y, sample.y[k] + s * x + c * y)
        };
        for v in lo..hi {
            let w = if v + 1 == hi { lo } else { v + 1 };
            *edges.entry(key((world(v) + world(w)) * 0.5)).or_insert(0) += 1;
        }
    }
    let shared = edges.values().filter(|&&count| count >= 2).count();
    2.0 * shared as Real / n as Real
}

/// The normal's angle from the vertical axis, in [0, 2π).
pub fn normal_angle(nx: Real, ny: Real) -> Real {
    nx.atan2(ny).rem_euclid(2.0 * PI)
}

/// The contact-normal distribution of one state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fabric {
    /// Mean coordination number N = 2C/n.
    pub coordination: Real,
    pub contacts: usize,
    /// Bin centres φ and N(φ) (per particle per radian), over [0, 2π).
    pub bins: Vec<(Real, Real)>,
    /// Eq. (14) with N from the count: N(φ) = [N + A cos 2φ]/2π, A fitted (the paper's A is
    /// N0 − N), with its standard error.
    pub eq14_amplitude: (Real, Real),
    /// Free fit N(φ) = a + b cos 2(φ − φ0): a, b ≥ 0, and the principal direction φ0 in
    /// [0, π) (radians from the vertical), with standard errors from the fit.
    pub a: Real,
    pub b: Real,
    pub phi0: Real,
    pub fit_errors: (Real, Real, Real),
    /// Fabric tensor (1/C) Σ n̂ ⊗ n̂ (trace 1), rows x, y.
    pub tensor: [[Real; 2]; 2],
}

/// The fabric of a recorded contact set among `particles` particles, with `bins` histogram bins.
pub fn fabric(contacts: &proto::Contacts, particles: usize, bins: usize) -> Fabric {
    let c = contacts.i.len();
    let n = particles.max(1) as Real;
    let width = 2.0 * PI / bins as Real;
    let mut counts = vec![0.0; bins];
    let mut tensor = Matrix2::zeros();
    for k in 0..c {
        let normal = Vector::new(contacts.nx[k], contacts.ny[k]);
        tensor += normal * normal.transpose();
        let phi = normal_angle(normal.x, normal.y);
        for angle in [phi, (phi + PI).rem_euclid(2.0 * PI)] {
            let b = ((angle / width) as usize).min(bins - 1);
            counts[b] += 1.0;
        }
    }
    if c > 0 {
        tensor /= c as Real;
    }
    let bins_v: Vec<(Real, Real)> = counts
        .iter()
        .enumerate()
        .map(|(b, &count)| ((b as Real + 0.5) * width, count / (n * width)))
        .collect();
    let coordination = 2.0 * c as Real / n;
    // Eq. (14): y − N/2π = (A/2π) cos 2φ, one parameter.
    let (x14, y14): (Vec<Vec<Real>>, Vec<Real>) = bins_v
        .iter()
        .map(|&(phi, y)| {
            (
                vec![(2.0 * phi).cos() / (2.0 * PI)],
                y - coordination / (2.0 * PI),
            )
        })
        .unzip();
    let eq14 = fit::linear(&x14, &y14, &["A"])
        .map(|f| (f.params[0], f.std_errors[0]))
        .unwrap_or((Real::NAN, Real::NAN));
    let design: Vec<Vec<Real>> = bins_v
        .iter()
        .map(|&(phi, _)| vec![1.0, (2.0 * phi).cos(), (2.0 * phi).sin()])
        .collect();
    let y: Vec<Real> = bins_v.iter().map(|&(_, y)| y).collect();
    let (a, b, phi0, errors) = match fit::linear(&design, &y, &["a", "c", "s"]) {
        Ok(f) => {
            let (a, cc, ss) = (f.params[0], f.params[1], f.params[2]);
            let b = cc.hypot(ss);
            let phi0 = (0.5 * ss.atan2(cc)).rem_euclid(PI);
            // Propagated: σ_b² = (c² σ_c² + s² σ_s²)/b², σ_φ0² = (s² σ_c² + c² σ_s²)/(4 b⁴)
            // (the small c–s covariance of evenly spaced bins is neglected).
            let (ec, es) = (f.std_errors[1], f.std_errors[2]);
            let eb = ((cc * ec).powi(2) + (ss * es).powi(2)).sqrt() / b;
            let ephi = ((ss * ec).powi(2) + (cc * es).powi(2)).sqrt() / (2.0 * b * b);
            (a, b, phi0, (f.std_errors[0], eb, ephi))
        }
        Err(_) => (
            Real::NAN,
            Real::NAN,
            Real::NAN,
            (Real::NAN, Real::NAN, Real::NAN),
        ),
    };
    Fabric {
        coordination,
        contacts: c,
        bins: bins_v,
        eq14_amplitude: eq14,
        a,
        b,
        phi0,
        fit_errors: errors,
        tensor: [
            [tensor[(0, 0)], tensor[(0, 1)]],
            [tensor[(1, 0)], tensor[(1, 1)]],
        ],
    }
}

/// The damage parameter of Eq. (16), d = (N0 − N)/N0.
pub fn damage(n0: Real, n: Real) -> Real {
    (n0 - n) / n0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contacts(normals: &[(Real, Real)]) -> proto::Contacts {
        proto::Contacts {
            i: vec![0; normals.len()],
            j: vec![1; normals.len()],
            nx: normals.iter().map(|n| n.0).collect(),
            ny: normals.iter().map(|n| n.1).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn histogram_integrates_to_the_coordination_number() {
        let normals: Vec<(Real, Real)> = (0..37)
            .map(|k| {
                let a = 0.3 + k as Real * 0.77;
                (a.sin(), a.cos())
            })
            .collect();
        let f = fabric(&contacts(&normals), 20, 24);
        let integral: Real = f.bins.iter().map(|b| b.1).sum::<Real>() * 2.0 * PI / 24.0;
        assert!((integral - f.coordination).abs() < 1e-12);
        assert!((f.coordination - 2.0 * 37.0 / 20.0).abs() < 1e-15);
        let t = f.tensor;
        assert!((t[0][0] + t[1][1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_distribution_of_eq14_shape_is_fitted_with_its_direction() {
        // Normals with density ∝ 1 + 0.5 cos 2(φ − 0.4): sampled by inverting the CDF on a fine
        // even grid, so the histogram follows the law closely.
        let (b_true, phi0) = (0.5, 0.4);
        let m = 20000;
        let mut normals = Vec::new();
        let cdf = |phi: Real| phi + 0.5 * b_true * (2.0 * (phi - phi0)).sin();
        for k in 0..m {
            let target = (k as Real + 0.5) / m as Real * PI;
            // Bisection on [0, π): a contact and its opposite cover [0, 2π).
            let (mut lo, mut hi) = (0.0, PI);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if cdf(mid) - cdf(0.0) < target {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let phi = 0.5 * (lo + hi);
            normals.push((phi.sin(), phi.cos()));
        }
        let f = fabric(&contacts(&normals), 1000, 72);
        assert!((f.phi0 - phi0).abs() < 2e-3, "φ0 = {}", f.phi0);
        assert!((f.b / f.a - b_true).abs() < 5e-3, "b/a = {}", f.b / f.a);
        // Eq. (14) sees only the cos 2φ part: A/N = b cos(2φ0)/a.
        let expect = f.coordination * b_true * (2.0 * phi0).cos();
        assert!((f.eq14_amplitude.0 - expect).abs() < 0.01 * f.coordination);
    }

    #[test]
    fn tiling_coordination_counts_shared_edges() {
        // Two unit squares side by side share one edge: N0 = 2·1/2 = 1.
        let sq = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)];
        let s = proto::Sample {
            vertex_offset: vec![0, 4, 8],
            vertex_x: sq.iter().chain(&sq).map(|v| v.0).collect(),
            vertex_y: sq.iter().chain(&sq).map(|v| v.1).collect(),
            x: vec![0.5, 1.5],
            y: vec![0.5, 0.5],
            angle: vec![0.0, 0.0],
            ..Default::default()
        };
        assert_eq!(tiling_coordination(&s), 1.0);
        assert_eq!(damage(6.0, 4.5), 0.25);
    }
}
