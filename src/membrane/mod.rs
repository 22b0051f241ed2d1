//! The flexible membrane of Sec. II B: the boundary contour of the packing (Fig. 2), the membrane
//! stretched over it by Åström's bending criterion (Fig. 3), its A- and B-type segments, the
//! boundary loads f = −Σ·N^out they carry (docs/design.md §2), and the sample strain measured on the
//! membrane's material points (docs/design.md §3).
//!
//! # Pipeline
//! 1. [`Contour::walk`] traces the outer boundary of the union of the polygons counter-clockwise
//!    from the lowest vertex, switching polygon at the first point where the current edge enters a
//!    neighbour (module [`contour`]).
//! 2. [`membrane_vertices`] starts from the convex hull of the contour points and inserts contour
//!    points while their bending angle reaches the threshold θ_th (module [`refine`]).
//! 3. [`Membrane::build`] does both and classifies each membrane segment as A or B type
//!    (module [`forces`]); [`boundary_loads`] turns the segments into forces on particles.
//! 4. [`average_displacement_gradient`] measures the strain between two placements of the
//!    membrane's material points (module [`strain`]).
//!
//! # Ownership of contour points
//! Every contour point belongs to exactly one particle, the one whose boundary the contour follows
//! *from* that point on ([`ContourPoint::particle`], along its edge [`ContourPoint::edge`]). A
//! crossing point lies on two polygons; it belongs to the polygon the walk switches *to* there,
//! and the polygon it leaves is recorded in [`PointKind::Crossing::other`]. The same owner is
//! used for the point's body coordinates (its material point) and for the half-load a B-type
//! segment puts there, so every load a particle receives sits on that particle's boundary.

pub mod contour;
pub mod forces;
pub mod refine;
pub mod strain;

pub use contour::{Contour, ContourPoint, MAX_WRAPPED_GAP, PointKind, RELATIVE_TOLERANCE};
pub use forces::{
    BoundaryLoad, Segment, SegmentKind, boundary_loads, boundary_loads_at, boundary_loads_split,
    split_segment_force,
};
pub use refine::{bending_angle, membrane_vertices};
pub use strain::{
    average_displacement_gradient, axial_strain, enclosed_area, extents, lateral_strain,
    material_displacement_gradient,
};

use crate::geometry::{PolygonsError, PolygonsView};
use crate::math::{Isometry, Point, Real};

/// Table I: the threshold bending angle θ_th = 0.25π.
pub const DEFAULT_THETA_TH: Real = 0.25 * std::f64::consts::PI;

/// What can stop the membrane from being built. Each variant names the particle (and where
/// useful the vertex or position) that caused it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MembraneError {
    /// The flat vertex array and its offsets are not polygons.
    #[error(transparent)]
    Polygons(#[from] PolygonsError),
    #[error("no particles: the membrane needs at least one polygon")]
    NoParticles,
    #[error("{poses} poses for {particles} particles: the membrane needs one pose per particle")]
    PoseCount { poses: usize, particles: usize },
    #[error("particle {particle} has a non-finite vertex {vertex} at ({x}, {y}): did it fly away?")]
    NonFiniteVertex {
        particle: u32,
        vertex: usize,
        x: Real,
        y: Real,
    },
    #[error(
        "neighbour pair ({i}, {j}) is invalid: both must be distinct particle ids below {particles}"
    )]
    BadPair { i: u32, j: u32, particles: usize },
    #[error(
        "the boundary walk did not close after {steps} steps; it was on particle {particle} at \
         ({x}, {y}). The polygons are probably not simple counter-clockwise convex polygons, or \
         overlap far beyond the contact law's range"
    )]
    WalkDidNotClose {
        particle: u32,
        x: Real,
        y: Real,
        steps: usize,
    },
    #[error(
        "the boundary contour has only {points} distinct points (starting on particle \
         {particle}); a membrane needs at least 3 that are not collinear"
    )]
    DegenerateContour { points: usize, particle: u32 },
    #[error("the bending threshold θ_th = {0} must be a finite angle in [0, π]")]
    BadThreshold(Real),
}

/// A material point of the membrane: a point fixed in one particle's body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialPoint {
    pub particle: u32,
    /// Position in the particle's body frame.
    pub body: Point,
}

/// The membrane of Sec. II B in one state of the packing: the boundary contour, the contour
/// points the membrane touches (its vertices, counter-clockwise, the first is the contour's start
/// at the lowest vertex), and the polygon of material points that carries the loads — its nodes
/// and segments with their A/B types.
///
/// # Nodes: the loaded polygon is made of material points
/// Each membrane vertex is a node: a material point of the particle it belongs to. An A segment
/// lies along an edge of one particle p, but its end can be a crossing point that belongs to the
/// next particle q (the walk switches to q there). That end is then a second node, the same point
/// as a material point of p, followed by a B segment of zero length (at the build) to the node
/// on q. So every A segment has both ends on its particle and every B segment its ends on the
/// particles that receive them, and the loads of a pressure p are exactly −p ∂A/∂(node) of the
/// polygon of nodes: they do the work −p dA and no other, whatever the particles do until the
/// next rebuild (tests/membrane_work_cycle.rs). At the build the loads are the paper's.
#[derive(Clone, Debug, PartialEq)]
pub struct Membrane {
    contour: Contour,
    /// Contour indices of the membrane vertices, strictly increasing, starting at 0.
    vertices: Vec<u32>,
    /// The loaded polygon's nodes, counter-clockwise, and where they were at the build.
    nodes: Vec<MaterialPoint>,
    node_positions: Vec<Point>,
    /// `segments[a]` joins node `a` to node `a + 1` (the last one back to node 0).
    segments: Vec<Segment>,
    theta_th: Real,
}

impl Membrane {
    /// Walks the boundary contour and stretches the membrane over it (Sec. II B, Figs. 2–3).
    ///
    /// - `vertices`, `offsets`: world vertices of every polygon, counter-clockwise; particle `k`
    ///   owns `vertices[offsets[k]..offsets[k + 1]]` (checked as a [`PolygonsView`]; with one
    ///   already at hand, [`from_polygons`](Self::from_polygons)).
    /// - `world_from_body`: each particle's pose, used only to express contour points in body
    ///   frames (their material points).
    /// - `pairs`: candidate neighbour pairs `(i, j)`, e.g. those whose bounding boxes touch; a pair
    ///   may be given in either order and more than once. Pairs that do not actually touch (within
    ///   the walk's tolerance, see [`Contour::walk`]) are dropped.
    /// - `theta_th`: the bending threshold in [0, π]; π gives the convex hull ([`membrane_vertices`]).
    ///
    /// Particles that have lost their contacts with the main cluster are wrapped by the contour
    /// when they lie outside it within [`MAX_WRAPPED_GAP`] polygon sizes
    /// ([`Contour::walk_wrapping`]); the others are ignored and listed by [`Contour::detached`]
    /// (left the packing) or [`Contour::enclosed`] (rattlers in a pore).
    pub fn build(
        vertices: &[Point],
        offsets: &[usize],
        world_from_body: &[Isometry],
        pairs: &[(u32, u32)],
        theta_th: Real,
    ) -> Result<Membrane, MembraneError> {
        let polygons = PolygonsView::new(vertices, offsets)?;
        Self::from_polygons(polygons, world_from_body, pairs, theta_th)
    }

    /// [`build`](Self::build) on polygons already put together (the engine's world vertices, or
    /// the same polygons at other poses, [`PolygonsView::with_vertices`]).
    pub fn from_polygons(
        polygons: PolygonsView<'_>,
        world_from_body: &[Isometry],
        pairs: &[(u32, u32)],
        theta_th: Real,
    ) -> Result<Membrane, MembraneError> {
        if !(theta_th.is_finite() && (0.0..=std::f64::consts::PI).contains(&theta_th)) {
            return Err(MembraneError::BadThreshold(theta_th));
        }
        let contour =
            Contour::from_polygons(polygons, world_from_body, pairs, Some(MAX_WRAPPED_GAP))?;
        let positions: Vec<Point> = contour.points().iter().map(|c| c.pos).collect();
        let vertices = membrane_vertices(&positions, theta_th, contour.tolerance()).ok_or(
            MembraneError::DegenerateContour {
                points: positions.len(),
                particle: contour.points()[0].particle,
            },
        )?;
        let spans = forces::classify(contour.points(), &vertices);
        let (nodes, node_positions, segments) =
            forces::nodes(contour.points(), &spans, world_from_body);
        Ok(Membrane {
            contour,
            vertices,
            nodes,
            node_positions,
            segments,
            theta_th,
        })
    }

    /// The boundary contour the membrane was stretched over.
    pub fn contour(&self) -> &Contour {
        &self.contour
    }

    /// Contour indices of the membrane vertices m_1, m_2, …: strictly increasing, the first is 0.
    pub fn vertex_indices(&self) -> &[u32] {
        &self.vertices
    }

    /// World positions of the membrane vertices m_1, m_2, … in the state it was built in.
    pub fn vertex_positions(&self) -> Vec<Point> {
        self.vertices
            .iter()
            .map(|&i| self.contour.points()[i as usize].pos)
            .collect()
    }

    /// Number of nodes of the loaded polygon (= number of segments): the membrane vertices and
    /// the second nodes at the ends of A segments (see [`Membrane`]).
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: a membrane has at least three vertices.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The segments from node a to node a + 1, with their A/B types.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The threshold bending angle it was built with.
    pub fn theta_th(&self) -> Real {
        self.theta_th
    }

    /// The membrane vertex `a` as a contour point.
    pub fn vertex(&self, a: usize) -> &ContourPoint {
        &self.contour.points()[self.vertices[a] as usize]
    }

    /// World positions of the nodes in the state the membrane was built in, counter-clockwise.
    pub fn points(&self) -> Vec<Point> {
        self.node_positions.clone()
    }

    /// The nodes as material points (owner particle, body-frame position), in order.
    pub fn material_points(&self) -> Vec<MaterialPoint> {
        self.nodes.clone()
    }

    /// Places the nodes with the particle poses `world_from_body` (any state of the same
    /// packing) into `out` (cleared first): each moves rigidly with its particle. Panics if a
    /// pose is missing.
    pub fn place(&self, world_from_body: &[Isometry], out: &mut Vec<Point>) {
        out.clear();
        out.extend(
            self.nodes
                .iter()
                .map(|n| world_from_body[n.particle as usize] * n.body),
        );
    }

    /// The average displacement gradient (docs/design.md §3) of the membrane's material points between
    /// the particle poses `reference` and `current`: (1/A)∮ u ⊗ n ds over the membrane placed in
    /// the reference state. See [`average_displacement_gradient`].
    pub fn displacement_gradient(
        &self,
        reference: &[Isometry],
        current: &[Isometry],
    ) -> nalgebra::Matrix2<Real> {
        let (mut from, mut to) = (Vec::new(), Vec::new());
        self.place(reference, &mut from);
        self.place(current, &mut to);
        average_displacement_gradient(&from, &to)
    }

    /// The particles the membrane touches (those that receive a boundary load), ascending and
    /// without repeats: the ones the boundary damping of Eq. (4) acts on.
    pub fn touching_particles(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self
            .segments
            .iter()
            .flat_map(|s| match s.kind {
                SegmentKind::A { particle } => [particle, particle],
                SegmentKind::B {
                    start_particle,
                    end_particle,
                } => [start_particle, end_particle],
            })
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// Area enclosed by the membrane in the state it was built in.
    pub fn area(&self) -> Real {
        enclosed_area(&self.points())
    }

    /// (W, H): the membrane's extents along x and y in the state it was built in.
    pub fn extents(&self) -> (Real, Real) {
        extents(&self.points())
    }
}
