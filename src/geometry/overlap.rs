//! The overlap of two convex polygons in the world frame and the contact geometry derived from it
//! (Sec. II A, Fig. 1): area `a`, point of application (centroid of the overlap), crossing points
//! C1 and C2, contact frame (t̂, n̂), deformation length δ = a/|C1C2| and branch vectors.
//!
//! # Method
//! The boundary of the overlap polygon P = A ∩ B is the part of ∂A inside B plus the part of ∂B
//! inside A. Each edge of one polygon is clipped against the half-planes of the other
//! (Cyrus–Beck, every edge clipped against one line at a time, reusing the line's signed
//! distances to the vertices), and the pieces that survive are summed with Green's theorem into
//! the area and first moment of P. No polygon is constructed, nothing is allocated, and the cost
//! is 2·n·m signed distances for polygons of n and m vertices, with an early exit on the first
//! separating edge line.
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
//! - **One polygon inside the other**: there are no crossings and N_A → 0. The chord is floored
//!   at `1e-6 √a`, so δ stays finite (and huge: the engine's overlap bound stops such a run), and
//!   n̂ blends continuously into the direction between the two centroids as |N_A| falls below the
//!   floor. C1 = C2 = the contact point.
//! - **More than two crossings** (deep overlaps): t̂, n̂ and |S| come from N_A as above; C1 and C2
//!   are reported as the crossing points that lie farthest apart along t̂.
//! - **Edges shared up to round-off** (the Voronoi tiling, whose neighbours compute a common
//!   edge separately): vertices within 1e-13 (relative to the coordinates) of an edge line count
//!   as on it, so both sides classify the shared edge alike and the tiling has no contacts. If
//!   the pieces still fail to close into a loop, the area and centroid are taken from the
//!   clipped polygon A ∩ B instead, which is closed by construction.
//! - The contact point is clamped to the bounding box of P, which bounds the round-off of a
//!   centroid divided by a tiny area.

use crate::math::{Point, Real, Vector, cross, rot_ccw, rot_cw};

use super::polygon::{MAX_VERTICES, area_centroid};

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

/// Floor of the chord relative to √a, used only when one polygon (nearly) contains the other.
const CHORD_FLOOR: Real = 1e-6;
/// Distance from an edge line, relative to the coordinates' magnitude, below which a vertex
/// counts as on the line (a few hundred ulps of the coordinates).
const SNAP_DISTANCE: Real = 1e-13;
/// Relative mismatch of the pieces' chain (Σ (q − p) against Σ |q − p|) above which they are
/// taken not to close.
const CLOSURE: Real = 1e-9;
/// Overlaps with a ≤ this · |S|² are touching contacts and count as none.
const TOUCH_AREA: Real = 1e-12;

/// Distance from the other polygon's bounding box, relative to the coordinates' magnitude,
/// beyond which an edge is not clipped: 10⁴ snap distances, more than the snap reaches past a
/// vertex of interior angle θ (SNAP_DISTANCE / sin(θ/2)) for any θ above 2·10⁻⁴ rad.
const CULL_DISTANCE: Real = 1e4 * SNAP_DISTANCE;

/// The bounding box of a polygon and the same box loosened by [`CULL_DISTANCE`].
#[derive(Clone, Copy)]
struct Bounds {
    mins: Point,
    maxs: Point,
    cull_mins: Point,
    cull_maxs: Point,
}

impl Bounds {
    #[inline(always)]
    fn of(points: &[Point]) -> Self {
        let mut mins = points[0];
        let mut maxs = points[0];
        for p in &points[1..] {
            mins.x = if p.x < mins.x { p.x } else { mins.x };
            mins.y = if p.y < mins.y { p.y } else { mins.y };
            maxs.x = if p.x > maxs.x { p.x } else { maxs.x };
            maxs.y = if p.y > maxs.y { p.y } else { maxs.y };
        }
        // 1 + the largest coordinate magnitude bounds the `1 + |b0|∞` of every edge's snap.
        let scale = 1.0 + (-mins.x).max(-mins.y).max(maxs.x).max(maxs.y);
        let margin = Vector::new(CULL_DISTANCE * scale, CULL_DISTANCE * scale);
        Bounds {
            mins,
            maxs,
            cull_mins: mins - margin,
            cull_maxs: maxs + margin,
        }
    }

    /// Which sides of the loosened box `p` lies beyond, one bit per side.
    #[inline(always)]
    fn outcode(&self, p: &Point) -> u32 {
        u32::from(p.x < self.cull_mins.x)
            | u32::from(p.x > self.cull_maxs.x) << 1
            | u32::from(p.y < self.cull_mins.y) << 2
            | u32::from(p.y > self.cull_maxs.y) << 3
    }

    /// Whether `other`'s (tight) box lies beyond one side of this loosened box.
    #[inline(always)]
    fn excludes(&self, other: &Bounds) -> bool {
        other.maxs.x < self.cull_mins.x
            || other.mins.x > self.cull_maxs.x
            || other.maxs.y < self.cull_mins.y
            || other.mins.y > self.cull_maxs.y
    }
}

/// Bit i set: edge i of `sub` (from vertex i to i + 1) may meet the polygon bounded by `clip`,
/// i.e. its two ends do not lie beyond the same side of the loosened box.
#[inline(always)]
fn candidate_edges(sub: &[Point], clip: &Bounds) -> u32 {
    let first = clip.outcode(&sub[0]);
    let mut prev = first;
    let mut mask = 0;
    for (i, p) in sub.iter().enumerate().skip(1) {
        let code = clip.outcode(p);
        mask |= u32::from(prev & code == 0) << (i - 1);
        prev = code;
    }
    mask | u32::from(prev & first == 0) << (sub.len() - 1)
}

/// Parameter intervals [t_in, t_out] of the edges of one polygon that lie inside the other,
/// valid for the edges in `nonempty` (bit i for edge i).
struct EdgeIntervals {
    t_in: [Real; MAX_VERTICES],
    t_out: [Real; MAX_VERTICES],
    nonempty: u32,
}

impl EdgeIntervals {
    #[inline(always)]
    fn new() -> Self {
        EdgeIntervals {
            t_in: [0.0; MAX_VERTICES],
            t_out: [1.0; MAX_VERTICES],
            nonempty: 0,
        }
    }

    #[inline(always)]
    fn nonempty(&self, i: usize) -> bool {
        self.nonempty >> i & 1 != 0
    }
}

/// The signed distances (times |e|) of `p` and `q` from the line through `b0` along `e`, with a
/// vertex within round-off of the line put on it: edges that two polygons share up to the last
/// bit (the Voronoi tiling) must be classified the same way from both sides.
#[inline(always)]
fn snapped_distances(b0: Point, e: Vector, p: &Point, q: &Point) -> (Real, Real) {
    let c0 = cross(&e, &(p - b0));
    let c1 = cross(&e, &(q - b0));
    let scale = 1.0 + b0.x.abs().max(b0.y.abs());
    // Twice an upper bound of the snap distance, without the square root: a vertex farther than
    // this from the line is not snapped, which is nearly every vertex.
    let rough = 2.0 * SNAP_DISTANCE * scale * (e.x.abs() + e.y.abs());
    if c0.abs() > rough && c1.abs() > rough {
        return (c0, c1);
    }
    let snap = SNAP_DISTANCE * scale * e.norm();
    let snapped = |c: Real| if c.abs() <= snap { 0.0 } else { c };
    (snapped(c0), snapped(c1))
}

/// Clips the edge p → q against the half-planes of `clip` (counter-clockwise) and returns its
/// parameter interval inside, empty unless t_out > t_in. The lines are tried from `*start` on;
/// clipping stops as soon as the interval is empty (it can only shrink), and `*start` is left
/// at the line that emptied it, which is then tried first on the next edge (a separating line
/// empties every edge). `sub_is_first` decides collinear same-direction edges: kept for the
/// first polygon, dropped for the second, so that a shared segment of ∂P is counted once.
#[inline(always)]
fn clip_edge(
    p: &Point,
    q: &Point,
    clip: &[Point],
    sub_is_first: bool,
    start: &mut usize,
) -> (Real, Real) {
    const EMPTY: (Real, Real) = (1.0, 0.0);
    STATS[0].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let m = clip.len();
    let (mut t_in, mut t_out): (Real, Real) = (0.0, 1.0);
    let mut j = *start;
    for _ in 0..m {
        let next = if j + 1 == m { 0 } else { j + 1 };
        let b0 = clip[j];
        let e = clip[next] - b0;
        let (f0, f1) = snapped_distances(b0, e, p, q);
        STATS[1].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if f0 >= 0.0 {
            if f1 >= 0.0 {
                if f0 == 0.0 && f1 == 0.0 && !sub_is_first && (q - p).dot(&e) > 0.0 {
                    *start = j;
                    return EMPTY;
                }
                j = next;
                continue;
            }
            // Leaving: f0 ≥ 0 > f1, so f0 − f1 > 0 and t* = f0/(f0 − f1) ∈ [0, 1).
            t_out = t_out.min(f0 / (f0 - f1));
            STATS[2].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        } else {
            if f1 < 0.0 {
                *start = j;
                return EMPTY;
            }
            // Entering: f0 < 0 ≤ f1.
            t_in = t_in.max(f0 / (f0 - f1));
            STATS[2].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        if !(t_out > t_in) {
            *start = j;
            return EMPTY;
        }
        j = next;
    }
    (t_in, t_out)
}

/// Clips the edges of `sub` in `candidates` against the half-planes of `clip` (both
/// counter-clockwise); every other edge is outside.
#[inline(always)]
fn clip_edges(sub: &[Point], clip: &[Point], candidates: u32, sub_is_first: bool) -> EdgeIntervals {
    let mut iv = EdgeIntervals::new();
    let n = sub.len();
    let mut start = 0;
    let mut rest = candidates;
    while rest != 0 {
        let i = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        let q = &sub[if i + 1 == n { 0 } else { i + 1 }];
        let (t_in, t_out) = clip_edge(&sub[i], q, clip, sub_is_first, &mut start);
        if t_out > t_in {
            iv.t_in[i] = t_in;
            iv.t_out[i] = t_out;
            iv.nonempty |= 1 << i;
            STATS[3].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
    iv
}

/// Whether an edge line of `clip` has every vertex of `sub` outside (after the snap).
#[cold]
fn separated(sub: &[Point], clip: &[Point]) -> bool {
    let m = clip.len();
    (0..m).any(|j| {
        let b0 = clip[j];
        let e = clip[if j + 1 == m { 0 } else { j + 1 }] - b0;
        let snap = SNAP_DISTANCE * (1.0 + b0.x.abs().max(b0.y.abs())) * e.norm();
        sub.iter().all(|p| {
            let c = cross(&e, &(p - b0));
            let v = if c.abs() <= snap { 0.0 } else { c };
            !(v >= 0.0)
        })
    })
}

/// Running Green's-theorem sums over the pieces of ∂P, about a local origin.
struct BoundarySums {
    origin: Point,
    twice_area: Real,
    moment: Vector,
    mins: Point,
    maxs: Point,
    /// Σ (q − p) and Σ |q − p| over the pieces: a closed boundary sums to zero.
    chain: Vector,
    length: Real,
}

impl BoundarySums {
    #[inline(always)]
    fn add_piece(&mut self, p: Point, q: Point) {
        let u = p - self.origin;
        let v = q - self.origin;
        let w = cross(&u, &v);
        self.twice_area += w;
        self.moment += (u + v) * w;
        self.chain += v - u;
        self.length += (v - u).norm();
        for r in [p, q] {
            self.mins.x = self.mins.x.min(r.x);
            self.mins.y = self.mins.y.min(r.y);
            self.maxs.x = self.maxs.x.max(r.x);
            self.maxs.y = self.maxs.y.max(r.y);
        }
    }
}

/// The overlap of the convex polygons `a` and `b`, given by their world-frame vertices
/// (counter-clockwise) and the world positions of their centroids, or `None` when they do not
/// overlap (including touching only). Never returns non-finite values for finite input.
pub static STATS: [std::sync::atomic::AtomicUsize; 8] =
    [const { std::sync::atomic::AtomicUsize::new(0) }; 8];
pub fn overlap(a: &[Point], center_a: &Point, b: &[Point], center_b: &Point) -> Option<Overlap> {
    debug_assert!(a.len() >= 3 && a.len() <= MAX_VERTICES);
    debug_assert!(b.len() >= 3 && b.len() <= MAX_VERTICES);
    let bounds_a = Bounds::of(a);
    let bounds_b = Bounds::of(b);
    // Every edge of either polygon lies beyond a side of the other's box: no piece survives.
    if bounds_b.excludes(&bounds_a) && bounds_a.excludes(&bounds_b) {
        return None;
    }
    STATS[4].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    STATS[5].fetch_add(
        (a.len() + b.len()) as usize,
        std::sync::atomic::Ordering::Relaxed,
    );
    let in_b = clip_edges(a, b, candidate_edges(a, &bounds_b), true);
    let in_a = clip_edges(b, a, candidate_edges(b, &bounds_a), false);
    // A separating edge line empties every edge of the polygon it separates, so a separation
    // is possible only when one side has no piece; it must then be ruled out explicitly (a
    // piece of the other can survive by the snap alone).
    match (in_b.nonempty != 0, in_a.nonempty != 0) {
        (false, false) => return None,
        (true, false) if separated(b, a) => return None,
        (false, true) if separated(a, b) => return None,
        _ => {}
    }

    let n = a.len();
    let m = b.len();
    let origin = Point::from((center_a.coords + center_b.coords) * 0.5);
    let mut sums = BoundarySums {
        origin,
        twice_area: 0.0,
        moment: Vector::zeros(),
        mins: Point::new(Real::INFINITY, Real::INFINITY),
        maxs: Point::new(Real::NEG_INFINITY, Real::NEG_INFINITY),
        chain: Vector::zeros(),
        length: 0.0,
    };
    let mut normal_a = Vector::zeros();
    // Entry and exit points of the arcs of ∂A inside B.
    let mut n_cross = 0;
    let mut first_entry = None;
    let mut first_exit = None;
    let mut rest = in_b.nonempty;
    while rest != 0 {
        let i = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        let p0 = a[i];
        let e = a[if i + 1 == n { 0 } else { i + 1 }] - p0;
        let (t0, t1) = (in_b.t_in[i], in_b.t_out[i]);
        let p = p0 + e * t0;
        let q = p0 + e * t1;
        sums.add_piece(p, q);
        normal_a += rot_cw(&e) * (t1 - t0);
        let prev = if i == 0 { n - 1 } else { i - 1 };
        let next = if i + 1 == n { 0 } else { i + 1 };
        if t0 > 0.0 || !(in_b.nonempty(prev) && in_b.t_out[prev] == 1.0) {
            n_cross += 1;
            first_entry.get_or_insert(p);
        }
        if t1 < 1.0 || !(in_b.nonempty(next) && in_b.t_in[next] == 0.0) {
            n_cross += 1;
            first_exit.get_or_insert(q);
        }
    }
    let mut rest = in_a.nonempty;
    while rest != 0 {
        let i = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        let p0 = b[i];
        let e = b[if i + 1 == m { 0 } else { i + 1 }] - p0;
        sums.add_piece(p0 + e * in_a.t_in[i], p0 + e * in_a.t_out[i]);
    }

    if sums.chain.norm() > CLOSURE * sums.length {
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

    let (c1, c2) = match (n_cross, first_entry, first_exit) {
        (2, Some(entry), Some(exit)) => (entry, exit),
        (0, _, _) => (point, point),
        _ => extreme_crossings(a, &in_b, &tangent),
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

/// Replaces the boundary sums by those of the Sutherland–Hodgman polygon A ∩ B.
#[cold]
fn closed_polygon_sums(a: &[Point], b: &[Point], sums: &mut BoundarySums) {
    sums.twice_area = 0.0;
    sums.moment = Vector::zeros();
    sums.mins = Point::new(Real::INFINITY, Real::INFINITY);
    sums.maxs = Point::new(Real::NEG_INFINITY, Real::NEG_INFINITY);
    sums.chain = Vector::zeros();
    sums.length = 0.0;
    let poly = intersection_polygon(a, b);
    for k in 0..poly.len() {
        sums.add_piece(poly[k], poly[(k + 1) % poly.len()]);
    }
}

/// The crossing points of ∂A with ∂B that lie farthest apart along `tangent` (the rare case of
/// more than two crossings; recomputed here so that the common case stores none).
fn extreme_crossings(a: &[Point], in_b: &EdgeIntervals, tangent: &Vector) -> (Point, Point) {
    let n = a.len();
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

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> Vec<Point> {
        vec![
            Point::new(x0, y0),
            Point::new(x1, y0),
            Point::new(x1, y1),
            Point::new(x0, y1),
        ]
    }

    fn center(p: &[Point]) -> Point {
        area_centroid(p, p[0]).1
    }

    fn ov(a: &[Point], b: &[Point]) -> Option<Overlap> {
        overlap(a, &center(a), b, &center(b))
    }

    #[test]
    fn strip_between_two_squares() {
        // B (taller than A) overlaps A's right side by a vertical strip of width w.
        let w = 0.1;
        let a = rect(0.0, 0.0, 1.0, 1.0);
        let b = rect(1.0 - w, -0.5, 2.0 - w, 1.5);
        let o = ov(&a, &b).unwrap();
        assert!((o.area - w).abs() < 1e-14);
        assert!((o.chord - 1.0).abs() < 1e-14);
        assert!((o.delta - w).abs() < 1e-14);
        assert!((o.point - Point::new(1.0 - w / 2.0, 0.5)).norm() < 1e-14);
        assert_eq!(o.crossings, 2);
        assert!((o.c1 - Point::new(1.0 - w, 0.0)).norm() < 1e-14);
        assert!((o.c2 - Point::new(1.0 - w, 1.0)).norm() < 1e-14);
        assert!((o.normal - Vector::x()).norm() < 1e-14);
        assert!((o.tangent - Vector::y()).norm() < 1e-14);
        assert!((o.branch_a - Vector::new(0.5 - w / 2.0, 0.0)).norm() < 1e-14);
        assert!((o.branch_b - Vector::new(-0.5 + w / 2.0, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn corner_overlap_of_two_squares() {
        // B shifted up by s: the overlap is the rectangle [1-w, 1] x [s, 1], whose crossing
        // points are its opposite corners (1, s) and (1-w, 1), so S is its diagonal.
        let (w, s) = (0.1, 0.3);
        let a = rect(0.0, 0.0, 1.0, 1.0);
        let b = rect(1.0 - w, s, 2.0 - w, 1.0 + s);
        let o = ov(&a, &b).unwrap();
        let h = 1.0 - s;
        let diag = (w * w + h * h).sqrt();
        assert!((o.area - w * h).abs() < 1e-14);
        assert!((o.chord - diag).abs() < 1e-14);
        assert!((o.delta - w * h / diag).abs() < 1e-14);
        assert!((o.c1 - Point::new(1.0, s)).norm() < 1e-14);
        assert!((o.c2 - Point::new(1.0 - w, 1.0)).norm() < 1e-14);
        assert!((o.normal - Vector::new(h, w) / diag).norm() < 1e-14);
        assert!((o.point - Point::new(1.0 - w / 2.0, s + h / 2.0)).norm() < 1e-14);
    }

    #[test]
    fn collinear_edges_are_counted_once() {
        let a = rect(0.0, 0.0, 1.0, 1.0);
        let b = rect(0.5, 0.0, 1.5, 1.0);
        let o = ov(&a, &b).unwrap();
        assert!((o.area - 0.5).abs() < 1e-15);
        assert!((o.chord - 1.0).abs() < 1e-15);
        assert!((o.normal - Vector::x()).norm() < 1e-15);
        assert!((o.point - Point::new(0.75, 0.5)).norm() < 1e-15);
        let o2 = ov(&b, &a).unwrap();
        assert!((o2.area - 0.5).abs() < 1e-15);
        assert!((o2.normal + Vector::x()).norm() < 1e-15);
    }

    #[test]
    fn touching_is_no_contact() {
        let a = rect(0.0, 0.0, 1.0, 1.0);
        assert!(ov(&a, &rect(1.0, 0.2, 2.0, 1.2)).is_none());
        assert!(ov(&a, &rect(1.0, 1.0, 2.0, 2.0)).is_none());
        assert!(ov(&a, &rect(1.5, 0.0, 2.5, 1.0)).is_none());
    }

    #[test]
    fn containment_is_finite() {
        let a = rect(0.0, 0.0, 4.0, 4.0);
        let b = rect(1.0, 1.0, 2.0, 2.0);
        for (x, y) in [(&a, &b), (&b, &a)] {
            let o = ov(x, y).unwrap();
            assert!((o.area - 1.0).abs() < 1e-14);
            assert_eq!(o.crossings, 0);
            assert!(o.delta.is_finite() && o.delta > 1e3);
            assert!(o.normal.norm().is_finite() && (o.normal.norm() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn edges_shared_up_to_one_ulp_are_touching() {
        // Two cells of a tiling that computed their common edge separately: its upper end
        // differs by one ulp between the two.
        let y = 0.9221784961621328_f64;
        let a = vec![
            Point::new(5.042491818044777, 0.0),
            Point::new(5.577534180874665, 0.0),
            Point::new(6.04639110786805, y),
            Point::new(5.612322563525527, 1.1927997474906884),
            Point::new(5.324037203554408, 1.323754727303538),
        ];
        let b = vec![
            Point::new(5.577534180874665, 0.0),
            Point::new(6.77973719182883, 0.0),
            Point::new(6.7686861390070145, 0.9173553796885091),
            Point::new(6.04639110786805, y - f64::EPSILON / 2.0),
        ];
        assert!(ov(&a, &b).is_none(), "{:?}", ov(&a, &b));
        assert!(ov(&b, &a).is_none());
    }

    #[test]
    fn plus_sign_has_four_crossings() {
        let a = rect(-2.0, -0.5, 2.0, 0.5);
        let b = rect(-0.5, -2.0, 0.5, 2.0);
        let o = ov(&a, &b).unwrap();
        assert_eq!(o.crossings, 4);
        assert!((o.area - 1.0).abs() < 1e-14);
        assert!(o.delta.is_finite() && o.normal.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn diamond_pressed_on_flat_face() {
        // A unit square rotated 45° with its lower tip a depth d into the floor y < 0.
        let d = 0.05;
        let r = 0.5_f64.sqrt();
        let cy = r - d;
        let diamond = vec![
            Point::new(0.0, cy - r),
            Point::new(r, cy),
            Point::new(0.0, cy + r),
            Point::new(-r, cy),
        ];
        let floor = rect(-3.0, -3.0, 3.0, 0.0);
        let o = ov(&floor, &diamond).unwrap();
        assert!((o.area - d * d).abs() < 1e-14);
        assert!((o.chord - 2.0 * d).abs() < 1e-14);
        assert!((o.delta - d / 2.0).abs() < 1e-13);
        assert!((o.point - Point::new(0.0, -d / 3.0)).norm() < 1e-14);
        assert!((o.normal - Vector::y()).norm() < 1e-14);
        // ∂A (the floor's top edge) runs right to left: it enters the diamond at x = +d.
        assert!((o.c1 - Point::new(d, 0.0)).norm() < 1e-14);
        assert!((o.c2 - Point::new(-d, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn intersection_polygon_matches_kernel_area() {
        let a = rect(0.0, 0.0, 1.0, 1.0);
        let b = vec![
            Point::new(0.5, -0.2),
            Point::new(1.4, 0.3),
            Point::new(0.9, 1.2),
        ];
        let p = intersection_polygon(&a, &b);
        let (area, c) = area_centroid(&p, p[0]);
        let o = ov(&a, &b).unwrap();
        assert!((area - o.area).abs() < 1e-14);
        assert!((c - o.point).norm() < 1e-14);
    }
}
