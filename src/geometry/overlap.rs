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
//! of A is outside it, it separates the polygons. The result is the same, to the last bit, as
//! clipping every edge against every line.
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

// Edges and lines are tracked in u32 bit masks.
const _: () = assert!(MAX_VERTICES <= 32);

/// The bounding box of a polygon, the same box loosened by [`CULL_DISTANCE`], and a bound on
/// the snap distances of its edge lines. Coordinates as `[x, y]`, which vectorizes.
struct Bounds {
    mins: [Real; 2],
    maxs: [Real; 2],
    cull_mins: [Real; 2],
    cull_maxs: [Real; 2],
    /// At least twice `SNAP_DISTANCE (1 + |b0|∞) |e|` for every edge e from vertex b0
    /// (|e| ≤ |e_x| + |e_y| ≤ the box's width + height).
    rough_snap: Real,
}

impl Bounds {
    #[inline(always)]
    fn of(points: &[Point]) -> Self {
        let mut mins = [points[0].x, points[0].y];
        let mut maxs = mins;
        for p in &points[1..] {
            let p = [p.x, p.y];
            for k in 0..2 {
                mins[k] = if p[k] < mins[k] { p[k] } else { mins[k] };
                maxs[k] = if p[k] > maxs[k] { p[k] } else { maxs[k] };
            }
        }
        // 1 + the largest coordinate magnitude bounds the `1 + |b0|∞` of every edge's snap.
        let max = |x: Real, y: Real| if x > y { x } else { y };
        let scale = 1.0 + max(max(-mins[0], -mins[1]), max(maxs[0], maxs[1]));
        let margin = CULL_DISTANCE * scale;
        Bounds {
            mins,
            maxs,
            cull_mins: [mins[0] - margin, mins[1] - margin],
            cull_maxs: [maxs[0] + margin, maxs[1] + margin],
            rough_snap: 2.0 * SNAP_DISTANCE * scale * ((maxs[0] - mins[0]) + (maxs[1] - mins[1])),
        }
    }

    /// Whether `other`'s (tight) box lies beyond one side of this loosened box.
    #[inline(always)]
    fn excludes(&self, other: &Bounds) -> bool {
        other.maxs[0] < self.cull_mins[0]
            || other.mins[0] > self.cull_maxs[0]
            || other.maxs[1] < self.cull_mins[1]
            || other.mins[1] > self.cull_maxs[1]
    }
}

/// Bit i set: edge i of `sub` (from vertex i to i + 1) may meet the polygon bounded by `clip`,
/// i.e. its two ends do not lie beyond the same side of the loosened box.
#[inline(always)]
fn candidate_edges(sub: &[Point], clip: &Bounds) -> u32 {
    // Bit i of beyond[s]: vertex i lies beyond side s (shifted in from the last vertex).
    let mut beyond = [0u32; 4];
    for p in sub.iter().rev() {
        let sides = [
            p.x < clip.cull_mins[0],
            p.y < clip.cull_mins[1],
            clip.cull_maxs[0] < p.x,
            clip.cull_maxs[1] < p.y,
        ];
        for s in 0..4 {
            beyond[s] = beyond[s] << 1 | u32::from(sides[s]);
        }
    }
    let n = sub.len();
    let mut culled = 0;
    for side in beyond {
        culled |= side & (side >> 1 | side << (n - 1));
    }
    !culled & u32::MAX >> (32 - n)
}

/// The edge line j of `clip`: its start and direction.
#[inline(always)]
fn edge_line(clip: &[Point], j: usize) -> (Point, Vector) {
    let b0 = clip[j];
    (b0, clip[if j + 1 == clip.len() { 0 } else { j + 1 }] - b0)
}

/// The snap distance (times |e|) of the line through `b0` along `e`: a vertex within round-off
/// of an edge line is on it, so that edges two polygons share up to the last bit (the Voronoi
/// tiling) are classified the same way from both sides.
#[inline(always)]
fn snap_distance(b0: &Point, e: &Vector) -> Real {
    SNAP_DISTANCE * (1.0 + b0.x.abs().max(b0.y.abs())) * e.norm()
}

/// Where a vertex lies relative to the edge lines of the other polygon: bit j of `out` is set
/// when it is outside line j (from vertex j to j + 1), bit j of `on` when it is on it.
#[derive(Clone, Copy)]
struct Side {
    out: u32,
    on: u32,
}

/// Classifies four vertices against every edge line of `clip`, four at a time so that the
/// signed distances vectorize. Returns for each the lines it is outside of by more than
/// `rough` (which bounds every line's snap distance), and whether any of them lies within
/// `rough` of a line; if none does, these bits classify them exactly (none is on a line).
#[inline(always)]
fn classify4(v: &[Point; 4], clip: &[Point], rough: Real) -> ([u32; 4], bool) {
    let xs = [v[0].x, v[1].x, v[2].x, v[3].x];
    let ys = [v[0].y, v[1].y, v[2].y, v[3].y];
    let mut out = [0u32; 4];
    let mut near = [false; 4];
    // The lines are visited from the last to the first, each shifting in its bit, so that the
    // bit positions are constant.
    let mut line = |b0: &Point, b1: &Point| {
        let (ex, ey) = (b1.x - b0.x, b1.y - b0.y);
        for k in 0..4 {
            // cross(b1 − b0, v − b0), term by term.
            let c = ex * (ys[k] - b0.y) - ey * (xs[k] - b0.x);
            out[k] = out[k] << 1 | u32::from(c < -rough);
            near[k] |= c.abs() <= rough;
        }
    };
    let last = clip.len() - 1;
    line(&clip[last], &clip[0]);
    for w in clip.windows(2).rev() {
        line(&w[0], &w[1]);
    }
    (out, near.iter().any(|&x| x))
}

/// Classifies `v` against every edge line of `clip` with the exact snap distances.
#[cold]
#[inline(never)]
fn classify_exact(v: &Point, clip: &[Point]) -> Side {
    let mut side = Side { out: 0, on: 0 };
    for j in 0..clip.len() {
        let (b0, e) = edge_line(clip, j);
        let c = cross(&e, &(v - b0));
        if c.abs() <= snap_distance(&b0, &e) {
            side.on |= 1 << j;
        } else if c < 0.0 {
            side.out |= 1 << j;
        }
    }
    side
}

/// Clips the edge p → q, whose ends are classified by `sp` and `sq`, against the half-planes
/// of `clip` and returns its parameter interval inside, empty unless t_out > t_in.
/// `sub_is_first` decides collinear same-direction edges: kept for the first polygon, dropped
/// for the second, so that a shared segment of ∂P is counted once.
#[inline(always)]
fn clip_edge(
    p: &Point,
    q: &Point,
    sp: Side,
    sq: Side,
    clip: &[Point],
    sub_is_first: bool,
) -> (Real, Real) {
    const EMPTY: (Real, Real) = (1.0, 0.0);
    if sp.out & sq.out != 0 {
        // Both ends outside one line.
        return EMPTY;
    }
    if !sub_is_first {
        let mut collinear = sp.on & sq.on;
        while collinear != 0 {
            let j = collinear.trailing_zeros() as usize;
            collinear &= collinear - 1;
            if (q - p).dot(&edge_line(clip, j).1) > 0.0 {
                return EMPTY;
            }
        }
    }
    // Every other line has both ends inside or on it and does not clip.
    let (mut t_in, mut t_out): (Real, Real) = (0.0, 1.0);
    let mut crossed = sp.out | sq.out;
    while crossed != 0 {
        let j = crossed.trailing_zeros() as usize;
        crossed &= crossed - 1;
        let (b0, e) = edge_line(clip, j);
        let distance = |v: &Point, on: u32| {
            if on >> j & 1 != 0 {
                0.0
            } else {
                cross(&e, &(v - b0))
            }
        };
        let (f0, f1) = (distance(p, sp.on), distance(q, sq.on));
        // One end strictly outside, the other inside or on: f0 − f1 ≠ 0 and
        // t* = f0/(f0 − f1) ∈ [0, 1].
        let t = f0 / (f0 - f1);
        // t is finite and never −0 (a zero f0 is the snap's +0): plain comparisons are max
        // and min.
        if sp.out >> j & 1 != 0 {
            t_in = if t > t_in { t } else { t_in };
        } else {
            t_out = if t < t_out { t } else { t_out };
        }
    }
    (t_in, t_out)
}

/// [`clip_edge`] for ends that are on no line of `clip` (outside the lines `op` and `oq`).
#[inline(always)]
fn clip_edge_off_lines(p: &Point, q: &Point, op: u32, oq: u32, clip: &[Point]) -> (Real, Real) {
    if op & oq != 0 {
        return (1.0, 0.0);
    }
    // The lines p is outside of raise t_in, those q is outside of lower t_out (op and oq are
    // disjoint here; max and min do not depend on the order).
    let t_at = |j: usize| {
        let (b0, e) = edge_line(clip, j);
        let (f0, f1) = (cross(&e, &(p - b0)), cross(&e, &(q - b0)));
        f0 / (f0 - f1)
    };
    let mut t_in: Real = 0.0;
    let mut entering = op;
    while entering != 0 {
        let t = t_at(entering.trailing_zeros() as usize);
        entering &= entering - 1;
        t_in = if t > t_in { t } else { t_in };
    }
    let mut t_out: Real = 1.0;
    let mut leaving = oq;
    while leaving != 0 {
        let t = t_at(leaving.trailing_zeros() as usize);
        leaving &= leaving - 1;
        t_out = if t < t_out { t } else { t_out };
    }
    (t_in, t_out)
}

/// Clips the `len` ≤ 3 edges between the consecutive vertices `v` of `sub` (padded to four)
/// against the half-planes of `clip`, and narrows `common` to the lines both ends of every
/// edge are outside of.
#[inline(always)]
fn clip_window(
    v: &[Point; 4],
    len: usize,
    clip: &[Point],
    rough: Real,
    sub_is_first: bool,
    common: &mut u32,
) -> [(Real, Real); 3] {
    let (out, near) = classify4(v, clip, rough);
    let mut t = [(1.0, 0.0); 3];
    if !near {
        for k in 0..len {
            *common &= out[k] & out[k + 1];
            t[k] = clip_edge_off_lines(&v[k], &v[k + 1], out[k], out[k + 1], clip);
        }
    } else {
        let sides = [0, 1, 2, 3].map(|k| classify_exact(&v[k], clip));
        for k in 0..len {
            *common &= sides[k].out & sides[k + 1].out;
            t[k] = clip_edge(&v[k], &v[k + 1], sides[k], sides[k + 1], clip, sub_is_first);
        }
    }
    t
}

/// What clipping the edges of one polygon against the other found.
#[derive(Clone, Copy, PartialEq)]
enum Clipped {
    /// Some edges have pieces inside.
    Pieces,
    /// No edge has a piece inside.
    Nothing,
    /// An edge line of the other polygon has every vertex outside.
    Separated,
}

/// Receives the pieces of the edges of one polygon inside the other.
trait Pieces {
    /// Edge i of `sub` has the nonempty parameter interval [t_in, t_out] inside.
    fn piece(&mut self, sub: &[Point], i: usize, t_in: Real, t_out: Real);
}

/// The candidate edges of one polygon (bit i: edge i) and, when they form one run of at most
/// three edges (the common case), its first edge and length.
#[derive(Clone, Copy)]
struct Candidates {
    edges: u32,
    run: Option<(usize, usize)>,
}

impl Candidates {
    #[inline(always)]
    fn of(sub: &[Point], clip_bounds: &Bounds) -> Self {
        let edges = candidate_edges(sub, clip_bounds);
        let n = sub.len();
        // Edges whose predecessor is not a candidate: where the runs of candidates start.
        let starts = edges & !(edges << 1 | edges >> (n - 1));
        let s = if starts == 0 {
            0
        } else {
            starts.trailing_zeros() as usize
        };
        // The candidates rotated to start at edge s (u64: the shift may be 32).
        let rotated = (u64::from(edges) >> s | u64::from(edges) << (n - s)) as u32;
        let len = (!rotated).trailing_zeros() as usize;
        let single = starts != 0 && starts & (starts - 1) == 0 && len <= 3;
        Candidates {
            edges,
            run: if edges == 0 {
                Some((0, 0))
            } else if single {
                Some((s, len))
            } else {
                None
            },
        }
    }
}

/// The vertices i .. i + len (mod n, len ≤ 3) of `sub`, padded to four with the last.
#[inline(always)]
fn window(sub: &[Point], i: usize, len: usize) -> [Point; 4] {
    let n = sub.len();
    let wrap = |i: usize| if i >= n { i - n } else { i };
    [
        sub[i],
        sub[wrap(i + 1)],
        sub[wrap(i + 2.min(len))],
        sub[wrap(i + len)],
    ]
}

/// Hands the intervals `t` of the run of `len` edges from edge s of `sub` that are nonempty to
/// `pieces`, in increasing edge order (the part past the wrap to edge 0 first).
#[inline(always)]
fn emit_run(
    sub: &[Point],
    s: usize,
    len: usize,
    t: &[(Real, Real); 3],
    pieces: &mut impl Pieces,
) -> Clipped {
    let n = sub.len();
    let mut found = Clipped::Nothing;
    let mut emit = |i: usize, (t_in, t_out): (Real, Real)| {
        if t_out > t_in {
            pieces.piece(sub, i, t_in, t_out);
            found = Clipped::Pieces;
        }
    };
    let past = (n - s).min(len);
    for (k, &t) in t.iter().enumerate().take(len).skip(past) {
        emit(s + k - n, t);
    }
    for (k, &t) in t.iter().enumerate().take(past) {
        emit(s + k, t);
    }
    found
}

/// Whether the edges of `sub` clipped to nothing because a line that both ends of each are
/// outside of (`common`) has all of `sub` outside: it separates the polygons.
#[inline(always)]
fn separates(sub: &[Point], clip: &[Point], rough: Real, found: Clipped, common: u32) -> bool {
    found == Clipped::Nothing
        && common != 0
        && surely_outside_all(sub, clip, rough, common.trailing_zeros() as usize)
            == u32::MAX >> (32 - sub.len())
}

/// Clips the candidate edges of `sub` against the half-planes of `clip` (both
/// counter-clockwise) and hands the nonempty parameter intervals to `pieces` in increasing edge
/// order; every other edge is outside.
#[inline(always)]
fn clip_edges(
    sub: &[Point],
    clip: &[Point],
    rough: Real,
    candidates: Candidates,
    sub_is_first: bool,
    pieces: &mut impl Pieces,
) -> Clipped {
    if candidates.edges == 0 {
        return Clipped::Nothing;
    }
    // The lines that both ends of every clipped edge are outside of.
    let mut common = u32::MAX;
    let found = if let Some((s, len)) = candidates.run {
        let v = window(sub, s, len);
        let t = clip_window(&v, len, clip, rough, sub_is_first, &mut common);
        emit_run(sub, s, len, &t, pieces)
    } else {
        let mut found = Clipped::Nothing;
        let mut rest = candidates.edges;
        while rest != 0 {
            // A run of up to three consecutive candidate edges, i0 .. i0 + len (not wrapping).
            let i0 = rest.trailing_zeros() as usize;
            let len = (!(rest >> i0)).trailing_zeros().min(3) as usize;
            rest &= !(((1 << len) - 1) << i0);
            let v = window(sub, i0, len);
            let t = clip_window(&v, len, clip, rough, sub_is_first, &mut common);
            for (k, &(t_in, t_out)) in t.iter().enumerate().take(len) {
                if t_out > t_in {
                    pieces.piece(sub, i0 + k, t_in, t_out);
                    found = Clipped::Pieces;
                }
            }
        }
        found
    };
    // A line that both ends of every clipped edge are outside of empties them all, and if it
    // has all of `sub` outside it separates the polygons (the near misses): the other polygon
    // need not be clipped.
    if separates(sub, clip, rough, found, common) {
        Clipped::Separated
    } else {
        found
    }
}

/// Both passes at once for the common case, one run of at most three candidate edges on each
/// side, interleaved so that their dependency chains overlap. `None` (and nothing handed to
/// `boundary`) when a side is not such a run or has a vertex within the rough snap of a line.
#[inline(always)]
fn clip_both_runs(
    a: &[Point],
    b: &[Point],
    bounds_a: &Bounds,
    bounds_b: &Bounds,
    (ca, cb): (Candidates, Candidates),
    boundary: &mut Boundary,
) -> Option<(Clipped, Clipped)> {
    let ((sa, la), (sb, lb)) = (ca.run?, cb.run?);
    let (va, vb) = (window(a, sa, la), window(b, sb, lb));
    let (ra, rb) = (bounds_b.rough_snap, bounds_a.rough_snap);
    let (oa, near_a) = if la > 0 {
        classify4(&va, b, ra)
    } else {
        ([0; 4], false)
    };
    let (ob, near_b) = if lb > 0 {
        classify4(&vb, a, rb)
    } else {
        ([0; 4], false)
    };
    if near_a || near_b {
        return None;
    }
    let (mut ta, mut tb) = ([(1.0, 0.0); 3], [(1.0, 0.0); 3]);
    let (mut common_a, mut common_b) = (u32::MAX, u32::MAX);
    for k in 0..3 {
        if k < la {
            common_a &= oa[k] & oa[k + 1];
            ta[k] = clip_edge_off_lines(&va[k], &va[k + 1], oa[k], oa[k + 1], b);
        }
        if k < lb {
            common_b &= ob[k] & ob[k + 1];
            tb[k] = clip_edge_off_lines(&vb[k], &vb[k + 1], ob[k], ob[k + 1], a);
        }
    }
    let found = |t: &[(Real, Real); 3]| {
        if t.iter().any(|&(t_in, t_out)| t_out > t_in) {
            Clipped::Pieces
        } else {
            Clipped::Nothing
        }
    };
    let (found_a, found_b) = (found(&ta), found(&tb));
    let in_b = if la > 0 && separates(a, b, ra, found_a, common_a) {
        Clipped::Separated
    } else {
        found_a
    };
    let in_a = if lb > 0 && separates(b, a, rb, found_b, common_b) {
        Clipped::Separated
    } else {
        found_b
    };
    if in_b != Clipped::Separated && in_a != Clipped::Separated {
        emit_run_of_a(&va, a.len() - sa, la, &ta, boundary);
        emit_run_of_b(&vb, b.len() - sb, lb, &tb, &mut boundary.sums);
    }
    Some((in_b, in_a))
}

/// The position in a run of `len` edges of its `o`-th edge in increasing edge order, when the
/// first `past` edges of the run come before the wrap to edge 0.
#[inline(always)]
fn run_position(o: usize, past: usize, len: usize) -> usize {
    if o + past < len {
        o + past
    } else {
        o + past - len
    }
}

/// [`emit_run`] into [`OfA`] for a single run, the edges s .. s + len (`to_wrap` = n − s of
/// them before the wrap) between the window vertices `v` with intervals `t`, and the crossings
/// counted directly: the edges before and after the run are empty, so a piece starts at an
/// entry unless it starts at its edge's start and the previous edge of the run ends there
/// (likewise for exits), and the first entry and exit are those of the lowest edges.
#[inline(always)]
fn emit_run_of_a(
    v: &[Point; 4],
    to_wrap: usize,
    len: usize,
    t: &[(Real, Real); 3],
    boundary: &mut Boundary,
) {
    let past = to_wrap.min(len);
    let nonempty = |k: usize| t[k].1 > t[k].0;
    let mut count = 0;
    let (mut first_entry, mut first_exit) = (None, None);
    for o in 0..len {
        let k = run_position(o, past, len);
        let (t0, t1) = t[k];
        if !(t1 > t0) {
            continue;
        }
        let e = v[k + 1] - v[k];
        let p = v[k] + e * t0;
        let q = v[k] + e * t1;
        boundary.sums.add_piece(p, q);
        boundary.normal_a += rot_cw(&e) * (t1 - t0);
        if t0 > 0.0 || !(k > 0 && nonempty(k - 1) && t[k - 1].1 == 1.0) {
            count += 1;
            first_entry.get_or_insert(p);
        }
        if t1 < 1.0 || !(k + 1 < len && nonempty(k + 1) && t[k + 1].0 == 0.0) {
            count += 1;
            first_exit.get_or_insert(q);
        }
    }
    let crossings = &mut boundary.crossings;
    crossings.count = count;
    crossings.first_entry = first_entry;
    crossings.first_exit = first_exit;
}

/// [`emit_run`] into [`OfB`] for a single run (see [`emit_run_of_a`]).
#[inline(always)]
fn emit_run_of_b(
    v: &[Point; 4],
    to_wrap: usize,
    len: usize,
    t: &[(Real, Real); 3],
    sums: &mut BoundarySums,
) {
    let past = to_wrap.min(len);
    for o in 0..len {
        let k = run_position(o, past, len);
        let (t0, t1) = t[k];
        if t1 > t0 {
            let e = v[k + 1] - v[k];
            sums.add_piece(v[k] + e * t0, v[k] + e * t1);
        }
    }
}

/// Bit i set: vertex i of `sub` is surely outside edge line j of `clip`.
#[inline(always)]
fn surely_outside_all(sub: &[Point], clip: &[Point], rough: Real, j: usize) -> u32 {
    let (b0, e) = edge_line(clip, j);
    let mut out = 0;
    for (i, v) in sub.iter().enumerate() {
        out |= u32::from(cross(&e, &(v - b0)) < -rough) << i;
    }
    out
}

/// The edge line of `clip` that the point `c` lies farthest outside of, if any: for a near
/// miss, usually a separating line.
#[inline(always)]
fn farthest_line_outside(c: &Point, clip: &[Point]) -> Option<usize> {
    // The largest distance d/|e| outside, compared as d²/|e|² by cross-multiplying.
    let (mut best, mut best_d2, mut best_e2) = (None, 0.0, 1.0);
    let mut consider = |j: usize, b0: &Point, b1: &Point| {
        let e = b1 - b0;
        let d = cross(&e, &(c - b0));
        let (d2, e2) = (d * d, e.norm_squared());
        if d < 0.0 && d2 * best_e2 > best_d2 * e2 {
            (best, best_d2, best_e2) = (Some(j), d2, e2);
        }
    };
    for (j, w) in clip.windows(2).enumerate() {
        consider(j, &w[0], &w[1]);
    }
    let last = clip.len() - 1;
    consider(last, &clip[last], &clip[0]);
    best
}

/// Whether every vertex of `sub` is outside edge line j of `clip` by more than `rough` (so
/// surely outside after the snap): the line separates the polygons.
#[inline(always)]
fn surely_separates(sub: &[Point], clip: &[Point], rough: Real, j: usize) -> bool {
    let (b0, e) = edge_line(clip, j);
    let mut highest = Real::NEG_INFINITY;
    for v in sub {
        let c = cross(&e, &(v - b0));
        highest = if c > highest { c } else { highest };
    }
    highest < -rough
}

/// Whether an edge line of `clip` has every vertex of `sub` outside (after the snap).
#[cold]
fn separated(sub: &[Point], clip: &[Point]) -> bool {
    let m = clip.len();
    (0..m).any(|j| {
        let (b0, e) = edge_line(clip, j);
        let snap = snap_distance(&b0, &e);
        !sub.iter().any(|p| {
            let c = cross(&e, &(p - b0));
            let v = if c.abs() <= snap { 0.0 } else { c };
            v >= 0.0
        })
    })
}

/// Parameter intervals [t_in, t_out] of the edges of one polygon that lie inside the other.
struct EdgeIntervals {
    t_in: [Real; MAX_VERTICES],
    t_out: [Real; MAX_VERTICES],
    nonempty: u32,
}

impl EdgeIntervals {
    #[inline(always)]
    fn nonempty(&self, i: usize) -> bool {
        self.nonempty >> i & 1 != 0
    }
}

/// Running Green's-theorem sums over the pieces of ∂P, about a local origin.
struct BoundarySums {
    origin: Point,
    twice_area: Real,
    moment: Vector,
    mins: Point,
    maxs: Point,
    /// Σ (q − p) over the pieces: a closed boundary sums to zero.
    chain: Vector,
    /// Bounds on Σ |q − p| from the max and the sum of the coordinates' magnitudes, without
    /// square roots: the closure test needs Σ |q − p| itself only when it falls between.
    length_lo: Real,
    length_hi: Real,
}

impl BoundarySums {
    #[inline(always)]
    fn add_piece(&mut self, p: Point, q: Point) {
        let u = p - self.origin;
        let v = q - self.origin;
        let w = cross(&u, &v);
        self.twice_area += w;
        self.moment += (u + v) * w;
        let d = v - u;
        self.chain += d;
        let (x, y) = (d.x.abs(), d.y.abs());
        self.length_lo += if x > y { x } else { y };
        self.length_hi += x + y;
        for r in [p, q] {
            // Plain comparisons (the coordinates are finite).
            self.mins.x = if r.x < self.mins.x { r.x } else { self.mins.x };
            self.mins.y = if r.y < self.mins.y { r.y } else { self.mins.y };
            self.maxs.x = if r.x > self.maxs.x { r.x } else { self.maxs.x };
            self.maxs.y = if r.y > self.maxs.y { r.y } else { self.maxs.y };
        }
    }
}

/// What the pieces of ∂P add up to: the boundary sums, N_A and the crossings of ∂A.
struct Boundary {
    sums: BoundarySums,
    normal_a: Vector,
    crossings: Crossings,
}

/// The pieces of ∂A inside B: into the boundary sums, N_A and the crossings.
struct OfA<'s>(&'s mut Boundary);

impl Pieces for OfA<'_> {
    #[inline(always)]
    fn piece(&mut self, a: &[Point], i: usize, t0: Real, t1: Real) {
        let p0 = a[i];
        let e = a[if i + 1 == a.len() { 0 } else { i + 1 }] - p0;
        let p = p0 + e * t0;
        let q = p0 + e * t1;
        self.0.sums.add_piece(p, q);
        self.0.normal_a += rot_cw(&e) * (t1 - t0);
        self.0.crossings.piece(i, t0, t1, p, q);
    }
}

/// The pieces of ∂B inside A: into the boundary sums.
struct OfB<'s>(&'s mut Boundary);

impl Pieces for OfB<'_> {
    #[inline(always)]
    fn piece(&mut self, b: &[Point], i: usize, t0: Real, t1: Real) {
        let p0 = b[i];
        let e = b[if i + 1 == b.len() { 0 } else { i + 1 }] - p0;
        self.0.sums.add_piece(p0 + e * t0, p0 + e * t1);
    }
}

impl Pieces for EdgeIntervals {
    #[inline(always)]
    fn piece(&mut self, _: &[Point], i: usize, t0: Real, t1: Real) {
        self.t_in[i] = t0;
        self.t_out[i] = t1;
        self.nonempty |= 1 << i;
    }
}

/// The points where ∂A, walked counter-clockwise, enters and leaves B, found while its pieces
/// inside B stream by in increasing edge order. A piece starts at an entry unless it starts at
/// its edge's start and the previous edge's piece ends there; likewise for exits.
struct Crossings {
    n: usize,
    count: usize,
    first_entry: Option<Point>,
    first_exit: Option<Point>,
    /// Edge 0's piece starts at vertex 0: whether that is an entry depends on edge n − 1.
    pending_entry: Option<Point>,
    /// The last piece ends at its edge's end: whether that is an exit depends on the next edge.
    pending_exit: Option<(usize, Point)>,
    /// The last piece's edge and whether it ends at the edge's end.
    last: Option<(usize, bool)>,
    /// Edge 0's piece starts at vertex 0.
    zero_full_start: bool,
}

impl Crossings {
    #[inline(always)]
    fn new(n: usize) -> Self {
        Crossings {
            n,
            count: 0,
            first_entry: None,
            first_exit: None,
            pending_entry: None,
            pending_exit: None,
            last: None,
            zero_full_start: false,
        }
    }

    #[inline(always)]
    fn entry(&mut self, p: Point) {
        self.count += 1;
        self.first_entry.get_or_insert(p);
    }

    #[inline(always)]
    fn exit(&mut self, q: Point) {
        self.count += 1;
        self.first_exit.get_or_insert(q);
    }

    #[inline(always)]
    fn piece(&mut self, i: usize, t0: Real, t1: Real, p: Point, q: Point) {
        // t0 ≥ 0 and t1 ≤ 1 (finite).
        let full_start = t0 <= 0.0;
        if let Some((k, q_pending)) = self.pending_exit.take()
            && !(k + 1 == i && full_start)
        {
            self.exit(q_pending);
        }
        if i == 0 {
            self.zero_full_start = full_start;
            if full_start {
                self.pending_entry = Some(p);
            } else {
                self.entry(p);
            }
        } else if !(full_start && self.last == Some((i - 1, true))) {
            self.entry(p);
        }
        let full_end = t1 >= 1.0;
        if full_end {
            self.pending_exit = Some((i, q));
        } else {
            self.exit(q);
        }
        self.last = Some((i, full_end));
    }

    /// Settles the crossings that depend on the wrap-around from edge n − 1 to edge 0.
    #[inline(always)]
    fn finish(&mut self) {
        let wraps = self.last == Some((self.n - 1, true));
        if let Some((k, q)) = self.pending_exit.take()
            && !(k + 1 == self.n && self.zero_full_start)
        {
            self.exit(q);
        }
        if let Some(p) = self.pending_entry.take() {
            if wraps {
                // Not an entry, and edge 0 has the lowest index: nothing to reorder.
            } else {
                // Edge 0's entry is the first in edge order.
                self.count += 1;
                self.first_entry = Some(p);
            }
        }
    }
}

/// The overlap of the convex polygons `a` and `b`, given by their world-frame vertices
/// (counter-clockwise) and the world positions of their centroids, or `None` when they do not
/// overlap (including touching only). Never returns non-finite values for finite input.
pub fn overlap(a: &[Point], center_a: &Point, b: &[Point], center_b: &Point) -> Option<Overlap> {
    debug_assert!(a.len() >= 3 && a.len() <= MAX_VERTICES);
    debug_assert!(b.len() >= 3 && b.len() <= MAX_VERTICES);
    let bounds_a = Bounds::of(a);
    let bounds_b = Bounds::of(b);
    // Every edge of either polygon lies beyond a side of the other's box: no piece survives.
    if bounds_b.excludes(&bounds_a) && bounds_a.excludes(&bounds_b) {
        return None;
    }
    // The near misses: most are separated by the edge line of B that A's centroid is farthest
    // outside of.
    if let Some(j) = farthest_line_outside(center_a, b)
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

/// Σ |q − p| over the pieces p → q of ∂P, in the order of the boundary sums, about `origin`.
#[cold]
#[inline(never)]
fn piece_length(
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
            let p0 = sub[i];
            let e = sub[if i + 1 == sub.len() { 0 } else { i + 1 }] - p0;
            let (u, v) = (p0 + e * t0 - self.origin, p0 + e * t1 - self.origin);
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

/// Overlaps with a below this · R² (R the distance of the overlap from the midpoint of the two
/// centroids) take their centroid from the clipped polygon (see [`overlap`]).
const SLIVER_AREA: Real = 1e-6;

/// The centroid of the clipped polygon A ∩ B about its first vertex, if it has an area.
#[cold]
fn sliver_centroid(a: &[Point], b: &[Point]) -> Option<Point> {
    let poly = intersection_polygon(a, b);
    if poly.len() < 3 {
        return None;
    }
    let (area, c) = area_centroid(&poly, poly[0]);
    (area > 0.0 && c.x.is_finite() && c.y.is_finite()).then_some(c)
}

/// Replaces the boundary sums by those of the Sutherland–Hodgman polygon A ∩ B.
#[cold]
fn closed_polygon_sums(a: &[Point], b: &[Point], sums: &mut BoundarySums) {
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
fn extreme_crossings(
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
            // δ = a/(√a/4) = 4: finite, and as deep as the floor allows.
            assert!((o.delta - 4.0).abs() < 1e-12, "{}", o.delta);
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
