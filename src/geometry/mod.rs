//! Convex polygons and the overlap of two of them (Sec. II A, Fig. 1), the flat polygon arrays
//! the engine passes around, and the predicates and tolerance policy that every part of the
//! program that compares positions on polygons shares.

mod overlap;
pub mod parry_bridge;
mod polygon;
mod polygons;
pub mod predicates;
mod tolerance;

pub use overlap::{Overlap, PairHint, intersection_polygon, overlap, overlap_with};
pub use polygon::{Aabb, ConvexPolygon, MAX_VERTICES, area_centroid};
pub use polygons::{Polygons, PolygonsError, PolygonsView};
pub use tolerance::{Tolerance, coordinate_scale};

/// What can be wrong with a polygon handed to the geometry.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum GeometryError {
    #[error("a polygon needs at least 3 distinct vertices, got {0}")]
    TooFewVertices(usize),
    #[error("a polygon may have at most {max} vertices, got {0}", max = MAX_VERTICES)]
    TooManyVertices(usize),
    #[error("polygon vertices must run counter-clockwise with positive area (signed area {area})")]
    NotCounterClockwise { area: f64 },
    #[error("polygon is not strictly convex at vertex {vertex}")]
    NotConvex { vertex: usize },
}
