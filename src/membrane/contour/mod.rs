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
//!   size` (bounding-box diagonal; the geometry's policy, [`Tolerance`]): a point within `tol`
//!   of a polygon counts as on or in it. The scale is the polygon size, not the extent of the
//!   packing, so a polygon far away does not widen it.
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
//!
//! # Layout
//! [`Contour`] checks the input and puts the phases together: the touching pairs and the main
//! cluster (`cluster`), the walk (`walk`), and the wrapping of fragments (`wrap`). The
//! geometric tests (clipping an edge against a grown neighbour, the separating-axis test, depth
//! inside a polygon, winding number) are the geometry's ([`crate::geometry::predicates`]).

mod cluster;
#[cfg(test)]
mod tests;
mod walk;
mod wrap;

use crate::geometry::{PolygonsView, Tolerance};
use crate::math::{Isometry, Point, Real};

use super::MembraneError;
use cluster::{Adjacency, main_cluster, touching_pairs};
use walk::walk;
use wrap::{Wrapped, wrap_fragments};

/// The walk's tolerance relative to the mean polygon size (bounding-box diagonal): 1e-10, far
/// below any physical overlap (σ/k_n ≥ 1e-6 gives overlaps of ~1e-6 of the cell size) and far
/// above the round-off of world coordinates (~1e-13 even 2000 cells from the origin).
pub const RELATIVE_TOLERANCE: Real = 1e-10;

/// [`RELATIVE_TOLERANCE`] as the geometry's tolerance policy, on the scale of the mean polygon
/// size ([`PolygonsView::mean_size`]).
const TOLERANCE: Tolerance = Tolerance::relative(RELATIVE_TOLERANCE);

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
        let polygons = PolygonsView::new(vertices, offsets)?;
        Self::from_polygons(polygons, world_from_body, pairs, None)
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
        let polygons = PolygonsView::new(vertices, offsets)?;
        Self::from_polygons(polygons, world_from_body, pairs, Some(max_gap))
    }

    /// [`walk`](Self::walk) (`max_gap` `None`) or [`walk_wrapping`](Self::walk_wrapping) of
    /// polygons already put together.
    pub fn from_polygons(
        polys: PolygonsView<'_>,
        world_from_body: &[Isometry],
        pairs: &[(u32, u32)],
        max_gap: Option<Real>,
    ) -> Result<Contour, MembraneError> {
        check_state(polys, world_from_body)?;
        let tol = TOLERANCE.at(polys.mean_size());
        let touching = touching_pairs(polys, pairs, tol)?;
        let (cluster, outside) = main_cluster(polys.len(), &touching);
        let neighbours = Adjacency::new(polys.len(), &touching);
        let mut points = walk(polys, &neighbours, &cluster, tol)?;
        let wrap = match max_gap {
            Some(max_gap) if !outside.is_empty() => wrap_fragments(
                polys,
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

/// Checks what the polygons' layout does not: that there are polygons, one pose each, and that
/// every vertex is finite (naming the first particle that has one that is not).
fn check_state(polys: PolygonsView<'_>, world_from_body: &[Isometry]) -> Result<(), MembraneError> {
    if polys.is_empty() {
        return Err(MembraneError::NoParticles);
    }
    if world_from_body.len() != polys.len() {
        return Err(MembraneError::PoseCount {
            poses: world_from_body.len(),
            particles: polys.len(),
        });
    }
    for (k, poly) in polys.iter().enumerate() {
        for (v, p) in poly.iter().enumerate() {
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
    Ok(())
}
