//! polypack: quasistatic deformation of 2D packings of random convex (Voronoi) polygons under
//! stress-controlled membrane loading — the model and method of F. Alonso-Marroquin and
//! H. J. Herrmann, Phys. Rev. E 66, 021301 (2002).
//!
//! Data flows one way: scene → sample → engine (dynamics + contact + membrane, driven by a
//! protocol) → recorder → recording → analysis / viewer.

pub mod analysis;
pub mod contact;
pub mod csv_table;
pub mod dynamics;
pub mod geometry;
pub mod math;
pub mod membrane;
pub mod protocol;
pub mod record;
pub mod sample;
pub mod scene;
pub mod stability;
pub mod study;
pub mod tradeoff;
pub mod viz;

/// The types most users of the library need.
pub mod prelude {
    pub use crate::geometry::{ConvexPolygon, Overlap, overlap};
    pub use crate::math::{Isometry, Point, Real, Vector};
    pub use crate::sample::{Sample, SampleSpec};
}
