//! The boundary contour walk of Sec. II B (Fig. 2).
//!
//! # Method
//! The contour is the outer boundary of the union of the polygons of the main cluster, traced
//! counter-clockwise (the packing on the left). It starts at the lowest vertex p of all polygons
//! (ties within the tolerance: the smallest x; several polygons sharing p: the one whose outgoing
//! edge turns least to the left, i.e. the outermost). From there it follows the current polygon
//! P counter-clockwise. On each edge of P, every neighbour Q of P is intersected with the edge
//! (Cyrus–Beck clipping against Q grown by the tolerance); the walk switches to the neighbour
//! whose interval starts first ahead of the current position, at that point, which is the
//! crossing point q ∈ P ∩ Q of the paper. It continues on Q from the edge of Q that contains q,
//! and ends when, with at least three points found, it reaches p again on an edge it was on at
//! p (coming near p on another polygon, or back onto that edge past p after going round a
//! polygon that touches it, is not the end).
//!
//! # Robustness
//! - **Tolerance.** Positions are compared with `tol = RELATIVE_TOLERANCE × the mean polygon
//!   size` (bounding-box diagonal): a point within `tol` of a polygon counts as on or in it. The
//!   scale is the polygon size, not the extent of the packing, so a polygon far away does not
//!   widen it.
//! - **Shared edges and vertices with zero overlap** (the Voronoi tiling). An edge collinear with
//!   a neighbour's edge lies inside the grown neighbour over its whole length, so the walk
//!   leaves it at its first point, whether the shared vertex was found as the end of the
//!   previous edge or as the start of this one. Points closer than `4 tol` are merged, so a
//!   shared vertex is one contour point, not two.
//! - **Switching back.** After switching from P to Q at q, the edge of Q leaving q may lie
//!   within `tol` of P for a short stretch (shallow crossings). A polygon the walk has left at
//!   the current point is therefore not a candidate again until the walk has moved on: a line
//!   meets a convex polygon in one interval, and that interval is the one just left.
//! - **Entries that are not.** Within the tolerance, an edge can seem to run inside a neighbour
//!   it is actually leaving (two copies of a shared vertex a tolerance apart). A switch is taken
//!   where the edge goes deeper than the tolerance into the neighbour, or, where they only touch,
//!   where the neighbour's boundary from the entry point stays on the outer side of the current
//!   edge (within the tolerance, over 8 tolerances of its length), as at every true entry;
//!   otherwise the next candidate is tried.
//! - **Several neighbours meeting at a point.** The switches at one point are taken one after
//!   the other; each polygon can be left at most once there, so the walk cannot cycle.
//! - **Bounded.** The walk takes at most `2 (V + Σ_pairs (n_i + n_j)) + 16` steps for V vertices
//!   in the cluster (each edge piece between two events is one step, and a pair of convex
//!   polygons has at most n_i + n_j crossings); beyond that it stops with
//!   [`MembraneError::WalkDidNotClose`], naming the particle and the position.
//!
//! # Clusters
//! Two particles are connected when their polygons touch within `tol` (separating-axis test on
//! the candidate pairs). Only the largest connected cluster (ties: the one with the smallest
//! particle id) is walked; every particle outside it is ignored — it is not on the contour and
//! gets no boundary load — and listed by [`Contour::detached`], so that a caller can decide
//! whether a particle that flew away should stop the run.

use crate::math::{Isometry, Point, Real, Vector, cross};

use super::MembraneError;

/// The walk's tolerance relative to the mean polygon size (bounding-box diagonal): 1e-10, far
/// below any physical overlap (σ/k_n ≥ 1e-6 gives overlaps of ~1e-6 of the cell size) and far
/// above the round-off of world coordinates (~1e-13 even 2000 cells from the origin).
pub const RELATIVE_TOLERANCE: Real = 1e-10;

/// Radius, in units of the tolerance, within which two contour points are one point and a
/// point snaps to a polygon vertex.
const MERGE_RADIUS: Real = 4.0;

/// The largest gap, in units of the mean polygon size (bounding-box diagonal), across which the
/// membrane still wraps a particle that has lost its contacts with the packing
/// ([`Contour::walk_wrapping`]): farther than that, the particle has left the packing. Half a
/// polygon: the membrane pushes a particle whose contacts open back at once, so the gaps it
/// bridges in a run are a small fraction of this (0.03 ℓ0 at most over seeds 1–10 at q = 0.5 p).
pub const MAX_WRAPPED_GAP: Real = 0.5;

/// Length, in units of the tolerance, of the neighbour's boundary that must stay on the outer side
/// of the current edge for a touch to count as an entry.
const PROBE_LENGTH: Real = 8.0;

/// What a contour point is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointKind {
    /// A vertex of [`ContourPoint::particle`] reached along its previous edge.
    Vertex,
    /// The point where the walk leaves polygon `other` for [`ContourPoint::particle`] (q, r in
    /// Fig. 2). For a polygon touching another at a vertex this is that vertex.
    Crossing { other: u32 },
    /// From this point the contour crosses a gap, off every polygon, to the next point, which
    /// belongs to particle `to`: the bridge to (or back from) a particle that has lost its
    /// contacts with the packing and is wrapped by the membrane (see [`Contour::walk`]).
    Gap { to: u32 },
}

/// One point of the boundary contour b_1, b_2, ….
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContourPoint {
    /// World position.
    pub pos: Point,
    /// The particle the point belongs to: the one whose boundary the contour follows from this
    /// point to the next.
    pub particle: u32,
    /// The position in `particle`'s body frame.
    pub body: Point,
    /// The edge of `particle` (from its vertex `edge` to vertex `edge + 1`) along which the
    /// contour runs from this point to the next.
    pub edge: u32,
    pub kind: PointKind,
}

/// The boundary contour of a packing: its points counter-clockwise, starting at the lowest
/// vertex, and the particles left out because they are not connected to the main cluster.
#[derive(Clone, Debug, PartialEq)]
pub struct Contour {
    points: Vec<ContourPoint>,
    detached: Vec<u32>,
    wrapped: Vec<u32>,
    enclosed: Vec<u32>,
    tolerance: Real,
}

impl Contour {
    /// Walks the boundary contour (Fig. 2) of the main cluster. Arguments as in
    /// [`Membrane::build`](super::Membrane::build); see the module documentation for the method.
    /// Every particle outside the main cluster is [`detached`](Self::detached).
    pub fn walk(
        vertices: &[Point],
        offsets: &[usize],
        world_from_body: &[Isometry],
        pairs: &[(u32, u32)],
    ) -> Result<Contour, MembraneError> {
        Self::walk_with(vertices, offsets, world_from_body, pairs, None)
    }

    /// As [`walk`](Self::walk), and then wraps the particles that have lost their contacts with
    /// the main cluster but lie outside it within `max_gap` of it (in units of the mean polygon
    /// size, the bounding-box diagonal; [`MAX_WRAPPED_GAP`] for the membrane), as a membrane
    /// stretched around the whole sample would: each such fragment is spliced into the contour
    /// across [`PointKind::Gap`] bridges from the nearest point of the contour, over its far
    /// side ([`wrapped`](Self::wrapped)). Fragments inside the outline are rattlers in a pore
    /// ([`enclosed`](Self::enclosed)); only those farther than `max_gap` are
    /// [`detached`](Self::detached).
    ///
    /// This reads Sec. II B's membrane, which "surrounds the sample", over the walk of Fig. 2,
    /// which "only makes use of the contact points": with the walk alone, a particle whose
    /// contacts open for a moment drops out of the membrane, gets no load and drifts away.
    pub fn walk_wrapping(
        vertices: &[Point],
        offsets: &[usize],
        world_from_body: &[Isometry],
        pairs: &[(u32, u32)],
        max_gap: Real,
    ) -> Result<Contour, MembraneError> {
        Self::walk_with(vertices, offsets, world_from_body, pairs, Some(max_gap))
    }

    fn walk_with(
        vertices: &[Point],
        offsets: &[usize],
        world_from_body: &[Isometry],
        pairs: &[(u32, u32)],
        max_gap: Option<Real>,
    ) -> Result<Contour, MembraneError> {
        let polys = Polygons::new(vertices, offsets, world_from_body.len())?;
        let tol = RELATIVE_TOLERANCE * polys.mean_size();
        let touching = touching_pairs(&polys, pairs, tol)?;
        let (cluster, outside) = main_cluster(polys.len(), &touching);
        let neighbours = Adjacency::new(polys.len(), &touching);
        let mut points = walk(&polys, &neighbours, &cluster, tol)?;
        let wrap = match max_gap {
            Some(max_gap) if !outside.is_empty() => wrap_fragments(
                &polys,
                &neighbours,
                &touching,
                tol,
                max_gap * polys.mean_size(),
                &mut points,
            )?,
            _ => Wrapped {
                detached: outside,
                ..Wrapped::default()
            },
        };
        for c in &mut points {
            c.body = world_from_body[c.particle as usize].inverse_transform_point(&c.pos);
        }
        Ok(Contour {
            points,
            detached: wrap.detached,
            wrapped: wrap.wrapped,
            enclosed: wrap.enclosed,
            tolerance: tol,
        })
    }

    /// The contour points b_1, b_2, …, counter-clockwise; b_1 is the lowest vertex. The contour
    /// is closed: the last point connects back to the first.
    pub fn points(&self) -> &[ContourPoint] {
        &self.points
    }

    /// Number of contour points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a contour has at least three points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Particles off the contour that are not in contact with the main cluster (ascending): all of
    /// them for [`walk`](Self::walk); for [`walk_wrapping`](Self::walk_wrapping) those farther
    /// than its `max_gap` from the cluster, which have left the packing.
    pub fn detached(&self) -> &[u32] {
        &self.detached
    }

    /// Particles without contact with the main cluster that the contour wraps (ascending, only
    /// from [`walk_wrapping`](Self::walk_wrapping)): they lie outside it within its `max_gap`,
    /// and the contour goes round them across [`PointKind::Gap`] bridges.
    pub fn wrapped(&self) -> &[u32] {
        &self.wrapped
    }

    /// Particles without contact with the main cluster that lie inside its outline (ascending,
    /// only from [`walk_wrapping`](Self::walk_wrapping)): rattlers in a pore of the packing,
    /// which the membrane cannot touch.
    pub fn enclosed(&self) -> &[u32] {
        &self.enclosed
    }

    /// The length tolerance the walk used (see the module documentation).
    pub fn tolerance(&self) -> Real {
        self.tolerance
    }

    /// World positions of the contour points.
    pub fn positions(&self) -> Vec<Point> {
        self.points.iter().map(|c| c.pos).collect()
    }
}

/// The polygons as one flat vertex array with offsets, checked.
struct Polygons<'a> {
    vertices: &'a [Point],
    offsets: &'a [usize],
}

impl<'a> Polygons<'a> {
    fn new(
        vertices: &'a [Point],
        offsets: &'a [usize],
        particles: usize,
    ) -> Result<Self, MembraneError> {
        if particles == 0 {
            return Err(MembraneError::NoParticles);
        }
        let bad = |problem| MembraneError::BadOffsets {
            particles,
            expected: particles + 1,
            got: offsets.len(),
            vertices: vertices.len(),
            problem,
        };
        if offsets.len() != particles + 1 {
            return Err(bad("wrong length"));
        }
        if offsets[0] != 0 {
            return Err(bad("the first offset is not 0"));
        }
        if offsets[particles] != vertices.len() {
            return Err(bad("the last offset is not the vertex count"));
        }
        if offsets.windows(2).any(|w| w[1] < w[0]) {
            return Err(bad("offsets decrease"));
        }
        for k in 0..particles {
            let count = offsets[k + 1] - offsets[k];
            if count < 3 {
                return Err(MembraneError::TooFewVertices {
                    particle: k as u32,
                    count,
                });
            }
            for (v, p) in vertices[offsets[k]..offsets[k + 1]].iter().enumerate() {
                if !(p.x.is_finite() && p.y.is_finite()) {
                    return Err(MembraneError::NonFiniteVertex {
                        particle: k as u32,
                        vertex: v,
                        x: p.x,
                        y: p.y,
                    });
                }
            }
        }
        Ok(Polygons { vertices, offsets })
    }

    fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    #[inline]
    fn get(&self, k: u32) -> &'a [Point] {
        let k = k as usize;
        &self.vertices[self.offsets[k]..self.offsets[k + 1]]
    }

    /// Mean bounding-box diagonal: the length scale of the tolerance.
    fn mean_size(&self) -> Real {
        let total: Real = (0..self.len() as u32)
            .map(|k| {
                let (lo, hi) = bounds(self.get(k));
                (hi - lo).norm()
            })
            .sum();
        let mean = total / self.len() as Real;
        if mean > 0.0 { mean } else { 1.0 }
    }
}

fn bounds(points: &[Point]) -> (Point, Point) {
    let mut lo = points[0];
    let mut hi = points[0];
    for p in &points[1..] {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// The candidate pairs whose polygons touch within `tol`, normalised to i < j, sorted, unique.
fn touching_pairs(
    polys: &Polygons<'_>,
    pairs: &[(u32, u32)],
    tol: Real,
) -> Result<Vec<(u32, u32)>, MembraneError> {
    let n = polys.len();
    let mut normalised = Vec::with_capacity(pairs.len());
    for &(i, j) in pairs {
        if i == j || i as usize >= n || j as usize >= n {
            return Err(MembraneError::BadPair { i, j, particles: n });
        }
        normalised.push((i.min(j), i.max(j)));
    }
    normalised.sort_unstable();
    normalised.dedup();
    normalised.retain(|&(i, j)| touch(polys.get(i), polys.get(j), tol));
    Ok(normalised)
}

/// Whether two convex polygons touch or overlap within `tol` (separating-axis test on the edge
/// normals of both).
fn touch(a: &[Point], b: &[Point], tol: Real) -> bool {
    !separated_by_edge_of(a, b, tol) && !separated_by_edge_of(b, a, tol)
}

/// Whether some edge line of `a` has all of `b` farther than `tol` on its outer side.
fn separated_by_edge_of(a: &[Point], b: &[Point], tol: Real) -> bool {
    let n = a.len();
    (0..n).any(|k| {
        let p = a[k];
        let e = a[(k + 1) % n] - p;
        let len = e.norm();
        len > 0.0 && b.iter().all(|q| cross(&e, &(q - p)) < -tol * len)
    })
}

/// The particles of the largest connected cluster (ties: the one holding the smallest id) as a
/// membership mask, and the other particles, ascending.
fn main_cluster(n: usize, touching: &[(u32, u32)]) -> (Vec<bool>, Vec<u32>) {
    let roots = components(n, touching);
    let mut size = vec![0usize; n];
    for &r in &roots {
        size[r as usize] += 1;
    }
    // Roots are the smallest id of their cluster, so the first maximum is the tie-break.
    let mut best = 0;
    for r in 0..n {
        if size[r] > size[best] {
            best = r;
        }
    }
    let member: Vec<bool> = roots.iter().map(|&r| r as usize == best).collect();
    let detached = (0..n as u32).filter(|&k| !member[k as usize]).collect();
    (member, detached)
}

/// The connected components of the touching relation: for each particle the smallest id in its
/// component.
fn components(n: usize, touching: &[(u32, u32)]) -> Vec<u32> {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut k: u32) -> u32 {
        while parent[k as usize] != k {
            let up = parent[parent[k as usize] as usize];
            parent[k as usize] = up;
            k = up;
        }
        k
    }
    for &(i, j) in touching {
        let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
        if ri != rj {
            let (lo, hi) = (ri.min(rj), ri.max(rj));
            parent[hi as usize] = lo;
        }
    }
    (0..n as u32).map(|k| root(&mut parent, k)).collect()
}

/// The particles outside the main cluster, sorted into what [`wrap_fragments`] did with them.
#[derive(Default)]
struct Wrapped {
    wrapped: Vec<u32>,
    enclosed: Vec<u32>,
    detached: Vec<u32>,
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
fn wrap_fragments(
    polys: &Polygons<'_>,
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
        if winding_number(&outline, &polys.get(fragment[0])[0]) != 0 {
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
                    let e = b - a;
                    let len2 = e.norm_squared();
                    let t = if len2 > 0.0 {
                        ((fp.pos - a).dot(&e) / len2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let x = a + e * t;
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

/// The winding number of the closed polygon `outline` about `p` (0 outside).
fn winding_number(outline: &[Point], p: &Point) -> i32 {
    let n = outline.len();
    let mut w = 0;
    for k in 0..n {
        let (a, b) = (outline[k], outline[(k + 1) % n]);
        if a.y <= p.y {
            if b.y > p.y && cross(&(b - a), &(p - a)) > 0.0 {
                w += 1;
            }
        } else if b.y <= p.y && cross(&(b - a), &(p - a)) < 0.0 {
            w -= 1;
        }
    }
    w
}

/// Compressed rows of the touching relation, both directions.
struct Adjacency {
    start: Vec<u32>,
    cells: Vec<u32>,
}

impl Adjacency {
    fn new(n: usize, touching: &[(u32, u32)]) -> Self {
        let mut count = vec![0u32; n + 1];
        for &(i, j) in touching {
            count[i as usize + 1] += 1;
            count[j as usize + 1] += 1;
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let start = count.clone();
        let mut fill = count;
        let mut cells = vec![0u32; touching.len() * 2];
        for &(i, j) in touching {
            cells[fill[i as usize] as usize] = j;
            fill[i as usize] += 1;
            cells[fill[j as usize] as usize] = i;
            fill[j as usize] += 1;
        }
        Adjacency { start, cells }
    }

    fn of(&self, k: u32) -> &[u32] {
        &self.cells[self.start[k as usize] as usize..self.start[k as usize + 1] as usize]
    }
}

/// The parameter interval `[s_in, s_out] ⊂ [0, 1]` of the segment `a + s d` that lies inside the
/// convex polygon `q` grown by `tol` (Cyrus–Beck), or `None` if they do not meet.
fn clip(a: Point, d: Vector, q: &[Point], tol: Real) -> Option<(Real, Real)> {
    let n = q.len();
    let (mut lo, mut hi) = (0.0, 1.0);
    for k in 0..n {
        let p = q[k];
        let e = q[(k + 1) % n] - p;
        let len = e.norm();
        if len == 0.0 {
            continue;
        }
        // Signed distance (inside positive) of a + s d from the grown edge line: num + s·den.
        let num = cross(&e, &(a - p)) / len + tol;
        let den = cross(&e, &d) / len;
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let s = -num / den;
            if den > 0.0 {
                lo = Real::max(lo, s);
            } else {
                hi = Real::min(hi, s);
            }
        }
        if lo > hi {
            return None;
        }
    }
    Some((lo, hi))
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
        let len2 = e.norm_squared();
        let t = if len2 > 0.0 {
            ((x - p).dot(&e) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (p + e * t - x).norm();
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
fn start_vertex(polys: &Polygons<'_>, cluster: &[bool], tol: Real) -> (u32, usize) {
    let members = || (0..polys.len() as u32).filter(|&k| cluster[k as usize]);
    let y_min = members()
        .flat_map(|k| polys.get(k).iter().map(|p| p.y))
        .fold(Real::INFINITY, Real::min);
    let x_min = members()
        .flat_map(|k| polys.get(k).iter())
        .filter(|p| p.y <= y_min + tol)
        .map(|p| p.x)
        .fold(Real::INFINITY, Real::min);
    let corner = Point::new(x_min, y_min);
    let mut best: Option<(Real, u32, usize)> = None;
    for k in members() {
        let poly = polys.get(k);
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

/// The walk itself; the body coordinates of the points are filled in by the caller.
fn walk(
    polys: &Polygons<'_>,
    neighbours: &Adjacency,
    cluster: &[bool],
    tol: Real,
) -> Result<Vec<ContourPoint>, MembraneError> {
    let snap = MERGE_RADIUS * tol;
    let cluster_vertices: usize = (0..polys.len() as u32)
        .filter(|&k| cluster[k as usize])
        .map(|k| polys.get(k).len())
        .sum();
    let pair_vertices: usize = (0..polys.len() as u32)
        .filter(|&k| cluster[k as usize])
        .map(|k| neighbours.of(k).len() * polys.get(k).len())
        .sum();
    let limit = 2 * (cluster_vertices + pair_vertices) + 16;

    let (p0, e0) = start_vertex(polys, cluster, tol);
    let start = polys.get(p0)[e0];
    let mut points = vec![ContourPoint {
        pos: start,
        particle: p0,
        body: start,
        edge: e0 as u32,
        kind: PointKind::Vertex,
    }];
    let (mut poly, mut edge, mut s) = (p0, e0, 0.0);
    // Polygons left at the current point: not candidates again until the walk moves on.
    let mut left_here: Vec<u32> = Vec::new();
    let mut candidates: Vec<(Real, Real, u32)> = Vec::new();
    // Where on its edge the walk first left b_1 (1 = at the edge's end).
    let mut first_left: Real = 1.0;
    // (particle, edge, parameter) of the walk at b_1 before it first moved on.
    let mut start_states: Vec<(u32, usize, Real)> = vec![(p0, e0, 0.0)];

    for _ in 0..limit {
        let verts = polys.get(poly);
        let n = verts.len();
        let a = verts[edge];
        let d = verts[(edge + 1) % n] - a;
        let len = d.norm();
        let eps = if len > 0.0 { tol / len } else { Real::INFINITY };

        candidates.clear();
        if len > 0.0 {
            for &q in neighbours.of(poly) {
                if left_here.contains(&q) {
                    continue;
                }
                let Some((lo, hi)) = clip(a, d, polys.get(q), tol) else {
                    continue;
                };
                if hi <= s + eps {
                    continue;
                }
                candidates.push((Real::max(lo, s), hi, q));
            }
            candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.2.cmp(&y.2)));
        }
        // The first entry ahead that is real: either this edge goes deeper than the tolerance into
        // the neighbour, or (touching within the tolerance) the neighbour's boundary from the
        // entry point stays on the outer side of this edge, as at every true entry. A touch where
        // the neighbour's boundary heads into the packing is a tolerance artefact of a polygon
        // this edge is leaving or passing; the next candidate is tried.
        let switch = candidates.iter().find_map(|&(at, hi, q)| {
            let qv = polys.get(q);
            let (f, t) = locate(qv, a + d * at, snap);
            let pos = point_on_edge(qv, f, t);
            let deep = [at, 0.5 * (at + hi), hi]
                .into_iter()
                .any(|u| depth_inside(qv, &(a + d * u)) > tol);
            let outside = || {
                boundary_ahead(qv, f, pos, PROBE_LENGTH * tol)
                    .all(|p| cross(&d, &(p - a)) <= tol * len)
            };
            (deep || outside()).then_some((at, q, f, t, pos))
        });

        // Back at b_1, on an edge the walk was on there before it first moved on.
        if points.len() > 2 {
            let reach = MERGE_RADIUS * eps;
            let last_state = start_states.len() - 1;
            for (k, &(p, e, t0)) in start_states.iter().enumerate() {
                if (p, e) != (poly, edge) {
                    continue;
                }
                if s <= t0 + reach && switch.is_none_or(|(at, ..)| at >= t0 - reach) {
                    return Ok(close(points, snap));
                }
                // Onto ground already walked, past b_1: the stretch from b_1 to here is not on
                // the outer boundary after all. Coming back past the point where the walk first
                // left this edge (after going round a polygon that touches it) is not a return.
                if k == last_state && s > t0 + reach && s < first_left - reach {
                    return Ok(close_past_start(points));
                }
            }
        }

        let left_at = switch.map_or(1.0, |(at, ..)| at);
        let next = match switch {
            None => {
                edge = (edge + 1) % n;
                s = 0.0;
                ContourPoint {
                    pos: verts[edge],
                    particle: poly,
                    body: verts[edge],
                    edge: edge as u32,
                    kind: PointKind::Vertex,
                }
            }
            Some((_, q, f, t, pos)) => {
                let from = poly;
                (poly, edge, s) = (q, f, t);
                ContourPoint {
                    pos,
                    particle: q,
                    body: pos,
                    edge: f as u32,
                    kind: PointKind::Crossing { other: from },
                }
            }
        };

        // b_1 keeps its position (the lowest vertex) through merges, and remembers every edge
        // the walk was on there.
        let single = points.len() == 1;
        let last = points
            .last_mut()
            .expect("the contour starts with one point");
        if (next.pos - last.pos).norm() <= snap {
            let pos = if single { last.pos } else { next.pos };
            *last = ContourPoint {
                kind: merged_kind(last.kind, next),
                pos,
                ..next
            };
            if single {
                start_states.push((poly, edge, s));
            }
            if let PointKind::Crossing { other } = next.kind {
                left_here.push(other);
            }
        } else {
            left_here.clear();
            if let PointKind::Crossing { other } = next.kind {
                left_here.push(other);
            }
            if points.len() == 1 {
                first_left = left_at;
            }
            points.push(next);
        }
    }
    let verts = polys.get(poly);
    let at = verts[edge] + (verts[(edge + 1) % verts.len()] - verts[edge]) * s;
    Err(MembraneError::WalkDidNotClose {
        particle: poly,
        x: at.x,
        y: at.y,
        steps: limit,
    })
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

/// How deep `p` lies inside the convex polygon `q`: the least signed distance to its edge lines
/// (negative outside).
fn depth_inside(q: &[Point], p: &Point) -> Real {
    let n = q.len();
    (0..n)
        .map(|k| {
            let e = q[(k + 1) % n] - q[k];
            cross(&e, &(p - q[k])) / e.norm()
        })
        .fold(Real::INFINITY, Real::min)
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
fn rotate_to_lowest(points: &mut [ContourPoint]) {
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

    fn square(x: Real, y: Real, size: Real) -> Vec<Point> {
        vec![
            Point::new(x, y),
            Point::new(x + size, y),
            Point::new(x + size, y + size),
            Point::new(x, y + size),
        ]
    }

    fn flat(polys: &[Vec<Point>]) -> (Vec<Point>, Vec<usize>, Vec<Isometry>) {
        let mut vertices = Vec::new();
        let mut offsets = vec![0];
        for p in polys {
            vertices.extend_from_slice(p);
            offsets.push(vertices.len());
        }
        (vertices, offsets, vec![Isometry::identity(); polys.len()])
    }

    fn all_pairs(n: u32) -> Vec<(u32, u32)> {
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect()
    }

    fn walk_of(polys: &[Vec<Point>]) -> Result<Contour, MembraneError> {
        let (v, o, poses) = flat(polys);
        Contour::walk(&v, &o, &poses, &all_pairs(polys.len() as u32))
    }

    #[test]
    fn clip_finds_the_interval_inside() {
        let q = square(1.0, -1.0, 2.0);
        let (lo, hi) = clip(Point::new(0.0, 0.0), Vector::new(4.0, 0.0), &q, 0.0).unwrap();
        assert!((lo - 0.25).abs() < 1e-15 && (hi - 0.75).abs() < 1e-15);
        assert!(clip(Point::new(0.0, 2.0), Vector::new(4.0, 0.0), &q, 0.0).is_none());
        // Along an edge of q: inside only with the tolerance.
        let (lo, hi) = clip(Point::new(0.0, -1.0), Vector::new(4.0, 0.0), &q, 1e-12).unwrap();
        assert!((lo - 0.25).abs() < 1e-9 && (hi - 0.75).abs() < 1e-9);
    }

    #[test]
    fn locate_snaps_to_vertices_and_takes_the_outgoing_edge() {
        let q = square(0.0, 0.0, 1.0);
        assert_eq!(locate(&q, Point::new(1.0 + 1e-13, 1e-13), 1e-12), (1, 0.0));
        let (e, t) = locate(&q, Point::new(0.5, 1.0), 1e-12);
        assert_eq!(e, 2);
        assert!((t - 0.5).abs() < 1e-15);
        assert_eq!(locate(&q, Point::new(0.0, 1e-3), 1e-12).0, 3);
    }

    #[test]
    fn single_polygon_contour_is_the_polygon_from_its_lowest_vertex() {
        let tri = vec![
            Point::new(0.0, 1.0),
            Point::new(1.0, 0.0),
            Point::new(2.0, 2.0),
        ];
        let c = walk_of(&[tri]).unwrap();
        let pos = c.positions();
        assert_eq!(
            pos,
            vec![
                Point::new(1.0, 0.0),
                Point::new(2.0, 2.0),
                Point::new(0.0, 1.0)
            ]
        );
        assert!(c.points().iter().all(|p| p.kind == PointKind::Vertex));
    }

    #[test]
    fn two_squares_sharing_an_edge_give_the_rectangle() {
        let c = walk_of(&[square(0.0, 0.0, 1.0), square(1.0, 0.0, 1.0)]).unwrap();
        let pos = c.positions();
        let expected = [
            (0.0, 0.0),
            (1.0, 0.0),
            (2.0, 0.0),
            (2.0, 1.0),
            (1.0, 1.0),
            (0.0, 1.0),
        ];
        assert_eq!(pos.len(), 6, "{pos:?}");
        for (p, e) in pos.iter().zip(expected) {
            assert!((p - Point::new(e.0, e.1)).norm() < 1e-12, "{pos:?}");
        }
        assert_eq!(c.points()[1].kind, PointKind::Crossing { other: 0 });
        assert_eq!(c.points()[1].particle, 1);
        assert_eq!(c.points()[4].kind, PointKind::Crossing { other: 1 });
    }

    #[test]
    fn overlapping_squares_switch_at_the_crossing_points() {
        let c = walk_of(&[square(0.0, 0.0, 1.0), square(0.5, 0.5, 1.0)]).unwrap();
        let pos = c.positions();
        let expected = [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 0.5),
            (1.5, 0.5),
            (1.5, 1.5),
            (0.5, 1.5),
            (0.5, 1.0),
            (0.0, 1.0),
        ];
        assert_eq!(pos.len(), expected.len(), "{pos:?}");
        for (p, e) in pos.iter().zip(expected) {
            assert!((p - Point::new(e.0, e.1)).norm() < 1e-9, "{pos:?}");
        }
    }

    #[test]
    fn a_polygon_touching_at_one_point_is_walked_around() {
        // A diamond touching the right edge of the square at (1, 0.5) from outside.
        let diamond = vec![
            Point::new(1.5, 0.0),
            Point::new(2.0, 0.5),
            Point::new(1.5, 1.0),
            Point::new(1.0, 0.5),
        ];
        let c = walk_of(&[square(0.0, 0.0, 1.0), diamond]).unwrap();
        let pos = c.positions();
        assert!(
            pos.iter()
                .any(|p| (p - Point::new(2.0, 0.5)).norm() < 1e-12),
            "{pos:?}"
        );
        assert_eq!(c.detached(), &[] as &[u32]);
    }

    #[test]
    fn a_detached_polygon_is_ignored_even_when_it_is_lowest() {
        let far = square(50.0, -10.0, 1.0);
        let c = walk_of(&[square(0.0, 0.0, 1.0), square(1.0, 0.0, 1.0), far]).unwrap();
        assert_eq!(c.detached(), &[2]);
        assert!(c.points().iter().all(|p| p.particle != 2));
        assert_eq!(c.points()[0].pos, Point::new(0.0, 0.0));
    }

    #[test]
    fn three_squares_meeting_at_a_boundary_point() {
        // Two unit squares side by side below, one wide square above sharing their top edges;
        // the walk passes (0, 1) and (2, 1), where the upper square meets the row below.
        let top = vec![
            Point::new(0.0, 1.0),
            Point::new(2.0, 1.0),
            Point::new(2.0, 2.0),
            Point::new(0.0, 2.0),
        ];
        let c = walk_of(&[square(0.0, 0.0, 1.0), square(1.0, 0.0, 1.0), top]).unwrap();
        let pos = c.positions();
        assert_eq!(pos.len(), 7, "{pos:?}");
        let area = crate::membrane::enclosed_area(&pos);
        assert!((area - 4.0).abs() < 1e-12);
    }

    #[test]
    fn a_polygon_touching_the_first_edge_does_not_end_the_walk() {
        // The first edge runs from the lowest vertex (0, 0) to (1, 1); a triangle touches its
        // middle from outside, so the walk leaves that edge and comes back onto it past p.
        let diamond = vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 2.0),
            Point::new(-1.0, 1.0),
        ];
        let tri = vec![
            Point::new(0.5, 0.5),
            Point::new(0.7, 0.2),
            Point::new(0.9, 0.6),
        ];
        let c = walk_of(&[diamond, tri]).unwrap();
        let pos = c.positions();
        let expected = [
            (0.0, 0.0),
            (0.5, 0.5),
            (0.7, 0.2),
            (0.9, 0.6),
            (0.5, 0.5),
            (1.0, 1.0),
            (0.0, 2.0),
            (-1.0, 1.0),
        ];
        assert_eq!(pos.len(), expected.len(), "{pos:?}");
        for (p, e) in pos.iter().zip(expected) {
            assert!((p - Point::new(e.0, e.1)).norm() < 1e-9, "{pos:?}");
        }
    }

    #[test]
    fn a_point_near_the_start_on_another_polygon_does_not_end_the_walk() {
        // A gap a little wider than the tolerance between two lower polygons that meet at the
        // lowest point: the walk goes up the gap and down its other side, passing within a few
        // tolerances of the start on the right-hand polygon, and must go on round the sample.
        let (dx, dy) = (2.5e-10, 3e-10);
        let left = vec![
            Point::new(0.0, 0.5),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 1.0),
        ];
        let right = vec![
            Point::new(1.0 + dx, dy),
            Point::new(2.0, 0.5),
            Point::new(2.0, 1.0),
            Point::new(1.0 + dx, 1.0),
        ];
        let top = vec![
            Point::new(0.0, 1.0),
            Point::new(2.0, 1.0),
            Point::new(2.0, 2.0),
            Point::new(0.0, 2.0),
        ];
        let c = walk_of(&[left, right, top]).unwrap();
        assert!(c.tolerance() < dx && c.tolerance() < dy);
        let pos = c.positions();
        assert!(
            pos.iter()
                .any(|p| (p - Point::new(2.0, 0.5)).norm() < 1e-12),
            "{pos:?}"
        );
        assert!(
            pos.iter()
                .any(|p| (p - Point::new(0.0, 2.0)).norm() < 1e-12),
            "{pos:?}"
        );
        let area = crate::membrane::enclosed_area(&pos);
        assert!((area - 3.5).abs() < 1e-8, "{area}");
    }

    #[test]
    fn bad_input_names_the_particle() {
        let mut sq = square(0.0, 0.0, 1.0);
        sq[2].x = Real::NAN;
        let err = walk_of(&[square(2.0, 0.0, 1.0), sq]).unwrap_err();
        assert!(matches!(
            err,
            MembraneError::NonFiniteVertex {
                particle: 1,
                vertex: 2,
                ..
            }
        ));
        assert!(err.to_string().contains("particle 1"), "{err}");
        let (v, o, poses) = flat(&[square(0.0, 0.0, 1.0)]);
        let err = Contour::walk(&v, &o, &poses, &[(0, 1)]).unwrap_err();
        assert!(
            matches!(err, MembraneError::BadPair { i: 0, j: 1, .. }),
            "{err}"
        );
        let err = Contour::walk(&v, &[0, 3], &poses, &[]).unwrap_err();
        assert!(matches!(err, MembraneError::BadOffsets { .. }), "{err}");
        assert_eq!(
            Contour::walk(&[], &[0], &[], &[]).unwrap_err(),
            MembraneError::NoParticles
        );
    }

    #[test]
    fn clockwise_polygons_cannot_loop_forever() {
        // Garbage in (clockwise polygons overlapping deeply): the walk must end, closed or not.
        let mut a = square(0.0, 0.0, 1.0);
        a.reverse();
        let mut b = square(0.3, 0.2, 1.0);
        b.reverse();
        let _ = walk_of(&[a, b]);
    }
}
