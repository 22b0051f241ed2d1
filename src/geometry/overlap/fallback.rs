//! The kernel's rare cases, out of its hot path: the exact length of the pieces when the
//! closure test is undecided, the clipped polygon A ∩ B (Sutherland–Hodgman) for slivers and for
//! pieces that do not close, and the extreme crossings of a deep overlap.

use crate::geometry::{MAX_VERTICES, area_centroid};
use crate::math::{Point, Real, Vector, cross};

use super::boundary::{BoundarySums, EdgeIntervals};
use super::classify::Bounds;
use super::clip::{Candidates, Pieces, clip_edges, piece_ends};

/// Σ |q − p| over the pieces p → q of ∂P, in the order of the boundary sums, about `origin`.
#[cold]
#[inline(never)]
pub(super) fn piece_length(
    a: &[Point],
    b: &[Point],
    bounds_a: &Bounds,
    bounds_b: &Bounds,
    origin: Point,
) -> Real {
    struct Lengths {
        origin: Point,
        length: Real,
    }
    impl Pieces for Lengths {
        fn piece(&mut self, sub: &[Point], i: usize, t0: Real, t1: Real) {
            let (_, p, q) = piece_ends(sub, i, t0, t1);
            let (u, v) = (p - self.origin, q - self.origin);
            self.length += (v - u).norm();
        }
    }
    let mut lengths = Lengths {
        origin,
        length: 0.0,
    };
    let (ca, cb) = (Candidates::of(a, bounds_b), Candidates::of(b, bounds_a));
    clip_edges(a, b, bounds_b.rough_snap, ca, true, &mut lengths);
    clip_edges(b, a, bounds_a.rough_snap, cb, false, &mut lengths);
    lengths.length
}

/// The centroid of the clipped polygon A ∩ B about its first vertex, if it has an area.
#[cold]
pub(super) fn sliver_centroid(a: &[Point], b: &[Point]) -> Option<Point> {
    let poly = intersection_polygon(a, b);
    if poly.len() < 3 {
        return None;
    }
    let (area, c) = area_centroid(&poly, poly[0]);
    (area > 0.0 && c.x.is_finite() && c.y.is_finite()).then_some(c)
}

/// Replaces the boundary sums by those of the Sutherland–Hodgman polygon A ∩ B.
#[cold]
pub(super) fn closed_polygon_sums(a: &[Point], b: &[Point], sums: &mut BoundarySums) {
    sums.twice_area = 0.0;
    sums.moment = Vector::zeros();
    sums.mins = Point::new(Real::INFINITY, Real::INFINITY);
    sums.maxs = Point::new(Real::NEG_INFINITY, Real::NEG_INFINITY);
    sums.chain = Vector::zeros();
    sums.length_lo = 0.0;
    sums.length_hi = 0.0;
    let poly = intersection_polygon(a, b);
    for k in 0..poly.len() {
        sums.add_piece(poly[k], poly[(k + 1) % poly.len()]);
    }
}

/// The crossing points of ∂A with ∂B that lie farthest apart along `tangent` (the rare case of
/// more than two crossings; recomputed here so that the common case stores none).
#[cold]
pub(super) fn extreme_crossings(
    a: &[Point],
    b: &[Point],
    bounds_b: &Bounds,
    tangent: &Vector,
) -> (Point, Point) {
    let n = a.len();
    let mut in_b = EdgeIntervals {
        t_in: [0.0; MAX_VERTICES],
        t_out: [0.0; MAX_VERTICES],
        nonempty: 0,
    };
    let candidates = Candidates::of(a, bounds_b);
    clip_edges(a, b, bounds_b.rough_snap, candidates, true, &mut in_b);
    let mut lo: Option<Point> = None;
    let mut hi: Option<Point> = None;
    let mut consider = |p: Point| {
        let s = tangent.dot(&p.coords);
        if lo.is_none_or(|q| s < tangent.dot(&q.coords)) {
            lo = Some(p);
        }
        if hi.is_none_or(|q| s > tangent.dot(&q.coords)) {
            hi = Some(p);
        }
    };
    for i in 0..n {
        if !in_b.nonempty(i) {
            continue;
        }
        let prev = if i == 0 { n - 1 } else { i - 1 };
        let next = if i + 1 == n { 0 } else { i + 1 };
        let e = a[next] - a[i];
        if in_b.t_in[i] > 0.0 || !(in_b.nonempty(prev) && in_b.t_out[prev] == 1.0) {
            consider(a[i] + e * in_b.t_in[i]);
        }
        if in_b.t_out[i] < 1.0 || !(in_b.nonempty(next) && in_b.t_in[next] == 0.0) {
            consider(a[i] + e * in_b.t_out[i]);
        }
    }
    let lo = lo.expect("more than two crossings were counted");
    (lo, hi.unwrap_or(lo))
}

/// The overlap polygon A ∩ B itself (Sutherland–Hodgman), counter-clockwise; empty when the
/// polygons do not overlap. Meant for drawing and for checks: the contact kernel [`overlap`]
/// does not need it.
pub fn intersection_polygon(a: &[Point], b: &[Point]) -> Vec<Point> {
    let mut out: Vec<Point> = a.to_vec();
    let m = b.len();
    for j in 0..m {
        if out.is_empty() {
            break;
        }
        let b0 = b[j];
        let e = b[(j + 1) % m] - b0;
        let input = std::mem::take(&mut out);
        let k = input.len();
        for i in 0..k {
            let p = input[i];
            let q = input[(i + 1) % k];
            let fp = cross(&e, &(p - b0));
            let fq = cross(&e, &(q - b0));
            if fp >= 0.0 {
                out.push(p);
            }
            if (fp >= 0.0) != (fq >= 0.0) {
                let t = fp / (fp - fq);
                out.push(p + (q - p) * t);
            }
        }
    }
    if out.len() < 3 || area_centroid(&out, out[0]).0 <= 0.0 {
        out.clear();
    }
    out
}
