//! The membrane over the boundary contour (Sec. II B, Fig. 3): the convex hull of the contour,
//! refined by the bending criterion of Åström et al.
//!
//! # The bending criterion, and how it is read
//! For consecutive membrane vertices m_i = b_i and m_{i+1} = b_j the paper takes, among the
//! contour points b_k between them, the one that *maximises* the bending angle
//! θ_b = ∠(b_k b_i, b_k b_j) and inserts it *when θ_b ≥ θ_th*, repeating until no point
//! qualifies. Read literally, θ_b is the angle at b_k between the directions to the two membrane
//! vertices ([`bending_angle`]):
//! - θ_b = π for a point on the chord m_i m_{i+1}: the membrane would touch it without bending;
//! - θ_b shrinks as b_k lies deeper inside the chord, and is near 0 at the bottom of a narrow
//!   fjord, where the membrane would have to fold back on itself.
//!
//! So the maximiser is the *flattest* point, and the threshold says how sharply the membrane may
//! bend to reach it. This literal reading has the two properties the paper states: θ_th = π
//! admits only points on the chords, so the membrane is the convex hull (Fig. 3, first panel);
//! lowering θ_th lets it follow ever deeper dents while still bridging the narrow fjords — which
//! is what the membrane is for (forces in the fjords open cracks, Sec. II B). The other candidate,
//! the turning angle π − θ_b maximised, would also give the hull at θ_th = π, but it would insert
//! the *deepest* fjord point first, the opposite of the paper's intent; it is not used.
//!
//! Lowering θ_th only adds points, exactly: the point chosen in a chord (the argmax; ties to the
//! one nearest the middle of the chord's run of contour points, then the first) does not depend
//! on θ_th — only whether it is inserted does — so the
//! recursion for a lower threshold extends the one for a higher threshold.
//!
//! # Tolerances
//! A contour point within the contour's tolerance of a chord has θ_b = π exactly, so at
//! θ_th = π every contour point lying on a hull edge (the straight faces of the Voronoi tiling)
//! is a membrane vertex, whatever round-off put it a hair inside or outside. The membrane is still
//! the convex hull as a polygon; its straight faces are split at every polygon vertex on them, so
//! each face's load goes to every polygon along it (A-type segments) instead of half of it to
//! each of the face's two end polygons. A point within the tolerance of a chord end is never
//! inserted (its angle is undefined, the segment would have zero length).

use std::f64::consts::PI;

use crate::geometry::parry_bridge::convex_hull_idx;
use crate::math::{Point, Real, cross};

/// The bending angle θ_b = ∠(b_k b_i, b_k b_j) at `b_k` between the directions to `b_i` and `b_j`,
/// in [0, π]: π on the segment b_i b_j, small at the bottom of a narrow fjord. NaN if `b_k`
/// coincides with `b_i` or `b_j`.
pub fn bending_angle(b_i: &Point, b_k: &Point, b_j: &Point) -> Real {
    let u = b_i - b_k;
    let v = b_j - b_k;
    if u.norm_squared() == 0.0 || v.norm_squared() == 0.0 {
        return Real::NAN;
    }
    cross(&u, &v).abs().atan2(u.dot(&v))
}

/// [`bending_angle`] with the tolerance `tol`: π within `tol` of the segment, `None` within `tol`
/// of an end.
fn bending_angle_tol(b_i: &Point, b_k: &Point, b_j: &Point, tol: Real) -> Option<Real> {
    let u = b_i - b_k;
    let v = b_j - b_k;
    if u.norm() <= tol || v.norm() <= tol {
        return None;
    }
    let chord = b_j - b_i;
    let len2 = chord.norm_squared();
    let t = if len2 > 0.0 {
        ((b_k - b_i).dot(&chord) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    if (b_i + chord * t - b_k).norm() <= tol {
        return Some(PI);
    }
    Some(cross(&u, &v).abs().atan2(u.dot(&v)))
}

/// Indices into `contour` (a closed contour, counter-clockwise, starting at its lowest point) of
/// the membrane vertices for the threshold `theta_th`: the convex hull (parry's, rotated to start
/// at the contour's first point) refined by the bending criterion (module documentation).
/// Strictly increasing, starting at 0. `tol` is the length below which points coincide (the
/// contour's tolerance). `None` if the contour has fewer than three points or no area.
pub fn membrane_vertices(contour: &[Point], theta_th: Real, tol: Real) -> Option<Vec<u32>> {
    let n = contour.len();
    if n < 3 {
        return None;
    }
    let spread = contour.iter().any(|p| (p - contour[0]).norm() > tol);
    if !spread {
        return None;
    }
    let mut hull: Vec<u32> = convex_hull_idx(contour)
        .into_iter()
        .map(|i| i as u32)
        .collect();
    // The first contour point is the lowest-leftmost one, an extreme point; it is added in case
    // round-off let parry pick a coincident neighbour instead. Sorting by contour index is the
    // rotation to start there: a simple closed curve visits its hull vertices in hull order.
    hull.push(0);
    hull.sort_unstable();
    hull.dedup();
    if hull.len() < 3 {
        return None;
    }

    let mut membrane = Vec::with_capacity(hull.len() * 4);
    let mut stack: Vec<(usize, usize)> = Vec::new();
    for (a, &i) in hull.iter().enumerate() {
        let j = hull.get(a + 1).map_or(n, |&j| j as usize);
        membrane.push(i);
        stack.push((i as usize, j));
        while let Some((i, j)) = stack.pop() {
            let (b_i, b_j) = (contour[i], contour[j % n]);
            // Ties (the collinear points of a straight face, all at π) go to the point nearest the
            // middle of the run, which keeps the recursion balanced: O(n log n) on a long face.
            let off_middle = |k: usize| (2 * k).abs_diff(i + j);
            let mut best: Option<(Real, usize)> = None;
            for (k, b_k) in contour.iter().enumerate().take(j).skip(i + 1) {
                if let Some(theta) = bending_angle_tol(&b_i, b_k, &b_j, tol)
                    && best.is_none_or(|(t, b)| {
                        theta > t || (theta == t && off_middle(k) < off_middle(b))
                    })
                {
                    best = Some((theta, k));
                }
            }
            if let Some((theta, k)) = best
                && theta >= theta_th
            {
                membrane.push(k as u32);
                stack.push((i, k));
                stack.push((k, j));
            }
        }
    }
    membrane.sort_unstable();
    if membrane.len() < 3 {
        return None;
    }
    Some(membrane)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square with a narrow fjord cut into its top, next to a shallow dent.
    fn fjord() -> Vec<Point> {
        [
            (0.0, 0.0),
            (4.0, 0.0),
            (4.0, 4.0),
            (3.0, 4.0),
            (2.5, 1.0), // bottom of the fjord
            (2.0, 3.9), // a tip just below the top edge
            (1.0, 4.0),
            (0.0, 4.0),
        ]
        .into_iter()
        .map(|(x, y)| Point::new(x, y))
        .collect()
    }

    #[test]
    fn bending_angle_is_pi_on_the_chord_and_small_in_a_fjord() {
        let (a, b) = (Point::new(0.0, 0.0), Point::new(2.0, 0.0));
        assert!((bending_angle(&a, &Point::new(1.0, 0.0), &b) - PI).abs() < 1e-15);
        assert!((bending_angle(&a, &Point::new(1.0, -1.0), &b) - PI / 2.0).abs() < 1e-15);
        assert!(bending_angle(&a, &Point::new(1.0, -100.0), &b) < 0.03);
        assert!(bending_angle(&a, &a, &b).is_nan());
    }

    #[test]
    fn pi_gives_the_hull_and_lower_thresholds_add_points() {
        let c = fjord();
        let hull = membrane_vertices(&c, PI, 1e-12).unwrap();
        // The corners, and (3, 4), (1, 4) on the top edge.
        assert_eq!(hull, vec![0, 1, 2, 3, 6, 7]);
        let mid = membrane_vertices(&c, PI / 4.0, 1e-12).unwrap();
        // The tip (2, 3.9) bends the membrane by 0.2 rad, the fjord bottom (2.5, 1) by far more.
        assert!(mid.contains(&5) && !mid.contains(&4), "{mid:?}");
        let all = membrane_vertices(&c, 0.0, 1e-12).unwrap();
        assert_eq!(all, (0..8).collect::<Vec<u32>>());
    }

    #[test]
    fn collinear_points_are_kept_at_pi() {
        let c: Vec<Point> = [(0.0, 0.0), (1.0, 1e-17), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
            .into_iter()
            .map(|(x, y)| Point::new(x, y))
            .collect();
        assert_eq!(
            membrane_vertices(&c, PI, 1e-12).unwrap(),
            vec![0, 1, 2, 3, 4]
        );
    }

    #[test]
    fn degenerate_contours_are_refused() {
        let p = Point::new(1.0, 1.0);
        assert!(membrane_vertices(&[p, p, p], PI, 1e-12).is_none());
        assert!(membrane_vertices(&[p, Point::new(2.0, 1.0)], PI, 1e-12).is_none());
    }
}
