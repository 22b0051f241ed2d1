//! The energy ledger: where the work done on the packing went.
//!
//! Energies are in the dimensionless units of Eq. (3) (force k_n ℓ0 times length ℓ0): kinetic
//! ½λ²(m v² + I ω²), elastic ½δ² per contact for the normal spring and ½ζξ² for the
//! tangential one. The overlap law is not the gradient of a potential (δ = a/|S| and n̂ both
//! change with the configuration), so ½δ² is the energy a linear spring with the same force
//! would hold, and the ledger does not close exactly: [`EnergyLedger::residual`] says by how
//! much. The ledger also keeps the work actually done against the elastic normal forces,
//! ∫ δ v_n dt ([`EnergyLedger::elastic_normal_work`]): ½δ² is that work for two flat faces
//! pressed together (δ is the depth), but half of it for a vertex pressed into a face (δ is half
//! the depth, the work δ²), so the difference is where the ledger's residual goes on a packing
//! (3.2 % of the elastic energy of the bundled biaxial scene, docs/membrane.md);
//! [`EnergyLedger::work_residual`] closes the books with it.

use crate::math::Real;

/// Running totals since the ledger started.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyLedger {
    /// Translational kinetic energy now.
    pub kinetic_translation: Real,
    /// Rotational kinetic energy now.
    pub kinetic_rotation: Real,
    /// Energy held by the normal springs now, Σ ½δ².
    pub elastic_normal: Real,
    /// Energy held by the tangential springs now, Σ ½ζξ².
    pub elastic_tangential: Real,
    /// Dissipated by the contact dashpots and the boundary damping, since the start.
    pub dissipated_viscous: Real,
    /// Dissipated by sliding at the Coulomb cap, since the start.
    pub dissipated_sliding: Real,
    /// Work of the external (membrane) forces, since the start.
    pub external_work: Real,
    /// Work done against the elastic normal forces δ n̂ of the contacts since the start,
    /// ∫ Σ_c δ v_n dt (v_n > 0 approach): what they hold, if they held what was put in.
    pub elastic_normal_work: Real,
    /// Kinetic plus elastic energy when the ledger started.
    pub initial: Real,
}

impl EnergyLedger {
    /// Kinetic energy now.
    pub fn kinetic(&self) -> Real {
        self.kinetic_translation + self.kinetic_rotation
    }

    /// Elastic energy now.
    pub fn elastic(&self) -> Real {
        self.elastic_normal + self.elastic_tangential
    }

    /// Kinetic plus elastic energy now.
    pub fn mechanical(&self) -> Real {
        self.kinetic() + self.elastic()
    }

    /// Energy dissipated so far.
    pub fn dissipated(&self) -> Real {
        self.dissipated_viscous + self.dissipated_sliding
    }

    /// How far the books are from balancing: (E now − E at start) + dissipated − external work.
    /// Zero for an exact integration of a potential force law.
    pub fn residual(&self) -> Real {
        self.mechanical() - self.initial + self.dissipated() - self.external_work
    }

    /// The residual with the normal springs holding the work done against them
    /// ([`elastic_normal_work`](Self::elastic_normal_work)) instead of ½δ², and with the energy
    /// at the start: what is left is the integration's error and the work of the tangential
    /// springs' rotation with the contact frame.
    pub fn work_residual(&self) -> Real {
        self.kinetic() + self.elastic_normal_work + self.elastic_tangential - self.initial
            + self.dissipated()
            - self.external_work
    }

    /// The scale against which the residual is judged: the largest of the energies involved.
    pub fn scale(&self) -> Real {
        self.mechanical()
            .max(self.initial)
            .max(self.dissipated())
            .max(self.external_work.abs())
    }

    /// The residual relative to [`scale`](Self::scale) (0 when nothing happened).
    pub fn relative_residual(&self) -> Real {
        let s = self.scale();
        if s > 0.0 { self.residual() / s } else { 0.0 }
    }
}
