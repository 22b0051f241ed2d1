//! Where the vertices of one polygon lie relative to the edge lines of the other: the bounding
//! boxes that cull edges, the snap to a line, the classification of vertices (four at a time, or
//! exactly), and the separating lines of near misses.

use crate::geometry::predicates::separated_by_edge_of;
use crate::geometry::{Tolerance, coordinate_scale};
use crate::math::{Point, Real, Vector, cross};

/// Distance from an edge line, relative to the coordinates' magnitude
/// ([`coordinate_scale`]), below which a vertex counts as on the line (a few hundred ulps of
/// the coordinates).
pub(super) const SNAP: Tolerance = Tolerance::relative(1e-13);

/// Distance from the other polygon's bounding box, relative to the coordinates' magnitude,
/// beyond which an edge is not clipped: 10⁴ snap distances, more than the snap reaches past a
/// vertex of interior angle θ (SNAP / sin(θ/2)) for any θ above 2·10⁻⁴ rad.
const CULL: Tolerance = Tolerance::relative(1e4 * SNAP.eps());

/// Twice [`SNAP`]: the rough snap of a box bounds every edge's snap with room to spare.
const ROUGH: Tolerance = Tolerance::relative(2.0 * SNAP.eps());

/// The bounding box of a polygon, the same box loosened by [`CULL`], and a bound on
/// the snap distances of its edge lines. Coordinates as `[x, y]`, which vectorizes.
pub(super) struct Bounds {
    pub(super) mins: [Real; 2],
    pub(super) maxs: [Real; 2],
    pub(super) cull_mins: [Real; 2],
    pub(super) cull_maxs: [Real; 2],
    /// At least twice `SNAP (1 + |b0|∞) |e|` for every edge e from vertex b0
    /// (|e| ≤ |e_x| + |e_y| ≤ the box's width + height).
    pub(super) rough_snap: Real,
}

impl Bounds {
    #[inline(always)]
    pub(super) fn of(points: &[Point]) -> Self {
        let mut mins = [points[0].x, points[0].y];
        let mut maxs = mins;
        for p in &points[1..] {
            let p = [p.x, p.y];
            for k in 0..2 {
                mins[k] = if p[k] < mins[k] { p[k] } else { mins[k] };
                maxs[k] = if p[k] > maxs[k] { p[k] } else { maxs[k] };
            }
        }
        // The box's coordinate scale, 1 + its largest coordinate magnitude, bounds the
        // `coordinate_scale(b0)` of every edge's snap.
        let max = |x: Real, y: Real| if x > y { x } else { y };
        let scale = 1.0 + max(max(-mins[0], -mins[1]), max(maxs[0], maxs[1]));
        let margin = CULL.at(scale);
        Bounds {
            mins,
            maxs,
            cull_mins: [mins[0] - margin, mins[1] - margin],
            cull_maxs: [maxs[0] + margin, maxs[1] + margin],
            rough_snap: ROUGH.at(scale) * ((maxs[0] - mins[0]) + (maxs[1] - mins[1])),
        }
    }

    /// Whether `other`'s (tight) box lies beyond one side of this loosened box.
    #[inline(always)]
    pub(super) fn excludes(&self, other: &Bounds) -> bool {
        other.maxs[0] < self.cull_mins[0]
            || other.mins[0] > self.cull_maxs[0]
            || other.maxs[1] < self.cull_mins[1]
            || other.mins[1] > self.cull_maxs[1]
    }
}

/// Bit i set: edge i of `sub` (from vertex i to i + 1) may meet the polygon bounded by `clip`,
/// i.e. its two ends do not lie beyond the same side of the loosened box.
#[inline(always)]
pub(super) fn candidate_edges(sub: &[Point], clip: &Bounds) -> u32 {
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
pub(super) fn edge_line(clip: &[Point], j: usize) -> (Point, Vector) {
    let b0 = clip[j];
    (b0, clip[if j + 1 == clip.len() { 0 } else { j + 1 }] - b0)
}

/// The snap distance (times |e|) of the line through `b0` along `e`: a vertex within round-off
/// of an edge line is on it, so that edges two polygons share up to the last bit (the Voronoi
/// tiling) are classified the same way from both sides.
#[inline(always)]
pub(super) fn snap_distance(b0: &Point, e: &Vector) -> Real {
    SNAP.at(coordinate_scale(b0)) * e.norm()
}

/// Where a vertex lies relative to the edge lines of the other polygon: bit j of `out` is set
/// when it is outside line j (from vertex j to j + 1), bit j of `on` when it is on it.
#[derive(Clone, Copy)]
pub(super) struct Side {
    pub(super) out: u32,
    pub(super) on: u32,
}

/// Classifies four vertices against every edge line of `clip`, four at a time so that the
/// signed distances vectorize. Returns for each the lines it is outside of by more than
/// `rough` (which bounds every line's snap distance), and whether any of them lies within
/// `rough` of a line; if none does, these bits classify them exactly (none is on a line).
#[inline(always)]
pub(super) fn classify4(v: &[Point; 4], clip: &[Point], rough: Real) -> ([u32; 4], bool) {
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
pub(super) fn classify_exact(v: &Point, clip: &[Point]) -> Side {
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

/// Bit i set: vertex i of `sub` is surely outside edge line j of `clip`.
#[inline(always)]
pub(super) fn surely_outside_all(sub: &[Point], clip: &[Point], rough: Real, j: usize) -> u32 {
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
pub(super) fn farthest_line_outside(c: &Point, clip: &[Point]) -> Option<usize> {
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
pub(super) fn surely_separates(sub: &[Point], clip: &[Point], rough: Real, j: usize) -> bool {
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
pub(super) fn separated(sub: &[Point], clip: &[Point]) -> bool {
    separated_by_edge_of(clip, sub, |b0, e| Some(snap_distance(b0, e)))
}
