//! What is measured on a packing: the internal Love–Weber stress, coordination number, void
//! ratio and the unbalanced forces that decide whether it has relaxed.

use nalgebra::Matrix2;

use crate::contact::law::{ContactParameters, near_cap};
use crate::dynamics::{Contact, Particles, PointLoad};
use crate::math::{Real, Vector};

/// Love–Weber stress of the packing, compression positive:
/// σ = (1/A) [Σ_c f^c ⊗ (x_j − x_i) + Σ_b f^b ⊗ (x_p − r_b)],
/// f^c the force on j of contact (i, j), f^b a membrane load applied at r_b on particle p.
///
/// This is Σ_p Σ_{forces on p} ℓ ⊗ f over the particles (ℓ from the centroid to the point of
/// application), the mean of the particle stresses. The contact sum alone counts the stress
/// carried between centroids, which misses the boundary layer between the outer centroids and
/// the membrane (about ℓ0/H of the total: 10 % for a 10 × 10 sample); the membrane term adds it
/// back. When every particle is in force balance the two sides of Σ_p x_p ⊗ F_p = 0 make this
/// exactly (1/A) Σ_b r_b ⊗ (−f^b) = diag(σ3, σ1) for a closed membrane, so its deviation from
/// the applied stress measures how far the packing is from equilibrium.
pub fn love_stress(
    particles: &Particles,
    contacts: &[Contact],
    loads: &[PointLoad],
    area: Real,
) -> Matrix2<Real> {
    let mut s = Matrix2::zeros();
    for c in contacts {
        let d = particles.position[c.j as usize] - particles.position[c.i as usize];
        s += c.force.force * d.transpose();
    }
    for l in loads {
        let d = particles.position[l.particle as usize] - l.point;
        s += l.force * d.transpose();
    }
    s / area
}

/// Mean coordination number N = 2 C / n over all particles.
pub fn coordination(contacts: &[Contact], particles: usize) -> Real {
    if particles == 0 {
        return 0.0;
    }
    2.0 * contacts.len() as Real / particles as Real
}

/// Void ratio e = (A − A_solid)/A_solid with A the area inside the membrane and the solid area
/// the polygons' total minus what they share in overlaps (Sec. III A: e0 = 0 for the tiling).
pub fn void_ratio(particles: &Particles, contacts: &[Contact], area: Real) -> Real {
    let solid: Real =
        particles.mass.iter().sum::<Real>() - contacts.iter().map(|c| c.overlap.area).sum::<Real>();
    (area - solid) / solid
}

/// The relaxation measure of docs/design.md §3: the largest net force on a free particle relative to
/// the mean contact force magnitude (∞ without contacts).
pub fn unbalanced_force_ratio(
    particles: &Particles,
    net_force: &[Vector],
    contacts: &[Contact],
) -> Real {
    if contacts.is_empty() {
        return Real::INFINITY;
    }
    let mean = contacts.iter().map(|c| c.force.force.norm()).sum::<Real>() / contacts.len() as Real;
    let worst = (0..particles.len())
        .filter(|&k| !particles.is_fixed(k))
        .map(|k| net_force[k].norm())
        .fold(0.0, Real::max);
    worst / mean
}

/// How much of the packing's friction is mobilised: where the plasticity of an increment can
/// come from (Sec. III B).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Mobilization {
    /// Contacts whose spring slid at the Coulomb cap in the last step.
    pub sliding: usize,
    /// Contacts near the cap ([`near_cap`]): sliding, or with a friction margin 1 − ζ|ξ|/(μδ)
    /// below 10⁻⁴ (stuck at or just under the cap).
    pub near_cap: usize,
}

/// Counts the sliding and near-cap contacts.
pub fn mobilization(contacts: &[Contact], p: &ContactParameters) -> Mobilization {
    let mut m = Mobilization::default();
    for c in contacts {
        if c.force.sliding {
            m.sliding += 1;
        }
        if near_cap(c.force.sliding, c.overlap.delta, c.history.xi, p) {
            m.near_cap += 1;
        }
    }
    m
}
