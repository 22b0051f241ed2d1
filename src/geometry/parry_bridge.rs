//! The one place where nalgebra points meet parry's glam-based types (parry2d-f64 ≥ 0.26).

use crate::math::Point;
use parry2d_f64::math::Vector as PVec;

/// nalgebra point → parry point.
#[inline]
pub fn to_parry(p: &Point) -> PVec {
    PVec::new(p.x, p.y)
}

/// parry point → nalgebra point.
#[inline]
pub fn from_parry(p: &PVec) -> Point {
    Point::new(p.x, p.y)
}

/// Convex hull of a point set, counter-clockwise (parry's implementation).
pub fn convex_hull(points: &[Point]) -> Vec<Point> {
    let pts: Vec<PVec> = points.iter().map(to_parry).collect();
    parry2d_f64::transformation::convex_hull(&pts)
        .iter()
        .map(from_parry)
        .collect()
}

/// Indices of the convex hull vertices of a point set, counter-clockwise (parry's implementation).
pub fn convex_hull_idx(points: &[Point]) -> Vec<usize> {
    let pts: Vec<PVec> = points.iter().map(to_parry).collect();
    parry2d_f64::transformation::convex_hull_idx(&pts)
}
