//! Why the engine stops a run, and why it refuses a snapshot.

use crate::dynamics::IntegratorKind;
use crate::math::Real;

/// Why a run was stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    #[error(
        "step {step} (t = {time:.6e}): {quantity} of particle {particle} is not finite; \
         likely cause: the time step is too large for k_n and the smallest mass — try \
         steps_per_period ≥ {suggest}"
    )]
    NonFinite {
        step: u64,
        time: Real,
        particle: usize,
        quantity: &'static str,
        suggest: Real,
    },
    #[error(
        "step {step} (t = {time:.6e}): overlap of particles {i} and {j} has area {area:.3e}, \
         {fraction:.3} of the smaller polygon (limit {limit}); likely cause: {cause}"
    )]
    OverlapTooLarge {
        step: u64,
        time: Real,
        i: u32,
        j: u32,
        area: Real,
        fraction: Real,
        limit: Real,
        cause: String,
    },
    #[error(
        "step {step} (t = {time:.6e}): energy grew by {residual:.3e} without external work \
         ({relative:.2} of the energy scale {scale:.3e}); likely cause: the time step is too \
         large for k_n and the smallest mass (particle {particle}) — try steps_per_period ≥ {suggest}"
    )]
    EnergyGrowth {
        step: u64,
        time: Real,
        residual: Real,
        relative: Real,
        scale: Real,
        particle: usize,
        suggest: Real,
    },
    #[error("step {step} (t = {time:.6e}): external loading failed: {message}")]
    Loading {
        step: u64,
        time: Real,
        message: String,
    },
}

/// Why [`Engine::restore`](super::Engine::restore) refuses a snapshot: it was taken from
/// another packing or with another integrator.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SnapshotMismatch {
    /// Lengths of the snapshot's positions, angles, velocities and angular velocities.
    #[error(
        "the checkpoint holds {lengths:?} particle values, the scene has {particles} particles"
    )]
    Particles {
        lengths: [usize; 4],
        particles: usize,
    },
    #[error("the checkpoint was taken with integrator {snapshot}, the scene uses {scene}")]
    Integrator {
        snapshot: IntegratorKind,
        scene: IntegratorKind,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_snapshot_says_what_differs_as_it_always_did() {
        let particles = SnapshotMismatch::Particles {
            lengths: [16, 16, 16, 16],
            particles: 25,
        };
        assert_eq!(
            particles.to_string(),
            "the checkpoint holds [16, 16, 16, 16] particle values, the scene has 25 particles"
        );
        let integrator = SnapshotMismatch::Integrator {
            snapshot: IntegratorKind::Gear5,
            scene: IntegratorKind::Verlet,
        };
        assert_eq!(
            integrator.to_string(),
            "the checkpoint was taken with integrator gear5, the scene uses verlet"
        );
    }
}
