//! Wrapping the fragments outside the main cluster into its contour
//! ([`Contour::walk_wrapping`](super::Contour::walk_wrapping)).

use crate::geometry::PolygonsView;
use crate::geometry::predicates::{closest_on_segment, winding_number};
use crate::math::{Point, Real, cross};

use super::cluster::{Adjacency, components};
use super::walk::{rotate_to_lowest, walk};
use super::{ContourPoint, MERGE_RADIUS, MembraneError, PointKind};

/// The particles outside the main cluster, sorted into what [`wrap_fragments`] did with them.
#[derive(Default)]
pub(super) struct Wrapped {
    pub(super) wrapped: Vec<u32>,
    pub(super) enclosed: Vec<u32>,
    pub(super) detached: Vec<u32>,
}

/// Splices into the main cluster's contour `points` every fragment (a connected component
/// outside the main cluster) that lies outside the contour's outline within `max_gap` of it, as
/// a membrane stretched around the whole sample would wrap it (Sec. II B: the membrane
/// "surrounds the sample"; the walk of Fig. 2 follows contact points only, so without this a
/// particle whose contacts open drops out of the membrane, gets no load and drifts away).
///
/// Nearest fragment first (the outline grows with each one spliced): its own contour is walked,
/// and inserted at the point of the current contour nearest to it as a detour — the attach point
/// on the contour, a [`PointKind::Gap`] bridge to the fragment's nearest contour point, round the
/// fragment counter-clockwise back to that point, a bridge back to the attach point — so the
/// contour stays counter-clockwise with the packing on its left. A fragment inside the outline
/// is a rattler in a pore (enclosed); one farther than `max_gap` has left the packing
/// (detached). Finally the contour is rotated to start at its lowest point again.
pub(super) fn wrap_fragments(
    polys: PolygonsView<'_>,
    neighbours: &Adjacency,
    touching: &[(u32, u32)],
    tol: Real,
    max_gap: Real,
    points: &mut Vec<ContourPoint>,
) -> Result<Wrapped, MembraneError> {
    let n = polys.len();
    let roots = components(n, touching);
    let main_root = roots[points[0].particle as usize];
    let mut members: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for k in 0..n as u32 {
        let r = roots[k as usize];
        if r != main_root {
            members.entry(r).or_default().push(k);
        }
    }
    let mut out = Wrapped::default();
    let outline: Vec<Point> = points.iter().map(|c| c.pos).collect();
    let mut pending: Vec<(Vec<u32>, Vec<ContourPoint>)> = Vec::new();
    for (_, fragment) in members {
        if winding_number(&outline, &polys.get(fragment[0] as usize)[0]) != 0 {
            out.enclosed.extend(&fragment);
            continue;
        }
        let mut mask = vec![false; n];
        for &k in &fragment {
            mask[k as usize] = true;
        }
        let contour = walk(polys, neighbours, &mask, tol)?;
        pending.push((fragment, contour));
    }
    let snap = MERGE_RADIUS * tol;
    while !pending.is_empty() {
        // (gap, fragment, its contour point, contour segment, attach point)
        let mut best: Option<(Real, usize, usize, usize, Point)> = None;
        for (f, (_, fc)) in pending.iter().enumerate() {
            for (q, fp) in fc.iter().enumerate() {
                for k in 0..points.len() {
                    let (a, b) = (points[k].pos, points[(k + 1) % points.len()].pos);
                    let (_, x) = closest_on_segment(&a, &(b - a), &fp.pos);
                    let gap = (fp.pos - x).norm();
                    if best.is_none_or(|(g, ..)| gap < g) {
                        best = Some((gap, f, q, k, x));
                    }
                }
            }
        }
        let (gap, f, q, k, x) = best.expect("a pending fragment has contour points");
        if gap > max_gap {
            break;
        }
        let (fragment, fc) = pending.swap_remove(f);
        out.wrapped.extend(&fragment);
        let len = points.len();
        let (from, to) = (points[k], points[(k + 1) % len]);
        let attach_owner = from.particle;
        let chain = far_side(&fc, x, q);
        let (first, last) = (fc[chain[0]], fc[*chain.last().expect("a chain of points")]);
        let mut detour = Vec::with_capacity(chain.len() + 2);
        // Arrive at the attach point along the contour (unless it is the segment's start), and
        // cross the gap to the fragment.
        if (x - from.pos).norm() <= snap {
            points[k].kind = PointKind::Gap { to: first.particle };
        } else {
            detour.push(ContourPoint {
                pos: x,
                particle: attach_owner,
                body: x,
                edge: from.edge,
                kind: PointKind::Gap { to: first.particle },
            });
        }
        for (j, &i) in chain.iter().enumerate() {
            let mut c = fc[i];
            if j == 0 {
                c.kind = PointKind::Crossing {
                    other: attach_owner,
                };
            }
            if j + 1 == chain.len() {
                c.kind = PointKind::Gap { to: attach_owner };
            }
            detour.push(c);
        }
        // Back across the gap to the attach point.
        if (x - to.pos).norm() > snap {
            detour.push(ContourPoint {
                pos: x,
                particle: attach_owner,
                body: x,
                edge: from.edge,
                kind: PointKind::Crossing {
                    other: last.particle,
                },
            });
        }
        points.splice(k + 1..k + 1, detour);
    }
    for (fragment, _) in pending {
        out.detached.extend(fragment);
    }
    out.wrapped.sort_unstable();
    out.enclosed.sort_unstable();
    out.detached.sort_unstable();
    if !out.wrapped.is_empty() {
        rotate_to_lowest(points);
    }
    Ok(out)
}

/// The indices of the fragment contour `fc` (closed, counter-clockwise) that a membrane coming from
/// the attach point `x` drapes over: the run of edges that do not face `x` (the far side, which
/// holds the point farthest from `x`), from its first point to its last, counter-clockwise. The
/// side facing `x` is left out, so the gap between the fragment and the packing is inside the
/// contour, as under a real membrane tented over the particle, and is not loaded: a fragment
/// wrapped all round would feel the pressure on every side and no net push back. Falls back to
/// the whole contour from `q` (its point nearest to `x`) when no edge faces `x`.
fn far_side(fc: &[ContourPoint], x: Point, q: usize) -> Vec<usize> {
    let m = fc.len();
    let faces_x = |i: usize| {
        let (a, b) = (fc[i].pos, fc[(i + 1) % m].pos);
        cross(&(b - a), &(x - a)) < 0.0
    };
    let visible: Vec<bool> = (0..m).map(faces_x).collect();
    if m < 3 || !visible.iter().any(|&v| v) {
        return (0..=m).map(|j| (q + j) % m).collect();
    }
    let far = (0..m)
        .max_by(|&i, &j| (fc[i].pos - x).norm().total_cmp(&(fc[j].pos - x).norm()))
        .expect("a fragment contour has points");
    let mut start = far;
    while !visible[(start + m - 1) % m] {
        start = (start + m - 1) % m;
    }
    let mut end = far;
    while !visible[end] {
        end = (end + 1) % m;
    }
    let mut chain = vec![start];
    let mut i = start;
    while i != end {
        i = (i + 1) % m;
        chain.push(i);
    }
    chain
}
