//! From recorded messages back to the quantities the analysis works with: particle poses,
//! membrane material points, and strain increments between two recorded states.

use nalgebra::Matrix2;

use crate::math::{Isometry, Point, Real, Vector};
use crate::membrane::{MaterialPoint, material_displacement_gradient};
use crate::record::proto;

/// The poses (world from body) of a recorded particle state.
pub fn poses(p: &proto::Particles) -> Vec<Isometry> {
    p.x.iter()
        .zip(&p.y)
        .zip(&p.angle)
        .map(|((x, y), a)| Isometry::new(Vector::new(*x, *y), *a))
        .collect()
}

/// The material points of a recorded membrane (vertex k on particle `particle[k]` at
/// `body_x/y[k]` in its body frame).
pub fn material_points(m: &proto::Membrane) -> Vec<MaterialPoint> {
    m.particle
        .iter()
        .zip(m.body_x.iter().zip(&m.body_y))
        .map(|(p, (x, y))| MaterialPoint {
            particle: *p,
            body: Point::new(*x, *y),
        })
        .collect()
}

/// The average displacement gradient between two recorded particle states, on the material
/// points of `membrane` (docs/design.md §3); extension positive, as the engine reports it.
pub fn displacement_gradient(
    membrane: &proto::Membrane,
    from: &proto::Particles,
    to: &proto::Particles,
) -> Matrix2<Real> {
    material_displacement_gradient(&material_points(membrane), &poses(from), &poses(to))
}

/// The strain increment of Eq. (6) between two states, compression positive
/// (dε1 = −dH/H, dε3 = −dW/W): returns (dε1, dε3).
pub fn strain_increment(
    membrane: &proto::Membrane,
    from: &proto::Particles,
    to: &proto::Particles,
) -> (Real, Real) {
    let g = displacement_gradient(membrane, from, to);
    (-g[(1, 1)], -g[(0, 0)])
}

/// (dε_v, dε_γ) = (dε1 + dε3, dε1 − dε3), Eq. (6).
pub fn strain_vector(d_eps1: Real, d_eps3: Real) -> Vector {
    Vector::new(d_eps1 + d_eps3, d_eps1 - d_eps3)
}
