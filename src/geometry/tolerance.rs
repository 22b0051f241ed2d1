//! The one tolerance policy of the geometry: a length tolerance is a relative tolerance times
//! the length scale of what is compared, `tol = eps × scale`, never an absolute length. The
//! scale is where the callers differ, and each says which it uses:
//!
//! - **the coordinates' magnitude**, `1 + |p|∞` ([`coordinate_scale`]): where round-off of the
//!   coordinates themselves must be absorbed, as in the overlap kernel, whose snap to an edge
//!   line (10⁻¹³, a few hundred ulps) must treat the two copies of an edge that neighbours of
//!   the Voronoi tiling computed separately alike, 1 cell or 2000 cells from the origin;
//! - **the polygons' size**, the mean bounding-box diagonal
//!   ([`PolygonsView::mean_size`](super::PolygonsView::mean_size)): where positions on polygons
//!   are compared, as in the membrane's contour walk (10⁻¹⁰ of it), so that a polygon far away
//!   does not widen it;
//! - **one polygon's size**, its bounding-box diagonal ([`Aabb::diagonal`](super::Aabb::diagonal)):
//!   where one polygon is cleaned of repeated and collinear vertices (10⁻¹²).
//!
//! The tolerance is computed as the one product `eps * scale`, and whatever multiplies it
//! afterwards (an edge length, for an unnormalised cross product) multiplies that product, so
//! that every caller's numbers are those it had before the policy was written down.

use crate::math::{Point, Real};

/// A relative tolerance `eps`: the length tolerance on a scale `s` is `eps × s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    eps: Real,
}

impl Tolerance {
    /// The tolerance of `eps` times the scale.
    pub const fn relative(eps: Real) -> Self {
        Tolerance { eps }
    }

    /// The relative tolerance `eps`.
    pub const fn eps(self) -> Real {
        self.eps
    }

    /// The length tolerance on the scale `scale`: `eps × scale`.
    #[inline(always)]
    pub fn at(self, scale: Real) -> Real {
        self.eps * scale
    }
}

/// The scale of a position's round-off: `1 + |p|∞`, which is 1 near the origin (an absolute
/// floor) and the coordinates' magnitude far from it.
#[inline(always)]
pub fn coordinate_scale(p: &Point) -> Real {
    1.0 + p.x.abs().max(p.y.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerance_is_eps_times_the_scale() {
        let t = Tolerance::relative(1e-10);
        assert_eq!(t.at(3.0), 1e-10 * 3.0);
        assert_eq!(t.eps(), 1e-10);
        assert_eq!(coordinate_scale(&Point::new(-7.0, 2.0)), 8.0);
        assert_eq!(coordinate_scale(&Point::origin()), 1.0);
    }
}
