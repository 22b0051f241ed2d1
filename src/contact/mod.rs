//! Contacts between polygons: the broad phase (which pairs may touch), the contact law of
//! Eq. (4) with the tangential spring of Eq. (1), and the per-pair history it needs.

pub mod broad_phase;
pub mod law;

pub use broad_phase::NeighbourList;
