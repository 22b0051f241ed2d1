//! Cyrus–Beck clipping of the candidate edges of one polygon against the half-planes of the
//! other, from the classification of their ends ([`classify`](super::classify)): the general
//! case, runs of up to three edges, and both polygons' single runs side by side.

use crate::math::{Point, Real, Vector};

use super::boundary::{Boundary, emit_run_of_a, emit_run_of_b};
use super::classify::{
    Bounds, Side, candidate_edges, classify_exact, classify4, edge_line, surely_outside_all,
};
use crate::math::cross;

/// Clips the edge p → q, whose ends are classified by `sp` and `sq`, against the half-planes
/// of `clip` and returns its parameter interval inside, empty unless t_out > t_in.
/// `sub_is_first` decides collinear same-direction edges: kept for the first polygon, dropped
/// for the second, so that a shared segment of ∂P is counted once.
#[inline(always)]
pub(super) fn clip_edge(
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
pub(super) fn clip_edge_off_lines(
    p: &Point,
    q: &Point,
    op: u32,
    oq: u32,
    clip: &[Point],
) -> (Real, Real) {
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
pub(super) fn clip_window(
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
pub(super) enum Clipped {
    /// Some edges have pieces inside.
    Pieces,
    /// No edge has a piece inside.
    Nothing,
    /// An edge line of the other polygon has every vertex outside.
    Separated,
}

/// Receives the pieces of the edges of one polygon inside the other.
pub(super) trait Pieces {
    /// Edge i of `sub` has the nonempty parameter interval [t_in, t_out] inside.
    fn piece(&mut self, sub: &[Point], i: usize, t_in: Real, t_out: Real);
}

/// Edge i of `sub`, and the ends of its piece with the interval [t0, t1].
#[inline(always)]
pub(super) fn piece_ends(sub: &[Point], i: usize, t0: Real, t1: Real) -> (Vector, Point, Point) {
    let p0 = sub[i];
    let e = sub[if i + 1 == sub.len() { 0 } else { i + 1 }] - p0;
    (e, p0 + e * t0, p0 + e * t1)
}

/// The candidate edges of one polygon (bit i: edge i) and, when they form one run of at most
/// three edges (the common case), its first edge and length.
#[derive(Clone, Copy)]
pub(super) struct Candidates {
    pub(super) edges: u32,
    pub(super) run: Option<(usize, usize)>,
}

impl Candidates {
    #[inline(always)]
    pub(super) fn of(sub: &[Point], clip_bounds: &Bounds) -> Self {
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
pub(super) fn window(sub: &[Point], i: usize, len: usize) -> [Point; 4] {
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
pub(super) fn emit_run(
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
pub(super) fn separates(
    sub: &[Point],
    clip: &[Point],
    rough: Real,
    found: Clipped,
    common: u32,
) -> bool {
    found == Clipped::Nothing
        && common != 0
        && surely_outside_all(sub, clip, rough, common.trailing_zeros() as usize)
            == u32::MAX >> (32 - sub.len())
}

/// Clips the candidate edges of `sub` against the half-planes of `clip` (both
/// counter-clockwise) and hands the nonempty parameter intervals to `pieces` in increasing edge
/// order; every other edge is outside.
#[inline(always)]
pub(super) fn clip_edges(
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
pub(super) fn clip_both_runs(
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
