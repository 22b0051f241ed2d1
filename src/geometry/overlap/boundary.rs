//! What the pieces of the clipped edges add up to: Green's-theorem sums for the area and
//! centroid of the overlap, N_A for the contact frame, and the crossings C1 and C2.

use crate::geometry::MAX_VERTICES;
use crate::math::{Point, Real, Vector, cross, rot_cw};

use super::clip::{Pieces, piece_ends};

/// Parameter intervals [t_in, t_out] of the edges of one polygon that lie inside the other.
pub(super) struct EdgeIntervals {
    pub(super) t_in: [Real; MAX_VERTICES],
    pub(super) t_out: [Real; MAX_VERTICES],
    pub(super) nonempty: u32,
}

impl EdgeIntervals {
    #[inline(always)]
    pub(super) fn nonempty(&self, i: usize) -> bool {
        self.nonempty >> i & 1 != 0
    }
}

/// Running Green's-theorem sums over the pieces of ∂P, about a local origin.
pub(super) struct BoundarySums {
    pub(super) origin: Point,
    pub(super) twice_area: Real,
    pub(super) moment: Vector,
    pub(super) mins: Point,
    pub(super) maxs: Point,
    /// Σ (q − p) over the pieces: a closed boundary sums to zero.
    pub(super) chain: Vector,
    /// Bounds on Σ |q − p| from the max and the sum of the coordinates' magnitudes, without
    /// square roots: the closure test needs Σ |q − p| itself only when it falls between.
    pub(super) length_lo: Real,
    pub(super) length_hi: Real,
}

impl BoundarySums {
    #[inline(always)]
    pub(super) fn add_piece(&mut self, p: Point, q: Point) {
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
pub(super) struct Boundary {
    pub(super) sums: BoundarySums,
    pub(super) normal_a: Vector,
    pub(super) crossings: Crossings,
}

/// The pieces of ∂A inside B: into the boundary sums, N_A and the crossings.
pub(super) struct OfA<'s>(pub(super) &'s mut Boundary);

impl Pieces for OfA<'_> {
    #[inline(always)]
    fn piece(&mut self, a: &[Point], i: usize, t0: Real, t1: Real) {
        let (e, p, q) = piece_ends(a, i, t0, t1);
        self.0.sums.add_piece(p, q);
        self.0.normal_a += rot_cw(&e) * (t1 - t0);
        self.0.crossings.piece(i, t0, t1, p, q);
    }
}

/// The pieces of ∂B inside A: into the boundary sums.
pub(super) struct OfB<'s>(pub(super) &'s mut Boundary);

impl Pieces for OfB<'_> {
    #[inline(always)]
    fn piece(&mut self, b: &[Point], i: usize, t0: Real, t1: Real) {
        let (_, p, q) = piece_ends(b, i, t0, t1);
        self.0.sums.add_piece(p, q);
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
pub(super) struct Crossings {
    pub(super) n: usize,
    pub(super) count: usize,
    pub(super) first_entry: Option<Point>,
    pub(super) first_exit: Option<Point>,
    /// Edge 0's piece starts at vertex 0: whether that is an entry depends on edge n − 1.
    pub(super) pending_entry: Option<Point>,
    /// The last piece ends at its edge's end: whether that is an exit depends on the next edge.
    pub(super) pending_exit: Option<(usize, Point)>,
    /// The last piece's edge and whether it ends at the edge's end.
    pub(super) last: Option<(usize, bool)>,
    /// Edge 0's piece starts at vertex 0.
    pub(super) zero_full_start: bool,
}

impl Crossings {
    #[inline(always)]
    pub(super) fn new(n: usize) -> Self {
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
    pub(super) fn piece(&mut self, i: usize, t0: Real, t1: Real, p: Point, q: Point) {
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
    pub(super) fn finish(&mut self) {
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

/// [`emit_run`](super::clip::emit_run) into [`OfA`] for a single run, the edges s .. s + len
/// (`to_wrap` = n − s of them before the wrap) between the window vertices `v` with intervals
/// `t`, and the crossings counted directly: the edges before and after the run are empty, so a
/// piece starts at an entry unless it starts at its edge's start and the previous edge of the
/// run ends there (likewise for exits), and the first entry and exit are those of the lowest
/// edges.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN must fail the test
#[inline(always)]
pub(super) fn emit_run_of_a(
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

/// [`emit_run`](super::clip::emit_run) into [`OfB`] for a single run (see [`emit_run_of_a`]).
#[inline(always)]
pub(super) fn emit_run_of_b(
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
