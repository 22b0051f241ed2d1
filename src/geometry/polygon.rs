//! The convex polygon: vertices counter-clockwise in the body frame, whose origin is the centroid.

use crate::math::{Isometry, Point, Real, Vector, cross};

use super::{GeometryError, Tolerance};

/// Largest vertex count a polygon may have. Voronoi cells of the lattice sample have 3–10; the
/// overlap kernel keeps per-polygon scratch on the stack with this capacity.
pub const MAX_VERTICES: usize = 32;

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub mins: Point,
    pub maxs: Point,
}

impl Aabb {
    /// The smallest box holding every point (`points` must not be empty).
    pub fn from_points(points: &[Point]) -> Self {
        let mut mins = points[0];
        let mut maxs = points[0];
        for p in &points[1..] {
            mins.x = mins.x.min(p.x);
            mins.y = mins.y.min(p.y);
            maxs.x = maxs.x.max(p.x);
            maxs.y = maxs.y.max(p.y);
        }
        Aabb { mins, maxs }
    }

    /// Whether the two boxes share a point (touching counts).
    #[inline]
    pub fn intersects(&self, other: &Aabb) -> bool {
        self.mins.x <= other.maxs.x
            && other.mins.x <= self.maxs.x
            && self.mins.y <= other.maxs.y
            && other.mins.y <= self.maxs.y
    }

    /// The length of the diagonal: the polygon size that tolerances scale with
    /// ([`Tolerance`](super::Tolerance)).
    #[inline]
    pub fn diagonal(&self) -> Real {
        (self.maxs - self.mins).norm()
    }

    /// The box grown by `margin` on every side.
    pub fn loosened(&self, margin: Real) -> Self {
        let m = Vector::new(margin, margin);
        Aabb {
            mins: self.mins - m,
            maxs: self.maxs + m,
        }
    }
}

/// A convex polygon of density 1 in its body frame: the centroid is the origin and the vertices
/// run counter-clockwise. Invariants (checked by the constructor): 3 ≤ n ≤ [`MAX_VERTICES`],
/// strictly convex turn at every vertex, positive area.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvexPolygon {
    vertices: Vec<Point>,
    area: Real,
    inertia: Real,
    radius: Real,
}

/// Area and centroid of a closed polygon by the shoelace formula, computed about `origin` to keep
/// round-off proportional to the polygon's size rather than its distance from the world origin.
pub fn area_centroid(points: &[Point], origin: Point) -> (Real, Point) {
    let n = points.len();
    let mut twice_area = 0.0;
    let mut c = Vector::zeros();
    for i in 0..n {
        let p = points[i] - origin;
        let q = points[(i + 1) % n] - origin;
        let w = cross(&p, &q);
        twice_area += w;
        c += (p + q) * w;
    }
    let area = 0.5 * twice_area;
    (area, origin + c / (6.0 * area))
}

impl ConvexPolygon {
    /// Builds the polygon from vertices given counter-clockwise in world coordinates and returns
    /// it with the world position of its centroid (the body origin). Consecutive duplicate or
    /// collinear vertices are removed first (a Voronoi cell clipped to the box may have them).
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN must fail the test
    pub fn from_world_vertices(points: &[Point]) -> Result<(Self, Point), GeometryError> {
        let cleaned = remove_degenerate_vertices(points);
        let n = cleaned.len();
        if n < 3 {
            return Err(GeometryError::TooFewVertices(n));
        }
        if n > MAX_VERTICES {
            return Err(GeometryError::TooManyVertices(n));
        }
        let (area, centroid) = area_centroid(&cleaned, cleaned[0]);
        if !(area > 0.0) || !area.is_finite() {
            return Err(GeometryError::NotCounterClockwise { area });
        }
        for i in 0..n {
            let a = cleaned[i];
            let b = cleaned[(i + 1) % n];
            let c = cleaned[(i + 2) % n];
            if cross(&(b - a), &(c - b)) <= 0.0 {
                return Err(GeometryError::NotConvex {
                    vertex: (i + 1) % n,
                });
            }
        }
        let vertices: Vec<Point> = cleaned.iter().map(|p| Point::from(p - centroid)).collect();
        let inertia = polar_moment(&vertices);
        let radius = vertices
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, Real::max);
        Ok((
            ConvexPolygon {
                vertices,
                area,
                inertia,
                radius,
            },
            centroid,
        ))
    }

    /// Vertices in the body frame, counter-clockwise; their centroid is the origin.
    pub fn vertices(&self) -> &[Point] {
        &self.vertices
    }

    /// Area; for density 1 also the mass (in units of the mean cell mass m0 when cells have area 1).
    pub fn area(&self) -> Real {
        self.area
    }

    /// Mass at density 1.
    pub fn mass(&self) -> Real {
        self.area
    }

    /// Polar moment of inertia about the centroid at density 1.
    pub fn inertia(&self) -> Real {
        self.inertia
    }

    /// Distance from the centroid to the farthest vertex: a bound on the polygon's reach.
    pub fn radius(&self) -> Real {
        self.radius
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Always false: a polygon has at least three vertices.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Writes the world-frame vertices for the pose `world_from_body` into `out` (cleared first).
    pub fn world_vertices_into(&self, world_from_body: &Isometry, out: &mut Vec<Point>) {
        out.clear();
        out.extend(self.vertices.iter().map(|p| world_from_body * p));
    }

    /// The world-frame vertices for the pose `world_from_body`.
    pub fn world_vertices(&self, world_from_body: &Isometry) -> Vec<Point> {
        let mut out = Vec::with_capacity(self.vertices.len());
        self.world_vertices_into(world_from_body, &mut out);
        out
    }

    /// Bounding box in the world frame for the pose `world_from_body`.
    pub fn aabb(&self, world_from_body: &Isometry) -> Aabb {
        Aabb::from_points(&self.world_vertices(world_from_body))
    }
}

/// Polar moment of inertia about the origin of a counter-clockwise polygon at density 1:
/// Σ (p×q)(p·p + p·q + q·q)/12 over the edges p→q.
fn polar_moment(vertices: &[Point]) -> Real {
    let n = vertices.len();
    let mut j = 0.0;
    for i in 0..n {
        let p = vertices[i].coords;
        let q = vertices[(i + 1) % n].coords;
        j += cross(&p, &q) * (p.dot(&p) + p.dot(&q) + q.dot(&q));
    }
    j / 12.0
}

/// Distance, relative to the polygon's size (its bounding-box diagonal), within which a vertex
/// repeats its predecessor or lies on the segment between its neighbours.
const VERTEX_TOLERANCE: Tolerance = Tolerance::relative(1e-12);

/// Drops vertices that repeat their predecessor or lie on the segment between their neighbours
/// (within [`VERTEX_TOLERANCE`]), so that edges have a direction.
fn remove_degenerate_vertices(points: &[Point]) -> Vec<Point> {
    if points.len() < 3 {
        return points.to_vec();
    }
    let scale = Aabb::from_points(points).diagonal().max(Real::MIN_POSITIVE);
    let tol = VERTEX_TOLERANCE.at(scale);
    let mut pts: Vec<Point> = Vec::with_capacity(points.len());
    for p in points {
        if pts.last().is_none_or(|q| (p - q).norm() > tol) {
            pts.push(*p);
        }
    }
    while pts.len() > 1 && (pts[0] - pts[pts.len() - 1]).norm() <= tol {
        pts.pop();
    }
    // Remove collinear middles until none is left.
    let mut changed = true;
    while changed && pts.len() >= 3 {
        changed = false;
        let n = pts.len();
        for i in 0..n {
            let a = pts[(i + n - 1) % n];
            let b = pts[i];
            let c = pts[(i + 1) % n];
            let ab = b - a;
            let bc = c - b;
            if cross(&ab, &bc).abs() <= tol * (ab.norm() + bc.norm()) && ab.dot(&bc) > 0.0 {
                pts.remove(i);
                changed = true;
                break;
            }
        }
    }
    pts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(side: Real) -> Vec<Point> {
        vec![
            Point::new(0.0, 0.0),
            Point::new(side, 0.0),
            Point::new(side, side),
            Point::new(0.0, side),
        ]
    }

    #[test]
    fn square_area_centroid_inertia() {
        let (poly, c) = ConvexPolygon::from_world_vertices(&square(2.0)).unwrap();
        assert!((poly.area() - 4.0).abs() < 1e-14);
        assert!((c - Point::new(1.0, 1.0)).norm() < 1e-14);
        // J = m (a² + b²) / 12 for a rectangle a × b.
        assert!((poly.inertia() - 4.0 * 8.0 / 12.0).abs() < 1e-13);
        assert!((poly.radius() - 2f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn triangle_inertia_matches_closed_form() {
        // Right triangle legs a, b: J_centroid = m (a² + b²) / 18.
        let (a, b) = (3.0, 2.0);
        let pts = [Point::new(0.0, 0.0), Point::new(a, 0.0), Point::new(0.0, b)];
        let (poly, c) = ConvexPolygon::from_world_vertices(&pts).unwrap();
        let m = a * b / 2.0;
        assert!((poly.inertia() - m * (a * a + b * b) / 18.0).abs() < 1e-12);
        assert!((c - Point::new(1.0, 2.0 / 3.0)).norm() < 1e-14);
    }

    #[test]
    fn rejects_clockwise_nonconvex_and_degenerate() {
        let mut cw = square(1.0);
        cw.reverse();
        assert!(matches!(
            ConvexPolygon::from_world_vertices(&cw),
            Err(GeometryError::NotCounterClockwise { .. })
        ));
        let from = |xy: &[(Real, Real)]| {
            let points: Vec<Point> = xy.iter().map(|&(x, y)| Point::new(x, y)).collect();
            ConvexPolygon::from_world_vertices(&points)
        };
        let dart = from(&[(0.0, 0.0), (2.0, 0.0), (0.5, 0.5), (0.0, 2.0)]);
        assert!(matches!(dart, Err(GeometryError::NotConvex { .. })));
        assert!(from(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]).is_err());
    }

    #[test]
    fn collinear_and_repeated_vertices_are_dropped() {
        let pts = [
            Point::new(0.0, 0.0),
            Point::new(0.5, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 1.0),
        ];
        let (poly, _) = ConvexPolygon::from_world_vertices(&pts).unwrap();
        assert_eq!(poly.len(), 4);
    }

    #[test]
    fn world_transform_moves_centroid_and_keeps_shape() {
        let (poly, c) = ConvexPolygon::from_world_vertices(&square(1.0)).unwrap();
        let iso = Isometry::new(Vector::new(3.0, -1.0), 0.7);
        let w = poly.world_vertices(&iso);
        let (area, centroid) = area_centroid(&w, w[0]);
        assert!((area - 1.0).abs() < 1e-14);
        assert!((centroid - Point::new(3.0, -1.0)).norm() < 1e-14);
        assert!((c - Point::new(0.5, 0.5)).norm() < 1e-15);
        let bb = poly.aabb(&iso);
        assert!(bb.maxs.x - bb.mins.x <= 2f64.sqrt() + 1e-12);
    }
}
