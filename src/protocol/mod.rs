//! Stress paths: stages that ramp the applied stress over the loading time t0 and then relax
//! (Sec. III B), the membrane as the engine's loading, and what is measured on the way.

pub mod capture;
pub mod diagnostic;
pub mod execute;
pub mod failure;
pub mod loading;
pub mod measure;
pub mod probe;
pub mod ramp;
pub mod report;
pub mod runner;
pub mod stage;

pub use loading::MembraneLoading;
pub use runner::{
    Measurement, Observer, OnProgress, Progress, Run, RunError, RunSummary, StageCursor,
    StageOutcome, StageReport,
};
