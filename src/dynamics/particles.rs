//! Particle state as struct of arrays.

use crate::geometry::ConvexPolygon;
use crate::math::{Isometry, Point, Real, Vector};
use crate::sample::Sample;

/// The state of every polygon: pose, velocity, mass properties and shape, one array each.
/// A particle with inverse mass 0 is fixed (it takes part in contacts but does not move).
#[derive(Clone, Debug, PartialEq)]
pub struct Particles {
    /// Centroid positions.
    pub position: Vec<Point>,
    /// Orientation angles (body → world rotation).
    pub angle: Vec<Real>,
    /// Centroid velocities.
    pub velocity: Vec<Vector>,
    /// Angular velocities.
    pub omega: Vec<Real>,
    /// Masses at density 1 (the polygon areas).
    pub mass: Vec<Real>,
    /// Polar moments of inertia about the centroids.
    pub inertia: Vec<Real>,
    /// 1/mass, or 0 for a fixed particle.
    pub inv_mass: Vec<Real>,
    /// 1/inertia, or 0 for a fixed particle.
    pub inv_inertia: Vec<Real>,
    /// Shapes in the body frame.
    pub shape: Vec<ConvexPolygon>,
}

impl Particles {
    /// An empty set.
    pub fn new() -> Self {
        Particles {
            position: Vec::new(),
            angle: Vec::new(),
            velocity: Vec::new(),
            omega: Vec::new(),
            mass: Vec::new(),
            inertia: Vec::new(),
            inv_mass: Vec::new(),
            inv_inertia: Vec::new(),
            shape: Vec::new(),
        }
    }

    /// The particles of a generated sample, at rest.
    pub fn from_sample(sample: &Sample) -> Self {
        let mut p = Particles::new();
        for (shape, pos) in sample.polygons.iter().zip(&sample.positions) {
            p.push(shape.clone(), *pos, 0.0);
        }
        p
    }

    /// The smallest mass of a free particle (infinite when none is free): what limits the
    /// stable time step ([`super::stable_steps_per_period`]).
    pub fn smallest_mass(&self) -> Real {
        (0..self.len())
            .filter(|&k| !self.is_fixed(k))
            .map(|k| self.mass[k])
            .fold(Real::INFINITY, Real::min)
    }

    /// Adds a free particle at rest and returns its index.
    pub fn push(&mut self, shape: ConvexPolygon, position: Point, angle: Real) -> usize {
        let (m, j) = (shape.mass(), shape.inertia());
        self.position.push(position);
        self.angle.push(angle);
        self.velocity.push(Vector::zeros());
        self.omega.push(0.0);
        self.mass.push(m);
        self.inertia.push(j);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / j);
        self.shape.push(shape);
        self.position.len() - 1
    }

    /// Makes particle `k` immovable (infinite mass and inertia).
    pub fn fix(&mut self, k: usize) {
        self.inv_mass[k] = 0.0;
        self.inv_inertia[k] = 0.0;
        self.velocity[k] = Vector::zeros();
        self.omega[k] = 0.0;
    }

    /// Whether particle `k` is fixed.
    pub fn is_fixed(&self, k: usize) -> bool {
        self.inv_mass[k] == 0.0
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// The pose `world_from_body` of particle `k`.
    pub fn pose(&self, k: usize) -> Isometry {
        Isometry::new(self.position[k].coords, self.angle[k])
    }

    /// Total linear momentum Σ m v of the free particles.
    pub fn linear_momentum(&self) -> Vector {
        (0..self.len())
            .filter(|&k| !self.is_fixed(k))
            .map(|k| self.velocity[k] * self.mass[k])
            .sum()
    }

    /// Total angular momentum about the origin, Σ (x × m v + I ω), of the free particles.
    pub fn angular_momentum(&self) -> Real {
        (0..self.len())
            .filter(|&k| !self.is_fixed(k))
            .map(|k| {
                let p = self.position[k].coords;
                let mv = self.velocity[k] * self.mass[k];
                p.x * mv.y - p.y * mv.x + self.inertia[k] * self.omega[k]
            })
            .sum()
    }
}

impl Default for Particles {
    fn default() -> Self {
        Self::new()
    }
}
