//! The engine's one set of math types: f64 throughout (docs/design.md §6).

/// The scalar type of every physical quantity in the engine.
pub type Real = f64;
/// A displacement, velocity or force in the plane.
pub type Vector = nalgebra::Vector2<Real>;
/// A position in the plane.
pub type Point = nalgebra::Point2<Real>;
/// A rigid motion of the plane (rotation then translation): `world_from_body`.
pub type Isometry = nalgebra::Isometry2<Real>;

/// z-component of the cross product of two plane vectors.
#[inline(always)]
pub fn cross(a: &Vector, b: &Vector) -> Real {
    a.x * b.y - a.y * b.x
}

/// `v` rotated by −90° (clockwise): for a counter-clockwise polygon edge, its outward normal.
#[inline(always)]
pub fn rot_cw(v: &Vector) -> Vector {
    Vector::new(v.y, -v.x)
}

/// `v` rotated by +90° (counter-clockwise).
#[inline(always)]
pub fn rot_ccw(v: &Vector) -> Vector {
    Vector::new(-v.y, v.x)
}

/// z-component of ω ẑ × ℓ as a plane vector: the velocity of a point at branch ℓ of a body spinning at ω.
#[inline(always)]
pub fn spin_cross(omega: Real, l: &Vector) -> Vector {
    Vector::new(-omega * l.y, omega * l.x)
}

// The stress plane of Secs. III A and B.

/// (p, q) of (σ1, σ3), Eq. (5).
pub fn pq(sigma1: Real, sigma3: Real) -> (Real, Real) {
    (0.5 * (sigma1 + sigma3), 0.5 * (sigma1 - sigma3))
}

/// (dσ1, dσ3) of the increment |dσ̃| θ̂ with θ̂ = (cos θ, sin θ) in the (p, q) plane (Eq. (9)):
/// dσ1 = dp + dq, dσ3 = dp − dq.
pub fn stress_increment(theta: Real, magnitude: Real) -> (Real, Real) {
    let (dp, dq) = (magnitude * theta.cos(), magnitude * theta.sin());
    (dp + dq, dp - dq)
}

/// θ̂ of Eq. (9).
pub fn theta_hat(theta: Real) -> Vector {
    Vector::new(theta.cos(), theta.sin())
}
