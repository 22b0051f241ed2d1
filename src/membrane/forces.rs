//! The membrane segments and the boundary loads they carry (Sec. II B; docs/design.md §2).
//!
//! Each segment m_a m_{a+1} carries f = −Σ·N^out, with Σ = diag(σ3, σ1) (compression positive;
//! axis 1 vertical, 3 horizontal) and N^out = rot_cw(m_{a+1} − m_a) its outward normal times its
//! length (the membrane runs counter-clockwise), so compression pushes inward. This is the
//! paper's f = σ N with N the counter-clockwise rotation of the segment.
//!
//! # A and B segments, and the cases the paper leaves open
//! - **A type**: both ends belong to one particle. The whole force acts at the midpoint, on that
//!   particle. This covers the paper's A segments (the two ends are consecutive contour points,
//!   so the segment lies along one edge of the particle the first one belongs to) and also a
//!   segment whose two ends belong to the same particle without lying along one edge: for a
//!   rigid particle, f at the midpoint and f/2 at each end are the same force and torque, so the
//!   choice between "A" and "B" there changes nothing physical, and A is recorded.
//! - **B type**: the ends belong to two particles. Half the force acts at each end, on the
//!   particle that end belongs to.
//! - **Crossing points** lie on two polygons. They belong to the polygon the contour follows
//!   from them on (see [`ContourPoint::particle`]), which is the polygon whose edge the next
//!   piece of the contour runs along.
//!
//! Net force and torque do not depend on these choices: a closed membrane under a constant
//! symmetric Σ has zero resultant and zero moment (∮ N ds = 0, and Σ symmetric kills the moment).

use crate::math::{Point, Real, Vector, rot_cw};

use super::{ContourPoint, MaterialPoint, Membrane, PointKind};

/// How a membrane segment passes its force to the particles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentKind {
    /// Both ends on `particle`: the force at the midpoint.
    A { particle: u32 },
    /// Ends on two particles: half the force at each end.
    B {
        start_particle: u32,
        end_particle: u32,
    },
}

/// One membrane segment: from contour point `start` to contour point `end` (indices into the
/// contour; the last segment ends at 0). The zero-length B segment that joins the two nodes of a
/// crossing point (see [`Membrane`]) has `start == end`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Segment {
    pub start: u32,
    pub end: u32,
    pub kind: SegmentKind,
}

/// One boundary force, applied at `point` (world) on `particle`: the engine's point load, so
/// that the membrane's loads go to the engine without conversion.
pub use crate::dynamics::PointLoad as BoundaryLoad;

/// The loaded polygon of a membrane (see [`Membrane`]): a node per membrane vertex, on its owner,
/// and after each A segment on particle p that ends at a vertex owned by another particle a
/// second node, the same point on p, with a B segment of zero length from it to the next node.
/// Returns the nodes, their positions and the segments between consecutive nodes.
pub(crate) fn nodes(
    contour: &[ContourPoint],
    spans: &[Segment],
    world_from_body: &[crate::math::Isometry],
) -> (Vec<MaterialPoint>, Vec<Point>, Vec<Segment>) {
    let mut nodes = Vec::with_capacity(spans.len() + spans.len() / 4);
    let mut positions = Vec::with_capacity(nodes.capacity());
    let mut segments = Vec::with_capacity(nodes.capacity());
    for s in spans {
        let start = contour[s.start as usize];
        let end = contour[s.end as usize];
        nodes.push(MaterialPoint {
            particle: start.particle,
            body: start.body,
        });
        positions.push(start.pos);
        match s.kind {
            SegmentKind::A { particle } if end.particle != particle => {
                segments.push(Segment {
                    start: s.start,
                    end: s.end,
                    kind: s.kind,
                });
                nodes.push(MaterialPoint {
                    particle,
                    body: world_from_body[particle as usize].inverse_transform_point(&end.pos),
                });
                positions.push(end.pos);
                segments.push(Segment {
                    start: s.end,
                    end: s.end,
                    kind: SegmentKind::B {
                        start_particle: particle,
                        end_particle: end.particle,
                    },
                });
            }
            _ => segments.push(*s),
        }
    }
    (nodes, positions, segments)
}

/// The A/B types of the segments between consecutive membrane vertices (contour indices).
pub(crate) fn classify(contour: &[ContourPoint], vertices: &[u32]) -> Vec<Segment> {
    let n = contour.len();
    let m = vertices.len();
    (0..m)
        .map(|a| {
            let i = vertices[a] as usize;
            let j = vertices[(a + 1) % m] as usize;
            let (p, q) = (contour[i].particle, contour[j].particle);
            // Consecutive contour points lie along p's edge, except across a gap bridge.
            let along_edge = (i + 1) % n == j && !matches!(contour[i].kind, PointKind::Gap { .. });
            let kind = if along_edge || p == q {
                SegmentKind::A { particle: p }
            } else {
                SegmentKind::B {
                    start_particle: p,
                    end_particle: q,
                }
            };
            Segment {
                start: i as u32,
                end: j as u32,
                kind,
            }
        })
        .collect()
}

/// The boundary loads for the dimensionless stresses `s3 = σ3/k_n` (horizontal) and
/// `s1 = σ1/k_n` (vertical), compression positive, on the membrane as built. `out` is cleared
/// first; A segments give one load, B segments two.
pub fn boundary_loads(membrane: &Membrane, s3: Real, s1: Real, out: &mut Vec<BoundaryLoad>) {
    let points = membrane.points();
    boundary_loads_at(membrane, &points, s3, s1, out);
}

/// The boundary loads with the applied stress split into its isotropic part p = (σ1 + σ3)/2 and
/// its deviatoric part q = (σ1 − σ3)/2 (`p`, `q` divided by k_n): each segment carries
/// f = −p N^out − q D·N^out_ref, D = diag(−1, 1), which is −Σ·N^out when the two placements
/// coincide. `points` places the membrane vertices now (where the loads act, and the geometry
/// of the pressure part); `reference` places them in a reference state (the geometry of the
/// deviatoric part).
///
/// # Why the deviatoric part is evaluated on a reference shape
/// A pressure on a closed polygon is conservative: with A segments loaded at their midpoints and
/// B segments half at each end, the loads are exactly −p ∂A/∂(vertex), so they do the work
/// −p dA. The deviatoric traction −q D·N^out of the current shape is not the gradient of anything:
/// the load on vertex a depends on its neighbours' positions through N^out, with
/// ∂f_x(a)/∂y(a+1) = −½σ3 but ∂f_y(a+1)/∂x(a) = −½σ1 (Σ = diag(σ3, σ1)), a circulatory part
/// ½(σ1 − σ3) = q. Such a follower load can feed a boundary particle that vibrates on a closed
/// path (docs/membrane.md measured +2·10⁻² k_n ℓ0² per t0 pumped into two corner particles of a
/// 10 × 10 sample at q = 0.5 p, all of it dissipated by the dashpots, so the sample never
/// relaxes). Evaluated on a fixed reference shape, the deviatoric loads are constant vectors at
/// material points, whose work is exact: they can do no net work over a cycle.
pub fn boundary_loads_split(
    membrane: &Membrane,
    points: &[Point],
    reference: &[Point],
    p: Real,
    q: Real,
    out: &mut Vec<BoundaryLoad>,
) {
    assert_eq!(
        points.len(),
        membrane.len(),
        "one point per membrane vertex"
    );
    assert_eq!(
        reference.len(),
        membrane.len(),
        "one reference point per membrane vertex"
    );
    out.clear();
    let m = points.len();
    for (a, segment) in membrane.segments().iter().enumerate() {
        let force = split_segment_force(points, reference, a, p, q);
        push_segment_load(segment.kind, points[a], points[(a + 1) % m], force, out);
    }
}

/// The load of segment `a` (from vertex `a` to `a + 1`) in [`boundary_loads_split`]:
/// −p N^out − q D·N^out_ref.
pub fn split_segment_force(
    points: &[Point],
    reference: &[Point],
    a: usize,
    p: Real,
    q: Real,
) -> Vector {
    let m = points.len();
    let normal_out = rot_cw(&(points[(a + 1) % m] - points[a]));
    let normal_ref = rot_cw(&(reference[(a + 1) % m] - reference[a]));
    -normal_out * p - Vector::new(-q * normal_ref.x, q * normal_ref.y)
}

/// The load of one segment on its particle(s): at the midpoint (A), or half at each end (B).
fn push_segment_load(
    kind: SegmentKind,
    start: Point,
    end: Point,
    force: Vector,
    out: &mut Vec<BoundaryLoad>,
) {
    match kind {
        SegmentKind::A { particle } => out.push(BoundaryLoad {
            particle,
            point: nalgebra::center(&start, &end),
            force,
        }),
        SegmentKind::B {
            start_particle,
            end_particle,
        } => {
            out.push(BoundaryLoad {
                particle: start_particle,
                point: start,
                force: force * 0.5,
            });
            out.push(BoundaryLoad {
                particle: end_particle,
                point: end,
                force: force * 0.5,
            });
        }
    }
}

/// As [`boundary_loads`], with the membrane vertices at `points` (one per membrane vertex, e.g.
/// from [`Membrane::place`] in a later state): the segments and their owners stay those of the
/// build, the geometry is the current one. Panics if `points.len() != membrane.len()`.
pub fn boundary_loads_at(
    membrane: &Membrane,
    points: &[Point],
    s3: Real,
    s1: Real,
    out: &mut Vec<BoundaryLoad>,
) {
    assert_eq!(
        points.len(),
        membrane.len(),
        "one point per membrane vertex"
    );
    out.clear();
    let m = points.len();
    for (a, segment) in membrane.segments().iter().enumerate() {
        let (start, end) = (points[a], points[(a + 1) % m]);
        let normal_out = rot_cw(&(end - start));
        let force = -Vector::new(s3 * normal_out.x, s1 * normal_out.y);
        push_segment_load(segment.kind, start, end, force, out);
    }
}
