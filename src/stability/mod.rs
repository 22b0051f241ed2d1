//! The stability matrix (issue 8): Table I parameters at their extremes and time steps around
//! the stability limit.
//!
//! Each case ([`cases`]) is a short stress-controlled biaxial run (isotropic compression, then
//! axial loading) with one parameter at an extreme. [`run::run_case`] runs it into a recording
//! and classifies it: equilibrium with the invariants met (every number finite, the Love stress
//! equal to the applied one within what the relaxation criterion guarantees, the energy ledger
//! balanced), or a stop with a clear message and a cleanly closed recording. [`limit`] measures
//! the stability limit of the time step for each integrator. `polypack stability` runs them all
//! and writes the report; `tests/stability_matrix.rs` runs the cells small enough for CI.

pub mod cases;
pub mod limit;
pub mod report;
pub mod run;

pub use cases::{Case, Expect, Spec, dt_cases, parameter_cases};
pub use limit::{DtLimit, LimitError, measure};
pub use run::{CaseResult, Outcome, StageCheck, run_case};
