//! The overlap of two convex polygons in the world frame and the contact geometry derived from it
//! (Sec. II A, Fig. 1): area `a`, point of application (centroid of the overlap), crossing points
//! C1 and C2, contact frame (t̂, n̂), deformation length δ = a/|C1C2| and branch vectors.
//!
//! # Method
//! The boundary of the overlap polygon P = A ∩ B is the part of ∂A inside B plus the part of ∂B
//! inside A. Each edge of one polygon is clipped against the half-planes of the other
//! (Cyrus–Beck: its parameter interval inside is [max t_in, min t_out] over the lines its ends
//! are on opposite sides of, with t = f0/(f0 − f1) from the signed distances of its ends, and
//! empty when both ends are outside one line), and the pieces that survive are summed with
//! Green's theorem into the area and first moment of P. No polygon is constructed and nothing
//! is allocated.
//!
//! Only the edges that can meet the other polygon are clipped: an edge whose two ends lie beyond
//! the same side of the other's bounding box, loosened by 10⁴ snap distances, is outside it (so
//! the snap rule below cannot reach it), and two polygons whose boxes are apart have no pieces
//! at all. In a contact between neighbours that leaves the two or three edges on either side of
//! the contact. Their ends, usually one run of up to four consecutive vertices, are classified
//! against every edge line of the other polygon together, which vectorizes, and the two
//! polygons' runs are clipped side by side so that their dependency chains overlap; each t is
//! computed only for the lines an edge actually crosses. A near miss is usually settled before
//! any of this by the edge line of B that A's centroid is farthest outside of: if every vertex
//! of A is outside it, it separates the polygons. A caller that knows the pair overlapped at its
//! last evaluation ([`PairHint::Overlapped`], the engine's persisting contacts) skips that test,
//! which settles few such pairs and costs about 14 % of an overlapping pair's time. The result
//! is the same, to the last bit, as clipping every edge against every line, with or without it.
//!
//! The contact frame comes from the same pieces. The integral of the outward normal of A over
//! ∂A ∩ B, `N_A = Σ rot_cw(piece)`, equals rot_cw(C2 − C1) when the boundaries cross twice
//! (the pieces form one arc from the entry point C1 to the exit point C2), so `|N_A| = |C1C2|`
//! and `N_A/|N_A|` is the n̂ of the paper, pointing from A into B with t̂ = rot_ccw(n̂) along
//! C1→C2. Because ∮∂P n ds = 0, `N_B = −N_A`: swapping the polygons flips the frame exactly.
//! `N_A` is a continuous function of the two poses, so the frame stays defined and continuous
//! when the boundaries cross more than twice.
//!
//! # Degenerate cases
//! - **Touching only** (a shared point or a shared edge with the polygons on opposite sides):
//!   the pieces cancel, `a` is at round-off level, and the result is *no contact*
//!   (`a ≤ 1e-12 |S|²`, i.e. δ below 10⁻¹² of the chord; the force there is that small anyway).
//! - **A vertex on an edge**: the vertex gives zero-length pieces, which contribute nothing; the
//!   result is the limit of the neighbouring non-degenerate configurations.
//! - **Parallel overlapping edges** (collinear edges, both polygons on the same side): the
//!   shared segment belongs to ∂P once. It is counted with A's edge and dropped from B's, so
//!   area, centroid and N_A are the limits of the slightly displaced configurations.
//! - **One polygon inside the other**, or any overlap whose chord is shorter than √a/4: the
//!   chord is floored at `√a/4`, so δ ≤ 4√a stays finite (the engine's overlap-area bound stops
//!   a run that gets there), and n̂ blends continuously into the direction between the two
//!   centroids as |N_A| falls below the floor. C1 = C2 = the contact point when there are no
//!   crossings. Contacts of the paper's range never reach the floor: a strip has |S| ≫ √a, and a
//!   vertex of opening angle β pressed into a face has |S| = 2√(tan(β/2)·a) ≥ √a/4 for β ≥ 1.8°.
//!   Without it a needle-shaped sliver between two nearly coincident edges (area 7e-14, N_A ≈ 0,
//!   seen on the unloaded tiling of seed 5) got δ = 0.26 and blew the run up.
//! - **More than two crossings** (deep overlaps): t̂, n̂ and |S| come from N_A as above; C1 and C2
//!   are reported as the crossing points that lie farthest apart along t̂.
//! - **Edges shared up to round-off** (the Voronoi tiling, whose neighbours compute a common
//!   edge separately): vertices within 1e-13 (relative to the coordinates) of an edge line count
//!   as on it, so both sides classify the shared edge alike and the tiling has no contacts. If
//!   the pieces still fail to close into a loop, the area and centroid are taken from the
//!   clipped polygon A ∩ B instead, which is closed by construction.
//! - The contact point is clamped to the bounding box of P, which bounds the round-off of a
//!   centroid divided by a tiny area.
//!
//! # Layout
//! This module is the kernel, [`overlap`], which puts the parts together: `classify` (the
//! boxes that cull edges, the snap to an edge line, the vertices' sides of the other polygon's
//! lines, the separating lines of near misses), `clip` (the Cyrus–Beck clip of the candidate
//! edges from that classification), `boundary` (what the pieces add up to: the Green's-theorem
//! sums, N_A and the crossings) and `fallback` (the rare cases, out of the hot path, and the
//! Sutherland–Hodgman polygon [`intersection_polygon`]). Its tolerances follow the geometry's
//! policy ([`Tolerance`](super::Tolerance)) on the coordinates' scale; its clip and
//! classification are its own, for speed ([`predicates`](super::predicates) says why).

mod boundary;
mod classify;
mod clip;
mod fallback;
#[cfg(test)]
mod tests;

pub use fallback::intersection_polygon;

use crate::math::{Point, Real, Vector, rot_ccw};

use super::polygon::MAX_VERTICES;
use boundary::{Boundary, BoundarySums, Crossings, OfA, OfB};
use classify::{Bounds, farthest_line_outside, separated, surely_separates};
use clip::{Candidates, Clipped, clip_both_runs, clip_edges};
use fallback::{closed_polygon_sums, extreme_crossings, piece_length, sliver_centroid};

/// The contact geometry of two overlapping convex polygons A (first) and B (second).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlap {
    /// Overlap area `a`.
    pub area: Real,
    /// Centroid of the overlap polygon: the point of application of the contact force.
    pub point: Point,
    /// First crossing point of the two boundaries: where ∂A, walked counter-clockwise, enters B.
    pub c1: Point,
    /// Second crossing point: where ∂A leaves B. `c2 − c1` is parallel to `tangent`.
    pub c2: Point,
    /// Number of points where the boundaries cross (2 in the regular case, 0 for containment).
    pub crossings: usize,
    /// |S| = |C1C2|, the length of the flattened contact surface.
    pub chord: Real,
    /// t̂ = S/|S|.
    pub tangent: Vector,
    /// n̂ ⊥ t̂, pointing from A into B.
    pub normal: Vector,
    /// Deformation length δ = a/|S|.
    pub delta: Real,
    /// Branch vector of A: from A's centroid to the contact point.
    pub branch_a: Vector,
    /// Branch vector of B: from B's centroid to the contact point.
    pub branch_b: Vector,
}

impl Default for Overlap {
    /// No overlap at the origin (a placeholder, e.g. for a contact restored from its history).
    fn default() -> Self {
        Overlap {
            area: 0.0,
            point: Point::origin(),
            c1: Point::origin(),
            c2: Point::origin(),
            crossings: 0,
            chord: 0.0,
            tangent: Vector::y(),
            normal: Vector::x(),
            delta: 0.0,
            branch_a: Vector::zeros(),
            branch_b: Vector::zeros(),
        }
    }
}

/// Floor of the chord relative to √a (containment and needle-shaped slivers, see the module doc).
const CHORD_FLOOR: Real = 0.25;
/// Relative mismatch of the pieces' chain (Σ (q − p) against Σ |q − p|) above which they are
/// taken not to close.
const CLOSURE: Real = 1e-9;
/// Overlaps with a ≤ this · |S|² are touching contacts and count as none.
const TOUCH_AREA: Real = 1e-12;

// Edges and lines are tracked in u32 bit masks.
const _: () = assert!(MAX_VERTICES <= 32);

/// What the caller knows of a pair before its overlap is computed. It decides which tests run
/// first, never the result: [`overlap_with`] returns the same bits for either.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairHint {
    /// Nothing: the near-miss test (the edge line of B that A's centroid is farthest outside
    /// of) runs first, since most candidate pairs that do not overlap are settled by it.
    Unknown,
    /// The pair overlapped at the last evaluation and most likely still does: the near-miss
    /// test, about 14 % of an overlapping pair's time, is skipped. A pair that has come apart is
    /// then found separated by the clip, which takes longer than the test would have.
    Overlapped,
}

/// The overlap of the convex polygons `a` and `b`, given by their world-frame vertices
/// (counter-clockwise) and the world positions of their centroids, or `None` when they do not
/// overlap (including touching only). Never returns non-finite values for finite input.
pub fn overlap(a: &[Point], center_a: &Point, b: &[Point], center_b: &Point) -> Option<Overlap> {
    overlap_with(a, center_a, b, center_b, PairHint::Unknown)
}

/// [`overlap`], with what the caller knows of the pair ([`PairHint`]); the result is the same
/// to the last bit whatever the hint.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN must fail the test
pub fn overlap_with(
    a: &[Point],
    center_a: &Point,
    b: &[Point],
    center_b: &Point,
    hint: PairHint,
) -> Option<Overlap> {
    debug_assert!(a.len() >= 3 && a.len() <= MAX_VERTICES);
    debug_assert!(b.len() >= 3 && b.len() <= MAX_VERTICES);
    let bounds_a = Bounds::of(a);
    let bounds_b = Bounds::of(b);
    // Every edge of either polygon lies beyond a side of the other's box: no piece survives.
    if bounds_b.excludes(&bounds_a) && bounds_a.excludes(&bounds_b) {
        return None;
    }
    // The near misses: most are separated by the edge line of B that A's centroid is farthest
    // outside of. The test is only a shortcut: a line with every vertex of A outside it by
    // more than the rough snap leaves no piece of A's edges inside B, and none of B's inside A,
    // so the clip below returns `None` for them too.
    if hint == PairHint::Unknown
        && let Some(j) = farthest_line_outside(center_a, b)
        && surely_separates(a, b, bounds_b.rough_snap, j)
    {
        return None;
    }

    let origin = Point::from((center_a.coords + center_b.coords) * 0.5);
    let mut boundary = Boundary {
        sums: BoundarySums {
            origin,
            twice_area: 0.0,
            moment: Vector::zeros(),
            mins: Point::new(Real::INFINITY, Real::INFINITY),
            maxs: Point::new(Real::NEG_INFINITY, Real::NEG_INFINITY),
            chain: Vector::zeros(),
            length_lo: 0.0,
            length_hi: 0.0,
        },
        normal_a: Vector::zeros(),
        // Entry and exit points of the arcs of ∂A inside B.
        crossings: Crossings::new(a.len()),
    };
    let candidates = (Candidates::of(a, &bounds_b), Candidates::of(b, &bounds_a));
    let (in_b, in_a) = match clip_both_runs(a, b, &bounds_a, &bounds_b, candidates, &mut boundary) {
        Some(clipped) => clipped,
        None => {
            let (ra, rb) = (bounds_b.rough_snap, bounds_a.rough_snap);
            let in_b = clip_edges(a, b, ra, candidates.0, true, &mut OfA(&mut boundary));
            if in_b == Clipped::Separated {
                return None;
            }
            (
                in_b,
                clip_edges(b, a, rb, candidates.1, false, &mut OfB(&mut boundary)),
            )
        }
    };
    let Boundary {
        mut sums,
        normal_a,
        mut crossings,
    } = boundary;
    // A separating edge line empties every edge of the polygon it separates, so a separation
    // is possible only when one side has no piece; it must then be ruled out explicitly (a
    // piece of the other can survive by the snap alone).
    match (in_b, in_a) {
        (Clipped::Separated, _) | (_, Clipped::Separated) => return None,
        (Clipped::Nothing, Clipped::Nothing) => return None,
        (Clipped::Pieces, Clipped::Nothing) if separated(b, a) => return None,
        (Clipped::Nothing, Clipped::Pieces) if separated(a, b) => return None,
        _ => {}
    }
    crossings.finish();
    let n_cross = crossings.count;

    // The closure test `|Σ (q − p)| > CLOSURE Σ |q − p|`, decided from the bounds on the
    // length when they suffice (the margins absorb their round-off and underflow).
    let chain = sums.chain.norm();
    let open = if chain <= CLOSURE * sums.length_lo * (1.0 - 1e-9) && sums.length_lo > 1e-140 {
        false
    } else if chain > CLOSURE * sums.length_hi * (1.0 + 1e-9) {
        true
    } else {
        chain > CLOSURE * piece_length(a, b, &bounds_a, &bounds_b, origin)
    };
    if open {
        // The pieces do not close: two nearly coincident edges were classified inconsistently
        // beyond what the snap absorbs. The clipped polygon is closed by construction.
        closed_polygon_sums(a, b, &mut sums);
    }
    let area = 0.5 * sums.twice_area;
    let chord_a = normal_a.norm();
    if !(area > TOUCH_AREA * chord_a * chord_a) {
        return None;
    }
    let mut point = origin + sums.moment / (3.0 * sums.twice_area);
    // The sums run about the midpoint of the centroids, a distance R from a sliver of size L:
    // its centroid then carries round-off ε R² L / a. For slivers the clipped polygon's
    // centroid, taken about its own first vertex, is well conditioned.
    let r2 = (sums.mins - origin)
        .norm_squared()
        .max((sums.maxs - origin).norm_squared());
    if area < SLIVER_AREA * r2 {
        point = sliver_centroid(a, b).unwrap_or(point);
    }
    point.x = point.x.clamp(sums.mins.x, sums.maxs.x);
    point.y = point.y.clamp(sums.mins.y, sums.maxs.y);

    let floor = CHORD_FLOOR * area.sqrt();
    let chord = chord_a.max(floor);
    let normal = if chord_a >= floor {
        normal_a / chord_a
    } else {
        let d = center_b - center_a;
        let d = if d.norm() > 0.0 {
            d / d.norm()
        } else {
            Vector::x()
        };
        let blended = normal_a + d * (floor - chord_a);
        let len = blended.norm();
        if len > 0.0 && len.is_finite() {
            blended / len
        } else {
            d
        }
    };
    let tangent = rot_ccw(&normal);

    let (c1, c2) = match (n_cross, crossings.first_entry, crossings.first_exit) {
        (2, Some(entry), Some(exit)) => (entry, exit),
        (0, _, _) => (point, point),
        _ => extreme_crossings(a, b, &bounds_b, &tangent),
    };

    Some(Overlap {
        area,
        point,
        c1,
        c2,
        crossings: n_cross,
        chord,
        tangent,
        normal,
        delta: area / chord,
        branch_a: point - center_a,
        branch_b: point - center_b,
    })
}

/// Overlaps with a below this · R² (R the distance of the overlap from the midpoint of the two
/// centroids) take their centroid from the clipped polygon (see [`overlap`]).
const SLIVER_AREA: Real = 1e-6;
