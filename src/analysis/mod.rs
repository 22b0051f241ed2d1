//! Everything computed from a recording (docs/design.md §1), never from the engine: the data path ends
//! here. [`replay`] turns recorded messages back into poses, material points and strain
//! increments; [`envelope`] derives the constitutive results of Sec. IV from a probe's
//! responses; [`probe`] builds those responses from a recording's `/probe` topic.

pub mod envelope;
pub mod fabric;
pub mod failure;
pub mod figures;
pub mod fit;
pub mod friction;
pub mod plot;
pub mod probe;
pub mod recording;
pub mod replay;
pub mod report;
pub mod state;
pub mod tables;
