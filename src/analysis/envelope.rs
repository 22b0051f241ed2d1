//! Response envelopes of a load–unload probe and what Sec. IV derives from them: the elastic
//! tensor D (Eq. (11)) with E, ν, α (Eqs. (17)–(22)), and the plastic flow — yield direction φ,
//! flow direction ψ, plastic modulus h (Eqs. (24)–(26)) and the plastic profiles f, g
//! (Eq. (27)).
//!
//! Vectors live in the paper's planes: stress (p, q) (Eq. (5)) and strain (ε_v, ε_γ) (Eq. (6)),
//! compression positive for both, so E > 0. Stresses are σ/k_n, so E comes out in units of k_n.
//!
//! Two routes to E, ν, α are computed and both reported:
//! - least squares: D minimises Σ_k |dε^e_k − D dσ_k|² over the directions;
//! - Fourier: R(θ) = dσ̃ᵀdε̃^e/|dσ̃|² (Eq. (18)) integrated as in Eqs. (20)–(22), by the
//!   trapezoidal rule over the evenly spaced directions, which is exact for R's harmonics 0 and 2
//!   when there are at least 5 directions.
//!
//! For a response that follows Eq. (34) exactly they agree to rounding. The plastic quantities
//! also come two ways: Eq. (24)–(26) read literally at the direction of largest plastic response
//! (resolution 2π/n), and a continuous estimate from the rank-one flow rule of Eq. (30),
//! dε̃^p = ψ̂ φ̂ᵀ dσ̃ / h on the loading side, fitted by least squares to the directions safely
//! inside the loading half (within π/2 − π/n of the largest response).

use std::f64::consts::PI;

use nalgebra::Matrix2;
use serde::Serialize;

use crate::math::{Real, Vector};

/// The response to one probe direction.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Response {
    pub index: u32,
    /// θ of Eq. (9), radians.
    pub theta: Real,
    /// dσ̃ = (dp, dq) / k_n.
    pub d_sigma: Vector,
    /// dε̃ = (dε_v, dε_γ) after loading and relaxing; None when the load failed.
    pub d_eps: Option<Vector>,
    /// dε̃^p after unloading and relaxing; None when it was not reached.
    pub d_eps_p: Option<Vector>,
    /// How the load and unload stages ended.
    pub loaded: String,
    pub unloaded: String,
}

impl Response {
    /// dε̃^e = dε̃ − dε̃^p (Eq. (10)).
    pub fn d_eps_e(&self) -> Option<Vector> {
        Some(self.d_eps? - self.d_eps_p?)
    }

    /// Whether both states relaxed.
    pub fn complete(&self) -> bool {
        self.d_eps.is_some() && self.d_eps_p.is_some()
    }
}

/// A probe's responses at one stress state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Envelope {
    /// (p, q) / k_n of the base state.
    pub p: Real,
    pub q: Real,
    /// The n directions θ_k = 2πk/n in order.
    pub responses: Vec<Response>,
    /// The zero-magnitude probe, if one was run.
    pub noise: Option<Response>,
}

/// E, ν, α of Eq. (17).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Elasticity {
    /// Young's modulus over k_n.
    pub e: Real,
    pub nu: Real,
    pub alpha: Real,
}

impl Elasticity {
    /// From a tensor D (its symmetric part): D11 + D22 = 4/E, D22 − D11 = 4ν/E,
    /// D12 + D21 = −4α/E (Eq. (17)).
    pub fn from_tensor(d: &Matrix2<Real>) -> Elasticity {
        let trace = d[(0, 0)] + d[(1, 1)];
        Elasticity {
            e: 4.0 / trace,
            nu: (d[(1, 1)] - d[(0, 0)]) / trace,
            alpha: -(d[(0, 1)] + d[(1, 0)]) / trace,
        }
    }

    /// D of Eq. (17).
    pub fn tensor(&self) -> Matrix2<Real> {
        Matrix2::new(1.0 - self.nu, -self.alpha, -self.alpha, 1.0 + self.nu) * (2.0 / self.e)
    }
}

/// The elastic part of the response.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ElasticFit {
    /// D by least squares, row-major [[D11, D12], [D21, D22]].
    pub d: [[Real; 2]; 2],
    pub least_squares: Elasticity,
    /// By the Fourier integrals (None with fewer than 5 complete, evenly spaced directions).
    pub fourier: Option<Elasticity>,
    /// RMS of dε̃^e − D dσ̃ over the RMS of dε̃^e: how far the elastic envelope is from the
    /// centred ellipse D maps the circle |dσ̃| = const to.
    pub ellipse_residual: Real,
    /// max_k |dε̃^e(θ_k + π) + dε̃^e(θ_k)| / max_k |dε̃^e(θ_k)| (0 for a linear response);
    /// None when n is odd.
    pub antisymmetry: Option<Real>,
    /// Directions used.
    pub directions: usize,
}

/// The plastic part of the response (Sec. IV C).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlasticFit {
    /// Eq. (24) read literally: the probe direction of largest |dε̃^p|, radians.
    pub phi_at_max: Real,
    /// Eq. (25) at that direction: atan2(dε_γ^p, dε_v^p), radians.
    pub psi_at_max: Real,
    /// Eq. (26) at that direction, over k_n.
    pub h_at_max: Real,
    /// The rank-one flow rule fitted on the loading side: φ, ψ (radians, in (−π, π]) and h.
    pub phi: Real,
    pub psi: Real,
    pub h: Real,
    /// RMS of the rank-one fit's residual over the RMS of the fitted responses.
    pub fit_residual: Real,
    /// Directions used by the fit.
    pub fit_directions: usize,
    /// (θ, f(θ), g(θ)) of Eq. (27), with the fitted h and ψ.
    pub profiles: Vec<(Real, Real, Real)>,
}

/// The zero-load probe next to the real ones.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NoiseFloor {
    /// |dε̃| and |dε̃^p| of the zero-magnitude probe.
    pub d_eps: Real,
    pub d_eps_p: Real,
    /// Median |dε̃| and |dε̃^p| over the real directions.
    pub median_d_eps: Real,
    pub median_d_eps_p: Real,
    /// d_eps / median_d_eps.
    pub ratio: Real,
    /// d_eps_p / median_d_eps_p.
    pub ratio_plastic: Real,
}

/// The remaining strain dε̃^p split by its parity in dσ̃ (`docs/probe.md`). Over the pairs of
/// complete directions θ, θ + π, with the noise probe's dε̃^p (creep: the same in every
/// direction) subtracted: the even part [dε̃^p(θ) + dε̃^p(θ + π)]/2, zero for any linear
/// response and the signature of plasticity (Eq. (8): near zero in unloading directions), and
/// the odd part [dε̃^p(θ) − dε̃^p(θ + π)]/2, which a linear, damped response leaves when its
/// relaxation stops a little short. A one-sided plastic response has both of the same size.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlasticParity {
    /// Pairs compared.
    pub pairs: usize,
    /// The largest |even| and |odd| parts over the pairs, and the θ (radians) of the pair's
    /// first direction with the largest even part.
    pub even: Real,
    pub odd: Real,
    pub theta_even: Real,
    /// |dε̃^p| of the noise probe that was subtracted (0 without one).
    pub creep: Real,
}

impl PlasticParity {
    /// Below this even/odd ratio the remaining strain is called linear (measured: 10⁻⁵ and less
    /// for the linear residues of `docs/probe.md`, 0.7–1 for the plastic responses).
    pub const LINEAR_RATIO: Real = 0.1;

    /// even / odd (∞ when the odd part is 0).
    pub fn ratio(&self) -> Real {
        self.even / self.odd
    }

    /// Whether the remaining strain is a linear residue rather than plasticity.
    pub fn is_linear(&self) -> bool {
        self.ratio() < Self::LINEAR_RATIO
    }
}

/// What the noise probe (magnitude 0, the same history) measured: the creep of the base state
/// by the time of the LOADED and of the UNLOADED states. It is the same in every direction, so
/// the analysis subtracts it from each before the fits (`docs/probe.md`: a base whose contacts
/// are still at the Coulomb cap creeps, 10⁻¹⁰–10⁻⁶ per probe).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Creep {
    pub d_eps: Vector,
    pub d_eps_p: Vector,
}

/// Everything derived from one envelope.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnvelopeAnalysis {
    pub p: Real,
    pub q: Real,
    pub elastic: Option<ElasticFit>,
    pub plastic: Option<PlasticFit>,
    pub noise: Option<NoiseFloor>,
    /// The creep subtracted from every direction before the elastic and plastic fits and the
    /// parity (None without a complete noise probe: nothing subtracted).
    pub creep: Option<Creep>,
    /// The remaining strain's parity in dσ̃ (None without a complete pair θ, θ + π).
    pub parity: Option<PlasticParity>,
    /// Directions whose load or unload did not relax, with the outcome.
    pub incomplete: Vec<(u32, String)>,
}

/// D minimising Σ |y_k − D x_k|²: (Σ y xᵀ)(Σ x xᵀ)⁻¹. None when the x_k do not span the plane.
fn least_squares_map(pairs: &[(Vector, Vector)]) -> Option<Matrix2<Real>> {
    let mut yx = Matrix2::zeros();
    let mut xx = Matrix2::zeros();
    for (x, y) in pairs {
        yx += y * x.transpose();
        xx += x * x.transpose();
    }
    let inv = xx.try_inverse()?;
    Some(yx * inv)
}

fn rms(values: impl Iterator<Item = Real>) -> Real {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as Real).sqrt()
    }
}

fn median(mut v: Vec<Real>) -> Real {
    if v.is_empty() {
        return Real::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// An angle in (−π, π].
pub fn wrap(angle: Real) -> Real {
    let a = angle.rem_euclid(2.0 * PI);
    if a > PI { a - 2.0 * PI } else { a }
}

impl Envelope {
    /// Analyses the envelope (Sec. IV B and C): the fits and the parity are of the responses
    /// with the noise probe's creep subtracted ([`Envelope::without_creep`]).
    pub fn analyse(&self) -> EnvelopeAnalysis {
        let incomplete = self
            .responses
            .iter()
            .filter(|r| !r.complete())
            .map(|r| (r.index, format!("load {}, unload {}", r.loaded, r.unloaded)))
            .collect();
        let corrected = self.without_creep();
        EnvelopeAnalysis {
            p: self.p,
            q: self.q,
            elastic: corrected.elastic(),
            plastic: corrected.plastic(),
            noise: self.noise_floor(),
            creep: self.creep(),
            parity: self.parity(),
            incomplete,
        }
    }

    /// The noise probe's strains ([`Creep`]), when it completed both states.
    pub fn creep(&self) -> Option<Creep> {
        let noise = self.noise.as_ref()?;
        Some(Creep {
            d_eps: noise.d_eps?,
            d_eps_p: noise.d_eps_p?,
        })
    }

    /// The envelope with the creep taken out of every direction: dε̃ − dε̃_noise after loading
    /// and dε̃^p − dε̃^p_noise after unloading, so that what remains is the response to dσ̃
    /// alone (plastic strain per direction, and the elastic dε̃^e = dε̃ − dε̃^p of Eq. (10)).
    /// Unchanged without a complete noise probe; the noise probe itself is kept as it was.
    pub fn without_creep(&self) -> Envelope {
        let mut e = self.clone();
        if let Some(c) = self.creep() {
            for r in &mut e.responses {
                r.d_eps = r.d_eps.map(|x| x - c.d_eps);
                r.d_eps_p = r.d_eps_p.map(|x| x - c.d_eps_p);
            }
        }
        e
    }

    /// The remaining strain's parity in dσ̃ ([`PlasticParity`]): pairs k, k + n/2 of an even
    /// number n of directions (None for odd n or without a complete pair).
    pub fn parity(&self) -> Option<PlasticParity> {
        let n = self.responses.len();
        if n < 2 || n % 2 == 1 {
            return None;
        }
        let creep = self
            .noise
            .as_ref()
            .and_then(|r| r.d_eps_p)
            .unwrap_or_else(Vector::zeros);
        let mut parity = PlasticParity {
            pairs: 0,
            even: 0.0,
            odd: 0.0,
            theta_even: Real::NAN,
            creep: creep.norm(),
        };
        for k in 0..n / 2 {
            let (a, b) = (&self.responses[k], &self.responses[k + n / 2]);
            let (Some(pa), Some(pb)) = (a.d_eps_p, b.d_eps_p) else {
                continue;
            };
            let (pa, pb) = (pa - creep, pb - creep);
            let even = ((pa + pb) * 0.5).norm();
            let odd = ((pa - pb) * 0.5).norm();
            parity.pairs += 1;
            if parity.theta_even.is_nan() || even > parity.even {
                parity.even = even;
                parity.theta_even = a.theta;
            }
            parity.odd = parity.odd.max(odd);
        }
        (parity.pairs > 0).then_some(parity)
    }

    /// The elastic fit from the complete directions (None with fewer than 2).
    pub fn elastic(&self) -> Option<ElasticFit> {
        let pairs: Vec<(Vector, Vector)> = self
            .responses
            .iter()
            .filter_map(|r| Some((r.d_sigma, r.d_eps_e()?)))
            .collect();
        let d = least_squares_map(&pairs)?;
        let residual = rms(pairs.iter().map(|(x, y)| (y - d * x).norm()));
        let scale = rms(pairs.iter().map(|(_, y)| y.norm()));
        let n = self.responses.len();
        let all_complete = pairs.len() == n;
        let fourier = (all_complete && n >= 5).then(|| {
            // R_k = dσᵀdε^e/|dσ|²; 1/E = (1/4π)∫R dθ ≈ (1/2n) Σ R_k, and Eqs. (21), (22) alike.
            let (mut s0, mut sc, mut ss) = (0.0, 0.0, 0.0);
            for r in &self.responses {
                let e = r.d_eps_e().expect("complete");
                let rr = r.d_sigma.dot(&e) / r.d_sigma.norm_squared();
                s0 += rr;
                sc += rr * (2.0 * r.theta).cos();
                ss += rr * (2.0 * r.theta).sin();
            }
            let nn = n as Real;
            let e = 2.0 * nn / s0;
            Elasticity {
                e,
                nu: -e * sc / nn,
                alpha: -e * ss / nn,
            }
        });
        let antisymmetry = (all_complete && n % 2 == 0 && n >= 2).then(|| {
            let es: Vec<Vector> = self
                .responses
                .iter()
                .map(|r| r.d_eps_e().expect("complete"))
                .collect();
            let largest = es.iter().map(|e| e.norm()).fold(0.0, Real::max);
            let worst = (0..n)
                .map(|k| (es[k] + es[(k + n / 2) % n]).norm())
                .fold(0.0, Real::max);
            worst / largest
        });
        Some(ElasticFit {
            d: [[d[(0, 0)], d[(0, 1)]], [d[(1, 0)], d[(1, 1)]]],
            least_squares: Elasticity::from_tensor(&d),
            fourier,
            ellipse_residual: if scale > 0.0 { residual / scale } else { 0.0 },
            antisymmetry,
            directions: pairs.len(),
        })
    }

    /// The plastic fit (None without any unloaded direction or with no plastic response).
    pub fn plastic(&self) -> Option<PlasticFit> {
        let plastic: Vec<(&Response, Vector)> = self
            .responses
            .iter()
            .filter_map(|r| Some((r, r.d_eps_p?)))
            .collect();
        let (r_max, e_max) = plastic
            .iter()
            .max_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))?;
        let m = r_max.d_sigma.norm();
        if e_max.norm() == 0.0 || m == 0.0 {
            return None;
        }
        let n = self.responses.len().max(1) as Real;
        let half_width = PI / 2.0 - PI / n;
        let side: Vec<(Vector, Vector)> = plastic
            .iter()
            .filter(|(r, _)| wrap(r.theta - r_max.theta).abs() < half_width + 1e-12)
            .map(|(r, e)| (r.d_sigma, *e))
            .collect();
        let (phi, psi, h, fit_residual) = match least_squares_map(&side) {
            Some(map) => {
                // The rank-one part ψ̂ φ̂ᵀ/h of the map: its largest singular triple.
                let svd = map.svd(true, true);
                let (u, vt) = (svd.u.expect("asked for"), svd.v_t.expect("asked for"));
                let k = if svd.singular_values[0] >= svd.singular_values[1] {
                    0
                } else {
                    1
                };
                let s = svd.singular_values[k];
                let mut u = Vector::new(u[(0, k)], u[(1, k)]);
                let mut v = Vector::new(vt[(k, 0)], vt[(k, 1)]);
                // φ̂ points into the loading side.
                if v.dot(&r_max.d_sigma) < 0.0 {
                    u = -u;
                    v = -v;
                }
                let rank_one = u * v.transpose() * s;
                let res = rms(side.iter().map(|(x, y)| (y - rank_one * x).norm()));
                let scale = rms(side.iter().map(|(_, y)| y.norm()));
                (
                    v.y.atan2(v.x),
                    u.y.atan2(u.x),
                    1.0 / s,
                    if scale > 0.0 { res / scale } else { 0.0 },
                )
            }
            // Too few directions on the loading side: the literal reading only.
            None => (
                wrap(r_max.theta),
                e_max.y.atan2(e_max.x),
                m / e_max.norm(),
                Real::NAN,
            ),
        };
        let psi_hat = Vector::new(psi.cos(), psi.sin());
        let psi_perp = Vector::new(-psi.sin(), psi.cos());
        let profiles = plastic
            .iter()
            .map(|(r, e)| {
                let scale = h / r.d_sigma.norm();
                (r.theta, scale * e.dot(&psi_hat), scale * e.dot(&psi_perp))
            })
            .collect();
        Some(PlasticFit {
            phi_at_max: wrap(r_max.theta),
            psi_at_max: e_max.y.atan2(e_max.x),
            h_at_max: m / e_max.norm(),
            phi: wrap(phi),
            psi: wrap(psi),
            h,
            fit_residual,
            fit_directions: side.len(),
            profiles,
        })
    }

    /// The noise floor (None without a noise probe that completed).
    pub fn noise_floor(&self) -> Option<NoiseFloor> {
        let noise = self.noise.as_ref()?;
        let (d_eps, d_eps_p) = (noise.d_eps?.norm(), noise.d_eps_p?.norm());
        let median_d_eps = median(
            self.responses
                .iter()
                .filter_map(|r| Some(r.d_eps?.norm()))
                .collect(),
        );
        let median_d_eps_p = median(
            self.responses
                .iter()
                .filter_map(|r| Some(r.d_eps_p?.norm()))
                .collect(),
        );
        Some(NoiseFloor {
            d_eps,
            d_eps_p,
            median_d_eps,
            median_d_eps_p,
            ratio: d_eps / median_d_eps,
            ratio_plastic: d_eps_p / median_d_eps_p,
        })
    }
}

/// The response Eq. (34) predicts: dε̃ = D dσ̃ + [[φ̂ᵀdσ̃]]/h ψ̂ after loading, and the plastic
/// part alone after unloading. For tests and for drawing the model next to the data.
pub fn model_response(
    elastic: &Elasticity,
    phi: Real,
    psi: Real,
    h: Real,
    d_sigma: &Vector,
) -> (Vector, Vector) {
    let phi_hat = Vector::new(phi.cos(), phi.sin());
    let psi_hat = Vector::new(psi.cos(), psi.sin());
    let plastic = psi_hat * (phi_hat.dot(d_sigma).max(0.0) / h);
    (elastic.tensor() * d_sigma + plastic, plastic)
}

/// The synthetic envelope of Eq. (34) with n evenly spaced directions of magnitude m.
pub fn model_envelope(
    elastic: &Elasticity,
    phi: Real,
    psi: Real,
    h: Real,
    n: u32,
    m: Real,
) -> Envelope {
    let responses = (0..n)
        .map(|k| {
            let theta = 2.0 * PI * Real::from(k) / Real::from(n);
            let d_sigma = Vector::new(theta.cos(), theta.sin()) * m;
            let (d_eps, d_eps_p) = model_response(elastic, phi, psi, h, &d_sigma);
            Response {
                index: k,
                theta,
                d_sigma,
                d_eps: Some(d_eps),
                d_eps_p: Some(d_eps_p),
                loaded: "relaxed".into(),
                unloaded: "relaxed".into(),
            }
        })
        .collect();
    Envelope {
        p: 1.0,
        q: 0.0,
        responses,
        noise: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parity_tells_a_one_sided_plastic_response_from_a_linear_residue() {
        let el = Elasticity {
            e: 0.1,
            nu: 0.25,
            alpha: 0.2,
        };
        // Eq. (34): one-sided about φ; the even part equals the odd part at the yield direction.
        let plastic = model_envelope(&el, 1.0, 2.5, 50.0, 16, 1e-4);
        let p = plastic.parity().expect("8 pairs");
        assert_eq!(p.pairs, 8);
        assert!((p.ratio() - 1.0).abs() < 0.05, "{p:?}");
        assert!(!p.is_linear());
        // A remaining strain c·dσ̃ (odd), plus a creep the noise probe measures: linear.
        let mut linear = plastic.clone();
        let creep = Vector::new(3e-7, -1e-7);
        for r in &mut linear.responses {
            r.d_eps_p = Some(r.d_sigma * 0.01 + creep);
        }
        linear.noise = Some(Response {
            index: 16,
            theta: 0.0,
            d_sigma: Vector::zeros(),
            d_eps: Some(creep),
            d_eps_p: Some(creep),
            loaded: "relaxed".into(),
            unloaded: "relaxed".into(),
        });
        let l = linear.parity().expect("pairs");
        assert!(l.even < 1e-15 && l.odd > 0.0, "{l:?}");
        assert!(l.is_linear());
        assert!((l.creep - creep.norm()).abs() < 1e-20);
    }

    const ELASTIC: Elasticity = Elasticity {
        e: 0.7,
        nu: 0.23,
        alpha: -0.11,
    };

    #[test]
    fn a_creep_the_noise_probe_measures_is_taken_out_of_every_fit() {
        // Eq. (34) plus a creep of the base state that grows with time: c1 by the loaded
        // state, c2 by the unloaded one, in every direction and in the zero-magnitude probe.
        let (phi, psi, h) = (1.9, 1.7, 0.5);
        let exact = model_envelope(&ELASTIC, phi, psi, h, 16, 1e-6);
        let (c1, c2) = (Vector::new(1.5e-6, -0.7e-6), Vector::new(3e-6, -1.4e-6));
        let mut creeping = exact.clone();
        for r in &mut creeping.responses {
            r.d_eps = r.d_eps.map(|x| x + c1);
            r.d_eps_p = r.d_eps_p.map(|x| x + c2);
        }
        creeping.noise = Some(Response {
            index: 16,
            theta: 0.0,
            d_sigma: Vector::zeros(),
            d_eps: Some(c1),
            d_eps_p: Some(c2),
            loaded: "relaxed".into(),
            unloaded: "relaxed".into(),
        });
        let a = creeping.analyse();
        assert_eq!(
            a.creep,
            Some(Creep {
                d_eps: c1,
                d_eps_p: c2
            })
        );
        let el = a.elastic.expect("elastic").least_squares;
        assert!((el.e - ELASTIC.e).abs() < 1e-9 * ELASTIC.e, "{el:?}");
        assert!((el.nu - ELASTIC.nu).abs() < 1e-8, "{el:?}");
        let p = a.plastic.expect("plastic");
        assert!(wrap(p.phi - phi).abs() < 1e-8, "φ {} vs {phi}", p.phi);
        assert!(wrap(p.psi - psi).abs() < 1e-8, "ψ {} vs {psi}", p.psi);
        assert!((p.h - h).abs() < 1e-8 * h, "h {} vs {h}", p.h);
        // Without the subtraction the creep, larger than the plastic part, decides ψ and h.
        let mut blind = creeping.clone();
        blind.noise = None;
        let b = blind.analyse().plastic.expect("plastic");
        assert!(
            wrap(b.psi - psi).abs() > 0.1 || (b.h - h).abs() > 0.1 * h,
            "{b:?}"
        );
    }

    #[test]
    fn tensor_and_constants_invert_each_other() {
        let back = Elasticity::from_tensor(&ELASTIC.tensor());
        assert!((back.e - ELASTIC.e).abs() < 1e-14);
        assert!((back.nu - ELASTIC.nu).abs() < 1e-14);
        assert!((back.alpha - ELASTIC.alpha).abs() < 1e-14);
    }

    #[test]
    fn eq34_is_recovered_by_both_routes_for_any_yield_direction() {
        // φ off the probe grid, ψ not associated with φ (non-normality, Sec. IV C).
        for (phi, psi, h) in [(0.83, 1.9, 0.05), (-2.2, -0.4, 3.0), (PI, 0.1, 1e-3)] {
            let env = model_envelope(&ELASTIC, phi, psi, h, 16, 6.25e-7);
            let a = env.analyse();
            let el = a.elastic.expect("elastic fit");
            let f = el.fourier.expect("fourier");
            for e in [el.least_squares, f] {
                assert!((e.e - ELASTIC.e).abs() < 1e-9 * ELASTIC.e, "{e:?}");
                assert!((e.nu - ELASTIC.nu).abs() < 1e-9, "{e:?}");
                assert!((e.alpha - ELASTIC.alpha).abs() < 1e-9, "{e:?}");
            }
            assert!(el.ellipse_residual < 1e-9);
            assert!(el.antisymmetry.expect("even n") < 1e-9);
            let p = a.plastic.expect("plastic fit");
            assert!(wrap(p.phi - phi).abs() < 1e-9, "φ {} vs {phi}", p.phi);
            assert!(wrap(p.psi - psi).abs() < 1e-9, "ψ {} vs {psi}", p.psi);
            assert!((p.h - h).abs() < 1e-9 * h, "h {} vs {h}", p.h);
            // f is the truncated cosine of Eq. (28), g vanishes.
            for &(theta, f, g) in &p.profiles {
                assert!((f - (theta - phi).cos().max(0.0)).abs() < 1e-9);
                assert!(g.abs() < 1e-9);
            }
        }
    }

    #[test]
    fn literal_reading_is_exact_when_phi_is_a_probe_direction() {
        let phi = 3.0 * 2.0 * PI / 16.0;
        let env = model_envelope(&ELASTIC, phi, 0.4, 0.2, 16, 1e-6);
        let p = env.plastic().expect("plastic");
        assert!((p.phi_at_max - phi).abs() < 1e-12);
        assert!((p.psi_at_max - 0.4).abs() < 1e-9);
        assert!((p.h_at_max - 0.2).abs() < 1e-9);
    }

    #[test]
    fn a_nonlinear_elastic_part_shows_in_the_residuals() {
        let mut env = model_envelope(&ELASTIC, 0.3, 0.5, 1.0, 16, 1e-6);
        // A response stiffer in compression than in extension is no centred ellipse.
        for r in &mut env.responses {
            if r.d_sigma.x > 0.0 {
                let e = r.d_eps.expect("set");
                let ep = r.d_eps_p.expect("set");
                r.d_eps = Some(ep + (e - ep) * 0.5);
            }
        }
        let el = env.elastic().expect("fit");
        assert!(el.ellipse_residual > 0.05, "{}", el.ellipse_residual);
        assert!(el.antisymmetry.expect("even") > 0.1);
    }

    #[test]
    fn noise_floor_compares_the_zero_probe_with_the_median_response() {
        let mut env = model_envelope(&ELASTIC, 0.3, 0.5, 1.0, 8, 1e-6);
        let base = env.responses[0].clone();
        env.noise = Some(Response {
            index: 8,
            theta: 0.0,
            d_sigma: Vector::zeros(),
            d_eps: Some(Vector::new(3e-9, 4e-9)),
            d_eps_p: Some(Vector::new(0.0, 1e-9)),
            ..base
        });
        let n = env.noise_floor().expect("noise");
        assert!((n.d_eps - 5e-9).abs() < 1e-20);
        let median = median(
            env.responses
                .iter()
                .map(|r| r.d_eps.expect("set").norm())
                .collect(),
        );
        assert!((n.ratio - 5e-9 / median).abs() < 1e-12);
    }
}
