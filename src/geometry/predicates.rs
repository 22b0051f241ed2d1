//! Tests of points and segments against convex polygons (counter-clockwise, as everywhere), each
//! with its tolerance as a parameter ([`Tolerance`](super::Tolerance) says how callers choose it).
//!
//! The overlap kernel ([`overlap`](super::overlap())) has its own edge clipping and vertex
//! classification, because it must not pay for what these functions do per line: they
//! normalise each signed distance by the edge length (a square root and a division per line)
//! and grow the polygon by a distance, where the kernel compares unnormalised cross products
//! with a snap band of `eps × scale × |e|`, classifies all vertices against all lines at once
//! (bit masks, four vertices at a time) and computes a parameter `f0/(f0 − f1)` only for a line
//! an edge crosses. The two clips give different bits for the same segment, so neither can
//! stand in for the other without changing results; the separating-axis test
//! ([`separated_by_edge_of`]) is the one they share.

use crate::math::{Point, Real, Vector, cross};

/// Whether some edge line of the convex polygon `a` has every vertex of `b` strictly outside
/// it by more than its tolerance: the separating-axis test on the edge normals of `a`.
///
/// `band(p, e)` gives the tolerance of the edge line from `p` along `e`, as a bound on the
/// cross product `e × (q − p)` (a distance times |e|), or `None` to skip that edge. A vertex
/// within the band counts as on the line, not outside; a vertex whose cross product is NaN
/// counts as outside.
#[inline]
pub fn separated_by_edge_of(
    a: &[Point],
    b: &[Point],
    band: impl Fn(&Point, &Vector) -> Option<Real>,
) -> bool {
    let n = a.len();
    (0..n).any(|k| {
        let p = a[k];
        let e = a[if k + 1 == n { 0 } else { k + 1 }] - p;
        let Some(band) = band(&p, &e) else {
            return false;
        };
        !b.iter().any(|q| {
            let c = cross(&e, &(q - p));
            let snapped = if c.abs() <= band { 0.0 } else { c };
            snapped >= 0.0
        })
    })
}

/// Whether the convex polygons `a` and `b` touch or overlap within the distance `tol`: no edge
/// line of either has the other farther than `tol` outside it (separating-axis test).
/// Degenerate (zero-length) edges are skipped.
pub fn touch(a: &[Point], b: &[Point], tol: Real) -> bool {
    let band = |_: &Point, e: &Vector| {
        let len = e.norm();
        (len > 0.0).then_some(tol * len)
    };
    !separated_by_edge_of(a, b, band) && !separated_by_edge_of(b, a, band)
}

/// The parameter interval `[s_in, s_out] ⊂ [0, 1]` of the segment `a + s d` that lies inside the
/// convex polygon `q` grown by `tol` (Cyrus–Beck on the signed distances to its edge lines), or
/// `None` if they do not meet.
pub fn clip_segment(a: Point, d: Vector, q: &[Point], tol: Real) -> Option<(Real, Real)> {
    let n = q.len();
    let (mut lo, mut hi) = (0.0, 1.0);
    for k in 0..n {
        let p = q[k];
        let e = q[(k + 1) % n] - p;
        let len = e.norm();
        if len == 0.0 {
            continue;
        }
        // Signed distance (inside positive) of a + s d from the grown edge line: num + s·den.
        let num = cross(&e, &(a - p)) / len + tol;
        let den = cross(&e, &d) / len;
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let s = -num / den;
            if den > 0.0 {
                lo = Real::max(lo, s);
            } else {
                hi = Real::min(hi, s);
            }
        }
        if lo > hi {
            return None;
        }
    }
    Some((lo, hi))
}

/// How deep `p` lies inside the convex polygon `q`: the least signed distance to its edge lines
/// (negative outside).
pub fn depth_inside(q: &[Point], p: &Point) -> Real {
    let n = q.len();
    (0..n)
        .map(|k| {
            let e = q[(k + 1) % n] - q[k];
            cross(&e, &(p - q[k])) / e.norm()
        })
        .fold(Real::INFINITY, Real::min)
}

/// The point of the segment from `a` along `e` nearest to `x`, and its parameter in [0, 1]
/// (0 for a segment of zero length).
#[inline]
pub fn closest_on_segment(a: &Point, e: &Vector, x: &Point) -> (Real, Point) {
    let len2 = e.norm_squared();
    let t = if len2 > 0.0 {
        ((x - a).dot(e) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (t, a + e * t)
}

/// The winding number of the closed polygon `outline` (any, not only convex) about `p`: 0
/// outside, 1 inside a counter-clockwise outline.
pub fn winding_number(outline: &[Point], p: &Point) -> i32 {
    let n = outline.len();
    let mut w = 0;
    for k in 0..n {
        let (a, b) = (outline[k], outline[(k + 1) % n]);
        if a.y <= p.y {
            if b.y > p.y && cross(&(b - a), &(p - a)) > 0.0 {
                w += 1;
            }
        } else if b.y <= p.y && cross(&(b - a), &(p - a)) < 0.0 {
            w -= 1;
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The square [x, x + size] × [y, y + size].
    fn square(x: Real, y: Real, size: Real) -> [Point; 4] {
        [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
            .map(|(u, v)| Point::new(x + size * u, y + size * v))
    }

    #[test]
    fn clip_finds_the_interval_inside() {
        let q = square(1.0, -1.0, 2.0);
        let (lo, hi) = clip_segment(Point::new(0.0, 0.0), Vector::new(4.0, 0.0), &q, 0.0).unwrap();
        assert!((lo - 0.25).abs() < 1e-15 && (hi - 0.75).abs() < 1e-15);
        assert!(clip_segment(Point::new(0.0, 2.0), Vector::new(4.0, 0.0), &q, 0.0).is_none());
        // Along an edge of q: inside only with the tolerance.
        let (lo, hi) =
            clip_segment(Point::new(0.0, -1.0), Vector::new(4.0, 0.0), &q, 1e-12).unwrap();
        assert!((lo - 0.25).abs() < 1e-9 && (hi - 0.75).abs() < 1e-9);
    }

    #[test]
    fn touch_within_the_tolerance() {
        let a = square(0.0, 0.0, 1.0);
        // Sharing an edge, a corner, or a gap narrower than the tolerance: touching.
        assert!(touch(&a, &square(1.0, 0.5, 1.0), 0.0));
        assert!(touch(&a, &square(1.0, 1.0, 1.0), 0.0));
        assert!(touch(&a, &square(1.0 + 1e-12, 0.0, 1.0), 1e-10));
        assert!(!touch(&a, &square(1.0 + 1e-8, 0.0, 1.0), 1e-10));
        // Apart across an edge line of the second polygon only (x + y = 2.2).
        let tri = [
            Point::new(1.3, 0.9),
            Point::new(2.0, 2.0),
            Point::new(0.9, 1.3),
        ];
        assert!(!separated_by_edge_of(&a, &tri, |_, _| Some(0.0)));
        assert!(!touch(&a, &tri, 1e-10));
    }

    #[test]
    fn separation_counts_nan_as_outside_and_skips_edges_without_band() {
        let a = square(0.0, 0.0, 1.0);
        let nan = [Point::new(Real::NAN, 0.5); 3];
        assert!(separated_by_edge_of(&a, &nan, |_, _| Some(0.0)));
        assert!(!separated_by_edge_of(&a, &nan, |_, _| None));
        // On the line within the band: not outside.
        let on = square(1.0 + 1e-14, 0.0, 1.0);
        assert!(!separated_by_edge_of(&a, &on, |_, e| Some(
            1e-13 * e.norm()
        )));
        assert!(separated_by_edge_of(&a, &on, |_, _| Some(0.0)));
    }

    #[test]
    fn depth_closest_point_and_winding() {
        let q = square(0.0, 0.0, 2.0);
        assert_eq!(depth_inside(&q, &Point::new(0.5, 1.0)), 0.5);
        assert_eq!(depth_inside(&q, &Point::new(3.0, 1.0)), -1.0);
        let (t, x) = closest_on_segment(&q[0], &(q[1] - q[0]), &Point::new(1.5, -4.0));
        assert_eq!((t, x), (0.75, Point::new(1.5, 0.0)));
        let (t, _) = closest_on_segment(&q[0], &(q[1] - q[0]), &Point::new(9.0, 1.0));
        assert_eq!(t, 1.0);
        assert_eq!(
            closest_on_segment(&q[0], &Vector::zeros(), &q[2]),
            (0.0, q[0])
        );
        assert_eq!(winding_number(&q, &Point::new(1.0, 1.0)), 1);
        assert_eq!(winding_number(&q, &Point::new(3.0, 1.0)), 0);
        let mut cw = q;
        cw.reverse();
        assert_eq!(winding_number(&cw, &Point::new(1.0, 1.0)), -1);
    }
}
