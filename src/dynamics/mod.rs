//! Newton's equations of the polygons, Eq. (3) in its dimensionless form
//! λ² m ẍ = −Σ_c f^c − Σ_b (σ/k_n) f^b, integrated in time.

pub mod energy;
pub mod engine;
pub mod error;
pub mod integrator;
pub mod particles;
pub mod threads;
pub mod timings;

pub use energy::EnergyLedger;
pub use engine::{
    Contact, DEFAULT_STEPS_PER_PERIOD, Engine, EngineConfig, EngineSnapshot, LoadContext, Loading,
    PointLoad, Unloaded, stable_steps_per_period,
};
pub use error::{DynamicsError, SnapshotMismatch};
pub use integrator::{IntegratorKind, IntegratorState, UnknownIntegrator};
pub use particles::Particles;
pub use timings::StepTimings;
