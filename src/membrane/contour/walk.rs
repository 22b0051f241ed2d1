//! The walk of Fig. 2 round one cluster: from the start vertex along the current polygon's
//! edges, switching to the neighbour the edge enters first, until it is back at the start (the
//! module documentation of [`contour`](super) says how each of these is decided). One step of
//! the walk is one edge piece, in four phases: the neighbours the current edge meets ahead
//! ([`Walker::candidates`]), the first of them it really enters ([`Walker::first_entry`]),
//! whether the walk is back at the start ([`Walker::closed`]), and the move to the next point
//! ([`Walker::advance`]).

use crate::geometry::PolygonsView;
use crate::geometry::predicates::{clip_segment, closest_on_segment, depth_inside};
use crate::math::{Point, Real, Vector, cross};

use super::cluster::Adjacency;
use super::{ContourPoint, MERGE_RADIUS, MembraneError, PROBE_LENGTH, PointKind};

/// The walk itself round the particles of `cluster`; the body coordinates of the points are
/// filled in by the caller.
pub(super) fn walk(
    polys: PolygonsView<'_>,
    neighbours: &Adjacency,
    cluster: &[bool],
    tol: Real,
) -> Result<Vec<ContourPoint>, MembraneError> {
    let limit = step_limit(polys, neighbours, cluster);
    let (p0, e0) = start_vertex(polys, cluster, tol);
    let mut walker = Walker::new(polys, neighbours, tol, p0, e0);
    for _ in 0..limit {
        let edge = walker.edge();
        walker.candidates(&edge);
        let switch = walker.first_entry(&edge);
        if let Some(points) = walker.closed(&edge, switch) {
            return Ok(points);
        }
        walker.advance(switch);
    }
    Err(walker.did_not_close(limit))
}

/// The most steps a walk round `cluster` can take: `2 (V + Σ_pairs (n_i + n_j)) + 16` (module
/// documentation, "Bounded").
fn step_limit(polys: PolygonsView<'_>, neighbours: &Adjacency, cluster: &[bool]) -> usize {
    let cluster_vertices: usize = (0..polys.len() as u32)
        .filter(|&k| cluster[k as usize])
        .map(|k| polys.get(k as usize).len())
        .sum();
    let pair_vertices: usize = (0..polys.len() as u32)
        .filter(|&k| cluster[k as usize])
        .map(|k| neighbours.of(k).len() * polys.get(k as usize).len())
        .sum();
    2 * (cluster_vertices + pair_vertices) + 16
}

/// The edge the walk is on: from `a` along `d` (length `len`), and the tolerance as a parameter
/// along it.
#[derive(Clone, Copy)]
struct Edge {
    a: Point,
    d: Vector,
    len: Real,
    eps: Real,
}

/// Where the walk leaves the current edge for a neighbour: at parameter `at` of the edge, onto
/// polygon `to` at parameter `t` of its edge `edge`, at `pos`.
#[derive(Clone, Copy)]
struct Switch {
    at: Real,
    to: u32,
    edge: usize,
    t: Real,
    pos: Point,
}

/// The state of a walk.
struct Walker<'a> {
    polys: PolygonsView<'a>,
    neighbours: &'a Adjacency,
    tol: Real,
    snap: Real,
    points: Vec<ContourPoint>,
    /// Where the walk is: polygon, edge, parameter along the edge.
    poly: u32,
    edge: usize,
    s: Real,
    /// Polygons left at the current point: not candidates again until the walk moves on.
    left_here: Vec<u32>,
    /// The neighbours the current edge meets ahead: (entry parameter, exit parameter, polygon).
    candidates: Vec<(Real, Real, u32)>,
    /// Where on its edge the walk first left b_1 (1 = at the edge's end).
    first_left: Real,
    /// (particle, edge, parameter) of the walk at b_1 before it first moved on.
    start_states: Vec<(u32, usize, Real)>,
}

impl<'a> Walker<'a> {
    /// A walk at vertex `e0` of polygon `p0`, its first point b_1.
    fn new(
        polys: PolygonsView<'a>,
        neighbours: &'a Adjacency,
        tol: Real,
        p0: u32,
        e0: usize,
    ) -> Self {
        let start = polys.get(p0 as usize)[e0];
        Walker {
            polys,
            neighbours,
            tol,
            snap: MERGE_RADIUS * tol,
            points: vec![ContourPoint {
                pos: start,
                particle: p0,
                body: start,
                edge: e0 as u32,
                kind: PointKind::Vertex,
            }],
            poly: p0,
            edge: e0,
            s: 0.0,
            left_here: Vec::new(),
            candidates: Vec::new(),
            first_left: 1.0,
            start_states: vec![(p0, e0, 0.0)],
        }
    }

    /// The edge the walk is on.
    fn edge(&self) -> Edge {
        let verts = self.polys.get(self.poly as usize);
        let n = verts.len();
        let a = verts[self.edge];
        let d = verts[(self.edge + 1) % n] - a;
        let len = d.norm();
        let eps = if len > 0.0 {
            self.tol / len
        } else {
            Real::INFINITY
        };
        Edge { a, d, len, eps }
    }

    /// The neighbours the edge meets ahead of the walk (within the tolerance), by where it enters
    /// them (ties: the smaller id), leaving out those just left here.
    fn candidates(&mut self, edge: &Edge) {
        self.candidates.clear();
        if edge.len > 0.0 {
            for &q in self.neighbours.of(self.poly) {
                if self.left_here.contains(&q) {
                    continue;
                }
                let q_verts = self.polys.get(q as usize);
                let Some((lo, hi)) = clip_segment(edge.a, edge.d, q_verts, self.tol) else {
                    continue;
                };
                if hi <= self.s + edge.eps {
                    continue;
                }
                self.candidates.push((Real::max(lo, self.s), hi, q));
            }
            self.candidates
                .sort_by(|x, y| x.0.total_cmp(&y.0).then(x.2.cmp(&y.2)));
        }
    }

    /// The first entry ahead that is real: either the edge goes deeper than the tolerance into
    /// the neighbour, or (touching within the tolerance) the neighbour's boundary from the entry
    /// point stays on the outer side of the edge, as at every true entry. A touch where the
    /// neighbour's boundary heads into the packing is a tolerance artefact of a polygon this
    /// edge is leaving or passing; the next candidate is tried.
    fn first_entry(&self, edge: &Edge) -> Option<Switch> {
        let (tol, Edge { a, d, len, .. }) = (self.tol, *edge);
        self.candidates.iter().find_map(|&(at, hi, q)| {
            let qv = self.polys.get(q as usize);
            let (f, t) = locate(qv, a + d * at, self.snap);
            let pos = point_on_edge(qv, f, t);
            let deep = [at, 0.5 * (at + hi), hi]
                .into_iter()
                .any(|u| depth_inside(qv, &(a + d * u)) > tol);
            let outside = || {
                boundary_ahead(qv, f, pos, PROBE_LENGTH * tol)
                    .all(|p| cross(&d, &(p - a)) <= tol * len)
            };
            (deep || outside()).then_some(Switch {
                at,
                to: q,
                edge: f,
                t,
                pos,
            })
        })
    }

    /// The closed contour if the walk is back at b_1 on an edge it was on there before it first
    /// moved on.
    fn closed(&mut self, edge: &Edge, switch: Option<Switch>) -> Option<Vec<ContourPoint>> {
        if self.points.len() <= 2 {
            return None;
        }
        let reach = MERGE_RADIUS * edge.eps;
        let last_state = self.start_states.len() - 1;
        let s = self.s;
        for (k, &(p, e, t0)) in self.start_states.iter().enumerate() {
            if (p, e) != (self.poly, self.edge) {
                continue;
            }
            if s <= t0 + reach && switch.is_none_or(|w| w.at >= t0 - reach) {
                return Some(close(std::mem::take(&mut self.points), self.snap));
            }
            // Onto ground already walked, past b_1: the stretch from b_1 to here is not on the
            // outer boundary after all. Coming back past the point where the walk first left
            // this edge (after going round a polygon that touches it) is not a return.
            if k == last_state && s > t0 + reach && s < self.first_left - reach {
                return Some(close_past_start(std::mem::take(&mut self.points)));
            }
        }
        None
    }

    /// Moves on to the next point: the end of the edge, or the switch onto a neighbour; a point
    /// (almost) where the last one is replaces it.
    fn advance(&mut self, switch: Option<Switch>) {
        let left_at = switch.map_or(1.0, |w| w.at);
        let next = match switch {
            None => {
                let verts = self.polys.get(self.poly as usize);
                self.edge = (self.edge + 1) % verts.len();
                self.s = 0.0;
                ContourPoint {
                    pos: verts[self.edge],
                    particle: self.poly,
                    body: verts[self.edge],
                    edge: self.edge as u32,
                    kind: PointKind::Vertex,
                }
            }
            Some(w) => {
                let from = self.poly;
                (self.poly, self.edge, self.s) = (w.to, w.edge, w.t);
                ContourPoint {
                    pos: w.pos,
                    particle: w.to,
                    body: w.pos,
                    edge: w.edge as u32,
                    kind: PointKind::Crossing { other: from },
                }
            }
        };

        // b_1 keeps its position (the lowest vertex) through merges, and remembers every edge
        // the walk was on there.
        let single = self.points.len() == 1;
        let last = self
            .points
            .last_mut()
            .expect("the contour starts with one point");
        if (next.pos - last.pos).norm() <= self.snap {
            let pos = if single { last.pos } else { next.pos };
            *last = ContourPoint {
                kind: merged_kind(last.kind, next),
                pos,
                ..next
            };
            if single {
                self.start_states.push((self.poly, self.edge, self.s));
            }
            if let PointKind::Crossing { other } = next.kind {
                self.left_here.push(other);
            }
        } else {
            self.left_here.clear();
            if let PointKind::Crossing { other } = next.kind {
                self.left_here.push(other);
            }
            if self.points.len() == 1 {
                self.first_left = left_at;
            }
            self.points.push(next);
        }
    }

    /// The error of a walk that took `limit` steps without closing, naming where it was.
    fn did_not_close(&self, limit: usize) -> MembraneError {
        let verts = self.polys.get(self.poly as usize);
        let edge = self.edge;
        let at = verts[edge] + (verts[(edge + 1) % verts.len()] - verts[edge]) * self.s;
        MembraneError::WalkDidNotClose {
            particle: self.poly,
            x: at.x,
            y: at.y,
            steps: limit,
        }
    }
}

/// Where `x` (on or within a few `tol` of the boundary of `q`) lies on that boundary: the edge to
/// walk on from there and the parameter along it. A point within `snap` of a vertex is that
/// vertex, the start of its outgoing edge: the walk goes on counter-clockwise from it.
fn locate(q: &[Point], x: Point, snap: Real) -> (usize, Real) {
    let n = q.len();
    let (mut vertex, mut vertex_dist) = (0, Real::INFINITY);
    for (k, p) in q.iter().enumerate() {
        let d = (p - x).norm();
        if d < vertex_dist {
            (vertex, vertex_dist) = (k, d);
        }
    }
    if vertex_dist <= snap {
        return (vertex, 0.0);
    }
    let (mut edge, mut param, mut dist) = (0, 0.0, Real::INFINITY);
    for k in 0..n {
        let p = q[k];
        let e = q[(k + 1) % n] - p;
        let (t, foot) = closest_on_segment(&p, &e, &x);
        let d = (foot - x).norm();
        if d < dist {
            (edge, param, dist) = (k, t, d);
        }
    }
    if param >= 1.0 {
        ((edge + 1) % n, 0.0)
    } else {
        (edge, param)
    }
}

/// The start: lowest vertex of the cluster (ties within `tol`: smallest x; several polygons at
/// that point: the outgoing edge with the smallest angle from +x, the outermost one).
fn start_vertex(polys: PolygonsView<'_>, cluster: &[bool], tol: Real) -> (u32, usize) {
    let members = || (0..polys.len() as u32).filter(|&k| cluster[k as usize]);
    let y_min = members()
        .flat_map(|k| polys.get(k as usize).iter().map(|p| p.y))
        .fold(Real::INFINITY, Real::min);
    let x_min = members()
        .flat_map(|k| polys.get(k as usize).iter())
        .filter(|p| p.y <= y_min + tol)
        .map(|p| p.x)
        .fold(Real::INFINITY, Real::min);
    let corner = Point::new(x_min, y_min);
    let mut best: Option<(Real, u32, usize)> = None;
    for k in members() {
        let poly = polys.get(k as usize);
        for (v, p) in poly.iter().enumerate() {
            if p.y <= y_min + tol && p.x <= x_min + tol && (p - corner).norm() <= 2.0 * tol {
                let out = poly[(v + 1) % poly.len()] - p;
                let angle = out.y.atan2(out.x);
                if best.is_none_or(|(a, _, _)| angle < a) {
                    best = Some((angle, k, v));
                }
            }
        }
    }
    let (_, k, v) = best.expect("the cluster has a vertex at its lowest, leftmost point");
    (k, v)
}

/// The kind of a point that replaces `last` at (almost) the same position: the polygon the
/// contour arrived on is the first one left there.
fn merged_kind(last: PointKind, next: ContourPoint) -> PointKind {
    match (last, next.kind) {
        (PointKind::Crossing { other }, _) | (_, PointKind::Crossing { other })
            if other != next.particle =>
        {
            PointKind::Crossing { other }
        }
        _ => PointKind::Vertex,
    }
}

/// Points along the boundary of `q`, counter-clockwise from `pos` on edge `f`, over `length`: the
/// vertices passed and the end point.
fn boundary_ahead(q: &[Point], f: usize, pos: Point, length: Real) -> impl Iterator<Item = Point> {
    let n = q.len();
    let mut at = pos;
    let mut edge = f;
    let mut left = length;
    (0..n).map_while(move |_| {
        if left <= 0.0 {
            return None;
        }
        let end = q[(edge + 1) % n];
        let step = (end - at).norm();
        if step >= left {
            at += (end - at) * (left / step);
            left = 0.0;
        } else {
            at = end;
            left -= step;
            edge = (edge + 1) % n;
        }
        Some(at)
    })
}

/// The point at parameter `t` along edge `f` of polygon `q`.
fn point_on_edge(q: &[Point], f: usize, t: Real) -> Point {
    if t == 0.0 {
        q[f]
    } else {
        q[f] + (q[(f + 1) % q.len()] - q[f]) * t
    }
}

/// Closes a contour whose walk came back onto its first edge between the first point and where
/// it first left that edge: the first point is dropped (the last one, on the same edge, takes
/// its place) and the list is rotated to start at the lowest point again (ties: smallest x).
fn close_past_start(mut points: Vec<ContourPoint>) -> Vec<ContourPoint> {
    points.remove(0);
    rotate_to_lowest(&mut points);
    points
}

/// Rotates a closed contour to start at its lowest point (ties: smallest x).
pub(super) fn rotate_to_lowest(points: &mut [ContourPoint]) {
    let lowest = (0..points.len())
        .min_by(|&i, &j| {
            let (p, q) = (points[i].pos, points[j].pos);
            p.y.total_cmp(&q.y).then(p.x.total_cmp(&q.x))
        })
        .unwrap_or(0);
    points.rotate_left(lowest);
}

/// Closes the contour at its first point: drops trailing points that coincide with it and records
/// the polygon the contour arrives on there.
fn close(mut points: Vec<ContourPoint>, snap: Real) -> Vec<ContourPoint> {
    while points.len() > 1 && (points[points.len() - 1].pos - points[0].pos).norm() <= snap {
        points.pop();
    }
    let arrived_on = points[points.len() - 1].particle;
    points[0].kind = if arrived_on != points[0].particle {
        PointKind::Crossing { other: arrived_on }
    } else {
        PointKind::Vertex
    };
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_snaps_to_vertices_and_takes_the_outgoing_edge() {
        let q = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].map(|(x, y)| Point::new(x, y));
        assert_eq!(locate(&q, Point::new(1.0 + 1e-13, 1e-13), 1e-12), (1, 0.0));
        let (e, t) = locate(&q, Point::new(0.5, 1.0), 1e-12);
        assert_eq!(e, 2);
        assert!((t - 0.5).abs() < 1e-15);
        assert_eq!(locate(&q, Point::new(0.0, 1e-3), 1e-12).0, 3);
    }
}
