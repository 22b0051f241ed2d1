//! The per-particle passes of a step, each one parallel loop over blocks of particles: the
//! prediction with the world vertices and the neighbour list's displacement test, and the
//! force sums with the accelerations (Eq. (3)) and the correction. Fusing what used to be six
//! loops into two means two waits for the threads a step instead of six.

use rayon::prelude::*;

use crate::math::{Isometry, cross};

use super::*;
use crate::dynamics::integrator::DofBlock;

/// Particles per parallel work item of the per-particle loops.
pub(super) const PARTICLE_CHUNK: usize = 256;

impl Engine {
    /// The prediction of the step (when `dt` is given), kept in `predicted`, and the world
    /// vertices of every particle, in parallel over blocks of particles; whether a particle
    /// moved too far for the neighbour list (its displacement test, made in the same pass).
    pub(super) fn predict_and_place(&mut self, dt: Option<Real>) -> bool {
        let Particles {
            position,
            angle,
            velocity,
            omega,
            shape,
            ..
        } = &mut self.particles;
        let (neighbours, radii) = (&self.neighbours, &self.radii);
        let (mut rest, offsets) = self.world.parts_mut();
        let mut blocks = Vec::with_capacity(position.len().div_ceil(PARTICLE_CHUNK));
        let dofs = DofBlock::split(position, angle, velocity, omega, PARTICLE_CHUNK);
        let integrators = self.integrator.blocks(PARTICLE_CHUNK);
        let predicted = self.predicted.chunks_mut(PARTICLE_CHUNK);
        for (((first, dof), integrator), predicted) in dofs.zip(integrators).zip(predicted) {
            let last = first + dof.position.len();
            let (vertices, tail) = rest.split_at_mut(offsets[last] - offsets[first]);
            rest = tail;
            blocks.push((first, dof, integrator, vertices, predicted));
        }
        blocks
            .into_par_iter()
            .map(|(first, mut dof, mut integrator, vertices, predicted)| {
                if let Some(dt) = dt {
                    integrator.predict(&mut dof, dt);
                }
                for (i, state) in predicted.iter_mut().enumerate() {
                    *state = Predicted {
                        position: dof.position[i],
                        velocity: dof.velocity[i],
                        omega: dof.omega[i],
                    };
                }
                let base = offsets[first];
                for (k, (x, a)) in dof.position.iter().zip(dof.angle.iter()).enumerate() {
                    let pose = Isometry::new(x.coords, *a);
                    let range = offsets[first + k] - base..offsets[first + k + 1] - base;
                    for (out, v) in vertices[range].iter_mut().zip(shape[first + k].vertices()) {
                        *out = pose * v;
                    }
                }
                let r = &radii[first..first + dof.position.len()];
                neighbours.moved_too_far_in(first, dof.position, dof.angle, r)
            })
            .reduce(|| false, |a, b| a || b)
    }

    /// The net force and torque on every particle (its contacts' forces in increasing pair
    /// order, the order of a serial sum over the sorted contacts, then its external loads in
    /// the order [`Loading::loads`] gave them, then its boundary damping), Eq. (3) solved for
    /// the accelerations, a = f / (λ² m) and α = τ / (λ² I), and the correction of the step
    /// when `correct` gives its dt: one parallel pass over blocks of particles, the same to the
    /// last bit for any thread count. The same pass leaves each particle's kinetic energies in
    /// `kinetic` for the ledger and returns the first particle (and quantity) whose state is
    /// not finite.
    pub(super) fn sum_and_correct(
        &mut self,
        correct: Option<Real>,
    ) -> Option<(usize, &'static str)> {
        let params = self.config.contact;
        let lambda2 = params.lambda * params.lambda;
        let boundary_damping = params.lambda * params.gamma;
        let Particles {
            position,
            angle,
            velocity,
            omega,
            mass,
            inertia,
            inv_mass,
            inv_inertia,
            ..
        } = &mut self.particles;
        let (pair_force, incidence, incidence_start) =
            (&self.pair_force, &self.incidence, &self.incidence_start);
        let (loads, loads_by_particle) = (&self.loads, &self.loads_by_particle);
        let damped = &self.damped_by_particle;
        let (mass, inertia) = (&*mass, &*inertia);
        let (inv_mass, inv_inertia) = (&*inv_mass, &*inv_inertia);
        let mut blocks = Vec::with_capacity(position.len().div_ceil(PARTICLE_CHUNK));
        let dofs = DofBlock::split(position, angle, velocity, omega, PARTICLE_CHUNK);
        let sums = self
            .force
            .chunks_mut(PARTICLE_CHUNK)
            .zip(self.torque.chunks_mut(PARTICLE_CHUNK))
            .zip(self.acc.chunks_mut(PARTICLE_CHUNK))
            .zip(self.alpha.chunks_mut(PARTICLE_CHUNK))
            .zip(self.kinetic.chunks_mut(PARTICLE_CHUNK));
        let integrators = self.integrator.blocks(PARTICLE_CHUNK);
        for (((first, dof), sums), integrator) in dofs.zip(sums).zip(integrators) {
            blocks.push((first, dof, sums, integrator));
        }
        blocks
            .into_par_iter()
            .map(
                |(first, mut dof, ((((force, torque), acc), alpha), kinetic), mut integrator)| {
                    let mut next_load = loads_by_particle
                        .partition_point(|&l| (loads[l as usize].particle as usize) < first);
                    let mut next_damped = damped.partition_point(|&k| (k as usize) < first);
                    for i in 0..force.len() {
                        let k = first + i;
                        let mut f = Vector::zeros();
                        let mut t = 0.0;
                        let range = incidence_start[k] as usize..incidence_start[k + 1] as usize;
                        for &e in &incidence[range] {
                            let Some(c) = &pair_force[(e >> 1) as usize] else {
                                continue;
                            };
                            if e & 1 == 0 {
                                f -= c.force;
                                t += c.torque_i;
                            } else {
                                f += c.force;
                                t += c.torque_j;
                            }
                        }
                        while let Some(l) = loads_by_particle
                            .get(next_load)
                            .map(|&l| &loads[l as usize])
                            .filter(|l| l.particle as usize == k)
                        {
                            let r = l.point - dof.position[i];
                            f += l.force;
                            t += cross(&r, &l.force);
                            next_load += 1;
                        }
                        while damped.get(next_damped).is_some_and(|&d| d as usize == k) {
                            f += -dof.velocity[i] * (boundary_damping * mass[k]);
                            next_damped += 1;
                        }
                        force[i] = f;
                        torque[i] = t;
                        acc[i] = f * (inv_mass[k] / lambda2);
                        alpha[i] = t * (inv_inertia[k] / lambda2);
                    }
                    if let Some(dt) = correct {
                        integrator.correct(&mut dof, acc, alpha, dt);
                    }
                    for (i, energies) in kinetic.iter_mut().enumerate() {
                        let k = first + i;
                        // Fixed particles hold +0, which leaves the ledger's sums (of terms ≥ +0,
                        // from +0) exactly as skipping them would.
                        *energies = if inv_mass[k] == 0.0 {
                            [0.0; 2]
                        } else {
                            [
                                0.5 * lambda2 * mass[k] * dof.velocity[i].norm_squared(),
                                0.5 * lambda2 * inertia[k] * dof.omega[i] * dof.omega[i],
                            ]
                        };
                    }
                    first_not_finite(&dof).map(|(i, quantity)| (first + i, quantity))
                },
            )
            .reduce(|| None, |a, b| a.or(b))
    }
}

/// The first particle of `dof` (its index in the block) whose position, angle, velocity or
/// angular velocity is not finite, and which of them (the first in that order).
fn first_not_finite(dof: &DofBlock<'_>) -> Option<(usize, &'static str)> {
    (0..dof.position.len()).find_map(|i| {
        if !(dof.position[i].x.is_finite() && dof.position[i].y.is_finite()) {
            Some((i, "position"))
        } else if !dof.angle[i].is_finite() {
            Some((i, "angle"))
        } else if !(dof.velocity[i].x.is_finite() && dof.velocity[i].y.is_finite()) {
            Some((i, "velocity"))
        } else if !dof.omega[i].is_finite() {
            Some((i, "angular velocity"))
        } else {
            None
        }
    })
}
