//! Time integrators of Eq. (3): the fifth-order Gear predictor–corrector and velocity Verlet.
//!
//! Both work on the struct-of-arrays state in place. A step is: `predict` (writes the state at
//! which the forces are evaluated into `Particles`), force evaluation by the engine, `correct`
//! (writes the state at the end of the step).

use std::fmt;
use std::str::FromStr;

use std::ops::{Add, AddAssign, Mul, Sub};

use crate::math::{Point, Real, Vector};

use super::particles::Particles;

/// Which integrator a scene uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Gear's predictor–corrector with six Nordsieck values (positions and five derivatives),
    /// one correction per step: the usual choice in this group's codes.
    Gear5,
    /// Velocity Verlet; velocity-dependent forces are evaluated at a first-order velocity
    /// prediction, which keeps the method second order.
    Verlet,
}

impl IntegratorKind {
    /// Every kind, for loops in studies and tests.
    pub const ALL: [IntegratorKind; 2] = [IntegratorKind::Gear5, IntegratorKind::Verlet];

    /// The scene-file name.
    pub fn name(&self) -> &'static str {
        match self {
            IntegratorKind::Gear5 => "gear5",
            IntegratorKind::Verlet => "verlet",
        }
    }
}

impl fmt::Display for IntegratorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is none of the integrators'.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown integrator {0:?}; allowed: \"gear5\", \"verlet\"")]
pub struct UnknownIntegrator(pub String);

impl FromStr for IntegratorKind {
    type Err = UnknownIntegrator;
    fn from_str(s: &str) -> Result<Self, UnknownIntegrator> {
        match s {
            "gear5" => Ok(IntegratorKind::Gear5),
            "verlet" => Ok(IntegratorKind::Verlet),
            other => Err(UnknownIntegrator(other.to_string())),
        }
    }
}

/// Gear corrector coefficients for second-order equations with six values and
/// velocity-dependent forces (Allen & Tildesley, App. E; 3/16 rather than 3/20 because the
/// dashpots of Eq. (4) make the force depend on velocity).
const GEAR: [Real; 6] = [
    3.0 / 16.0,
    251.0 / 360.0,
    1.0,
    11.0 / 18.0,
    1.0 / 6.0,
    1.0 / 60.0,
];

/// Higher time derivatives one integrator keeps between steps, per particle.
#[derive(Clone, Debug, PartialEq)]
pub enum IntegratorState {
    Gear5 {
        /// Derivatives 2..=5 of position: a, a', a'', a'''.
        lin: [Vec<Vector>; 4],
        /// Derivatives 2..=5 of the angle.
        ang: [Vec<Real>; 4],
        /// Predicted accelerations (kept for the correction).
        lin_pred: Vec<Vector>,
        ang_pred: Vec<Real>,
    },
    Verlet {
        /// Accelerations at the start of the step.
        lin: Vec<Vector>,
        ang: Vec<Real>,
        /// Positions' velocities at the start of the step.
        v0: Vec<Vector>,
        w0: Vec<Real>,
    },
}

impl IntegratorState {
    /// Zero higher derivatives for `n` particles (a packing at rest).
    pub fn new(kind: IntegratorKind, n: usize) -> Self {
        match kind {
            IntegratorKind::Gear5 => IntegratorState::Gear5 {
                lin: std::array::from_fn(|_| vec![Vector::zeros(); n]),
                ang: std::array::from_fn(|_| vec![0.0; n]),
                lin_pred: vec![Vector::zeros(); n],
                ang_pred: vec![0.0; n],
            },
            IntegratorKind::Verlet => IntegratorState::Verlet {
                lin: vec![Vector::zeros(); n],
                ang: vec![0.0; n],
                v0: vec![Vector::zeros(); n],
                w0: vec![0.0; n],
            },
        }
    }

    /// The kind of this state.
    pub fn kind(&self) -> IntegratorKind {
        match self {
            IntegratorState::Gear5 { .. } => IntegratorKind::Gear5,
            IntegratorState::Verlet { .. } => IntegratorKind::Verlet,
        }
    }

    /// Moves `p` to the state at which the forces of the step are evaluated (every particle,
    /// on this thread; the engine predicts blocks of particles in parallel, see
    /// [`IntegratorBlock`]).
    pub fn predict(&mut self, p: &mut Particles, dt: Real) {
        let mut dof = DofBlock::of(p);
        for mut block in self.blocks(dof.position.len().max(1)) {
            block.predict(&mut dof, dt);
        }
    }

    /// Completes the step from the accelerations evaluated at the predicted state (every
    /// particle, on this thread).
    pub fn correct(&mut self, p: &mut Particles, acc: &[Vector], alpha: &[Real], dt: Real) {
        let mut dof = DofBlock::of(p);
        for mut block in self.blocks(dof.position.len().max(1)) {
            block.correct(&mut dof, acc, alpha, dt);
        }
    }

    /// The per-particle arrays split into blocks of `size` consecutive particles (the last may
    /// be shorter), in particle order.
    pub(crate) fn blocks(&mut self, size: usize) -> Vec<IntegratorBlock<'_>> {
        let mut out = Vec::new();
        match self {
            IntegratorState::Gear5 {
                lin,
                ang,
                lin_pred,
                ang_pred,
            } => {
                let mut lin = lin.each_mut().map(|d| d.chunks_mut(size));
                let mut ang = ang.each_mut().map(|d| d.chunks_mut(size));
                let mut ang_pred = ang_pred.chunks_mut(size);
                for lin_pred in lin_pred.chunks_mut(size) {
                    out.push(IntegratorBlock::Gear5 {
                        lin: lin.each_mut().map(|d| d.next().expect(SAME_LENGTH)),
                        ang: ang.each_mut().map(|d| d.next().expect(SAME_LENGTH)),
                        lin_pred,
                        ang_pred: ang_pred.next().expect(SAME_LENGTH),
                    });
                }
            }
            IntegratorState::Verlet { lin, ang, v0, w0 } => {
                let (mut ang, mut v0, mut w0) = (
                    ang.chunks_mut(size),
                    v0.chunks_mut(size),
                    w0.chunks_mut(size),
                );
                for lin in lin.chunks_mut(size) {
                    out.push(IntegratorBlock::Verlet {
                        lin,
                        ang: ang.next().expect(SAME_LENGTH),
                        v0: v0.next().expect(SAME_LENGTH),
                        w0: w0.next().expect(SAME_LENGTH),
                    });
                }
            }
        }
        out
    }

    /// Current accelerations (linear, angular) of particle `k`.
    pub fn acceleration(&self, k: usize) -> (Vector, Real) {
        match self {
            IntegratorState::Gear5 { lin, ang, .. } => (lin[0][k], ang[0][k]),
            IntegratorState::Verlet { lin, ang, .. } => (lin[k], ang[k]),
        }
    }
}

impl IntegratorState {
    /// Sets the accelerations of the current state (after the engine evaluated the forces of
    /// the initial state), so that the first step starts from the true a(0).
    pub fn set_acceleration(&mut self, acc: &[Vector], alpha: &[Real]) {
        match self {
            IntegratorState::Gear5 { lin, ang, .. } => {
                lin[0].copy_from_slice(acc);
                ang[0].copy_from_slice(alpha);
            }
            IntegratorState::Verlet { lin, ang, .. } => {
                lin.copy_from_slice(acc);
                ang.copy_from_slice(alpha);
            }
        }
    }
}

const SAME_LENGTH: &str = "every per-particle array has one entry per particle";

/// The degrees of freedom of a block of consecutive particles: positions, angles, velocities
/// and angular velocities.
pub(crate) struct DofBlock<'a> {
    pub(crate) position: &'a mut [Point],
    pub(crate) angle: &'a mut [Real],
    pub(crate) velocity: &'a mut [Vector],
    pub(crate) omega: &'a mut [Real],
}

impl<'a> DofBlock<'a> {
    /// The four arrays split into blocks of `size` consecutive particles, in order, each with
    /// the index of its first particle.
    pub(crate) fn split(
        position: &'a mut [Point],
        angle: &'a mut [Real],
        velocity: &'a mut [Vector],
        omega: &'a mut [Real],
        size: usize,
    ) -> impl Iterator<Item = (usize, DofBlock<'a>)> {
        position
            .chunks_mut(size)
            .zip(angle.chunks_mut(size))
            .zip(velocity.chunks_mut(size))
            .zip(omega.chunks_mut(size))
            .enumerate()
            .map(move |(b, (((position, angle), velocity), omega))| {
                let block = DofBlock {
                    position,
                    angle,
                    velocity,
                    omega,
                };
                (b * size, block)
            })
    }

    /// Every particle of `p` as one block.
    fn of(p: &'a mut Particles) -> Self {
        DofBlock {
            position: &mut p.position,
            angle: &mut p.angle,
            velocity: &mut p.velocity,
            omega: &mut p.omega,
        }
    }
}

/// The integrator's derivatives of the same block of particles as a [`DofBlock`]: what a
/// parallel pass over blocks predicts or corrects beside its other per-particle work. Each
/// particle is independent, so the result does not depend on how the particles are blocked.
pub(crate) enum IntegratorBlock<'a> {
    Gear5 {
        lin: [&'a mut [Vector]; 4],
        ang: [&'a mut [Real]; 4],
        lin_pred: &'a mut [Vector],
        ang_pred: &'a mut [Real],
    },
    Verlet {
        lin: &'a mut [Vector],
        ang: &'a mut [Real],
        v0: &'a mut [Vector],
        w0: &'a mut [Real],
    },
}

impl IntegratorBlock<'_> {
    /// [`IntegratorState::predict`] for this block's particles, `dof`.
    pub(crate) fn predict(&mut self, dof: &mut DofBlock<'_>, dt: Real) {
        match self {
            IntegratorBlock::Gear5 {
                lin,
                ang,
                lin_pred,
                ang_pred,
            } => {
                let h = [
                    dt * dt / 2.0,
                    dt.powi(3) / 6.0,
                    dt.powi(4) / 24.0,
                    dt.powi(5) / 120.0,
                ];
                gear_predict(dof.position, dof.velocity, lin, lin_pred, dt, h);
                gear_predict(dof.angle, dof.omega, ang, ang_pred, dt, h);
            }
            IntegratorBlock::Verlet { lin, ang, v0, w0 } => {
                let h2 = dt * dt / 2.0;
                verlet_predict(dof.position, dof.velocity, lin, v0, dt, h2);
                verlet_predict(dof.angle, dof.omega, ang, w0, dt, h2);
            }
        }
    }

    /// [`IntegratorState::correct`] for this block's particles, `dof`, with their
    /// accelerations `acc` and `alpha`.
    pub(crate) fn correct(
        &mut self,
        dof: &mut DofBlock<'_>,
        acc: &[Vector],
        alpha: &[Real],
        dt: Real,
    ) {
        match self {
            IntegratorBlock::Gear5 {
                lin,
                ang,
                lin_pred,
                ang_pred,
            } => {
                let h2 = dt * dt / 2.0;
                let s = [
                    GEAR[0] * h2,
                    GEAR[1] * dt / 2.0,
                    GEAR[2],
                    GEAR[3] * 3.0 / dt,
                    GEAR[4] * 12.0 / (dt * dt),
                    GEAR[5] * 60.0 / (dt * dt * dt),
                ];
                gear_correct(dof.position, dof.velocity, lin, lin_pred, acc, s);
                gear_correct(dof.angle, dof.omega, ang, ang_pred, alpha, s);
            }
            IntegratorBlock::Verlet { lin, ang, v0, w0 } => {
                verlet_correct(dof.velocity, lin, v0, acc, dt);
                verlet_correct(dof.omega, ang, w0, alpha, dt);
            }
        }
    }
}

/// What both the linear (position: a point, derivatives: vectors) and the angular (scalars)
/// degrees of freedom support.
trait Derivative: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Real, Output = Self> {}
impl<T> Derivative for T where T: Copy + Add<Output = T> + Sub<Output = T> + Mul<Real, Output = T> {}

/// Gear's predictor (the Taylor series to fifth order) for one kind of degree of freedom:
/// coordinate `x`, velocity `v`, the scaled second to fifth derivatives `d`, and `pred`, the
/// predicted acceleration the corrector compares with. `h` = [dt²/2, dt³/6, dt⁴/24, dt⁵/120].
fn gear_predict<X, T>(
    x: &mut [X],
    v: &mut [T],
    d: &mut [&mut [T]; 4],
    pred: &mut [T],
    dt: Real,
    h: [Real; 4],
) where
    X: AddAssign<T>,
    T: Derivative + AddAssign,
{
    let [h2, h3, h4, h5] = h;
    let [d0, d1, d2, d3] = d;
    let derivatives = d0
        .iter_mut()
        .zip(d1.iter_mut())
        .zip(d2.iter_mut())
        .zip(d3.iter());
    for (((x, v), (((d0, d1), d2), d3)), pred) in x.iter_mut().zip(v).zip(derivatives).zip(pred) {
        let [a, b, c, e] = [*d0, *d1, *d2, *d3];
        *x += *v * dt + a * h2 + b * h3 + c * h4 + e * h5;
        *v += a * dt + b * h2 + c * h3 + e * h4;
        *d0 = a + b * dt + c * h2 + e * h3;
        *d1 = b + c * dt + e * h2;
        *d2 = c + e * dt;
        *pred = *d0;
    }
}

/// Gear's corrector: every derivative moves by its coefficient `s` times the difference between
/// the evaluated acceleration `acc` and the predicted one.
fn gear_correct<X, T>(
    x: &mut [X],
    v: &mut [T],
    d: &mut [&mut [T]; 4],
    pred: &[T],
    acc: &[T],
    s: [Real; 6],
) where
    X: AddAssign<T>,
    T: Derivative + AddAssign,
{
    let [d0, d1, d2, d3] = d;
    let derivatives = d0
        .iter_mut()
        .zip(d1.iter_mut())
        .zip(d2.iter_mut())
        .zip(d3.iter_mut());
    for (((x, v), (((d0, d1), d2), d3)), (pred, acc)) in x
        .iter_mut()
        .zip(v)
        .zip(derivatives)
        .zip(pred.iter().zip(acc))
    {
        let da = *acc - *pred;
        *x += da * s[0];
        *v += da * s[1];
        *d0 += da * s[2];
        *d1 += da * s[3];
        *d2 += da * s[4];
        *d3 += da * s[5];
    }
}

/// Velocity Verlet's first half: the velocity kept in `v0`, the coordinate moved with the old
/// acceleration `a`, the velocity given its first half-kick.
fn verlet_predict<X, T>(x: &mut [X], v: &mut [T], a: &[T], v0: &mut [T], dt: Real, h2: Real)
where
    X: AddAssign<T>,
    T: Derivative + AddAssign,
{
    for (((x, v), a), v0) in x.iter_mut().zip(v).zip(a).zip(v0) {
        *v0 = *v;
        *x += *v * dt + *a * h2;
        *v += *a * dt;
    }
}

/// Velocity Verlet's second half: the velocity from the two accelerations, the new one kept.
fn verlet_correct<T>(v: &mut [T], a: &mut [T], v0: &[T], acc: &[T], dt: Real)
where
    T: Derivative,
{
    for (((v, a), v0), acc) in v.iter_mut().zip(a).zip(v0).zip(acc) {
        *v = *v0 + (*a + *acc) * (dt / 2.0);
        *a = *acc;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point;

    /// Predicting and correcting block by block, with any block size (the engine's parallel
    /// passes), gives the same bits as the whole arrays at once.
    #[test]
    fn blocks_give_the_bits_of_the_whole_arrays() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = 37;
        let shape = crate::geometry::ConvexPolygon::from_world_vertices(&[
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(0.0, 1.0),
        ])
        .unwrap()
        .0;
        let mut p = Particles::new();
        for _ in 0..n {
            p.push(
                shape.clone(),
                Point::new(rng.random(), rng.random()),
                rng.random(),
            );
        }
        let mut r =
            |len: usize| -> Vec<Real> { (0..len).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let vectors = |x: Vec<Real>| -> Vec<Vector> {
            x.chunks(2).map(|c| Vector::new(c[0], c[1])).collect()
        };
        p.velocity = vectors(r(2 * n));
        p.omega = r(n);
        let acc = vectors(r(2 * n));
        let alpha = r(n);
        for kind in IntegratorKind::ALL {
            let mut state = IntegratorState::new(kind, n);
            match &mut state {
                IntegratorState::Gear5 { lin, ang, .. } => {
                    for d in lin.iter_mut() {
                        *d = vectors(r(2 * n));
                    }
                    for d in ang.iter_mut() {
                        *d = r(n);
                    }
                }
                IntegratorState::Verlet { lin, ang, .. } => {
                    *lin = vectors(r(2 * n));
                    *ang = r(n);
                }
            }
            let (mut whole_p, mut whole) = (p.clone(), state.clone());
            whole.predict(&mut whole_p, 0.01);
            whole.correct(&mut whole_p, &acc, &alpha, 0.01);
            for size in [1, 5, 36, 37, 100] {
                let (mut q, mut s) = (p.clone(), state.clone());
                let dofs = DofBlock::split(
                    &mut q.position,
                    &mut q.angle,
                    &mut q.velocity,
                    &mut q.omega,
                    size,
                );
                for ((first, mut dof), mut block) in dofs.zip(s.blocks(size)) {
                    let last = first + dof.position.len();
                    block.predict(&mut dof, 0.01);
                    block.correct(&mut dof, &acc[first..last], &alpha[first..last], 0.01);
                }
                assert_eq!(q, whole_p, "{kind}, blocks of {size}");
                assert_eq!(s, whole, "{kind}, blocks of {size}");
                let bits = |v: &[Point]| {
                    v.iter()
                        .map(|x| (x.x.to_bits(), x.y.to_bits()))
                        .collect::<Vec<_>>()
                };
                assert_eq!(bits(&q.position), bits(&whole_p.position));
            }
            assert_ne!(
                whole_p.position, p.position,
                "{kind}: the step moved the particles"
            );
        }
    }

    /// A harmonic oscillator ẍ = −x (with optional damping −c ẋ) integrated to t = 2π.
    fn oscillator_error(kind: IntegratorKind, steps: usize, c: Real) -> Real {
        let mut p = Particles::new();
        let shape = crate::geometry::ConvexPolygon::from_world_vertices(&[
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(0.0, 1.0),
        ])
        .unwrap()
        .0;
        p.push(shape, Point::new(1.0, 0.0), 0.0);
        let force = |p: &Particles| -> (Vec<Vector>, Vec<Real>) {
            (
                vec![-p.position[0].coords - p.velocity[0] * c],
                vec![-p.angle[0] - p.omega[0] * c],
            )
        };
        p.angle[0] = 1.0;
        let mut s = IntegratorState::new(kind, 1);
        let (a, al) = force(&p);
        s.set_acceleration(&a, &al);
        let t_end = std::f64::consts::TAU;
        let dt = t_end / steps as Real;
        for _ in 0..steps {
            s.predict(&mut p, dt);
            let (a, al) = force(&p);
            s.correct(&mut p, &a, &al, dt);
        }
        // Exact: x(t) = e^{−ct/2}(cos wt + c/(2w) sin wt), w = √(1 − c²/4).
        let w = (1.0 - c * c / 4.0).sqrt();
        let exact =
            (-c * t_end / 2.0).exp() * ((w * t_end).cos() + c / (2.0 * w) * (w * t_end).sin());
        (p.position[0].x - exact)
            .abs()
            .max((p.angle[0] - exact).abs())
    }

    #[test]
    fn orders_on_a_harmonic_oscillator() {
        // Measured: Verlet 2.0 damped (4.0 undamped, at a full period); Gear 4.2 undamped and
        // 2.0 with velocity-dependent forces, whose error is still ~200× below Verlet's.
        for (c, gear_order) in [(0.0, 4.0), (0.3, 2.0)] {
            for (kind, expected) in [
                (IntegratorKind::Verlet, 2.0),
                (IntegratorKind::Gear5, gear_order),
            ] {
                let e1 = oscillator_error(kind, 200, c);
                let e2 = oscillator_error(kind, 400, c);
                let order = (e1 / e2).log2();
                eprintln!("{kind} c = {c}: errors {e1:.3e} {e2:.3e}, order {order:.2}");
                assert!(order > expected - 0.3, "{kind} c = {c}: order {order:.2}");
            }
        }
    }
}
