//! One Voronoi cell of the lattice sample, clipped to the sample rectangle (Sec. II).
//!
//! # Method
//! The cell of generator g is the rectangle cut by the perpendicular bisector half-planes of the
//! other generators. It is built in g's own frame (coordinates relative to g, so that round-off
//! is relative to the cell size, not to the distance from the world origin) by Sutherland–Hodgman
//! clipping, one half-plane at a time, with every edge labelled by what produced it: the
//! rectangle boundary or the generator whose bisector it lies on. The labels that survive are the
//! cell's Voronoi neighbours.
//!
//! Generators are taken ring by ring of lattice cells around g's lattice cell. After each ring,
//! let R be the largest distance from g to a vertex of the current cell. A generator q cuts the
//! cell only if some vertex v is strictly nearer to q than to g, and then
//! |q − g| ≤ |q − v| + |v − g| < 2R; so once the rings taken cover the disc of radius 2R about g
//! (or reach the rectangle's edge on that side), no generator left out can cut the cell and the
//! cell is exact. Every point of the rectangle lies in a closed lattice cell whose generator is
//! within √2 of it, so R ≤ √2 and at most three rings are ever needed: the cost per cell is
//! bounded, and the total is linear in the number of cells.
//!
//! The same bound lets the clipping start from the rectangle intersected with the square
//! [−2, 2]² about g instead of the whole rectangle, which keeps every coordinate O(1). The sides of
//! that square can never survive (they lie beyond √2); if one did, the cell is reported as an
//! internal error rather than returned wrong.

use crate::math::{Point, Real, Vector};

/// What produced an edge of a cell under construction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum EdgeOwner {
    /// The perpendicular bisector between the cell's generator and generator `.0`.
    Cell(u32),
    /// The sample rectangle [0, nx] × [0, ny].
    Boundary,
    /// A side of the starting square about the generator, which never belongs to a final cell.
    Artificial,
}

/// A convex polygon, counter-clockwise, whose edge `i` runs from `points[i]` to
/// `points[(i + 1) % n]` and was produced by `owners[i]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct LabelledPolygon {
    pub points: Vec<Point>,
    pub owners: Vec<EdgeOwner>,
}

impl LabelledPolygon {
    pub fn clear(&mut self) {
        self.points.clear();
        self.owners.clear();
    }

    fn push(&mut self, p: Point, owner: EdgeOwner) {
        self.points.push(p);
        self.owners.push(owner);
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Largest squared distance from the origin to a vertex.
    pub fn max_norm_squared(&self) -> Real {
        self.points
            .iter()
            .map(|p| p.coords.norm_squared())
            .fold(0.0, Real::max)
    }

    /// Length of edge `i`.
    pub fn edge_length(&self, i: usize) -> Real {
        let n = self.points.len();
        (self.points[(i + 1) % n] - self.points[i]).norm()
    }
}

/// A vertex closer than this to the clipping line (in length units) counts as lying on it: it is
/// kept and no intersection point is made next to it, so no edge shorter than this is created by
/// round-off. An edge this short would not count as shared anyway (`SHARED_EDGE_MIN_LENGTH`).
const ON_LINE_TOLERANCE: Real = 1e-13;

/// Consecutive vertices closer than this are merged (the zero-length edge between them dropped).
const DUPLICATE_TOLERANCE: Real = 1e-13;

/// Clips the convex polygon `input` to the half-plane {p : p·normal ≤ offset} and writes the
/// result to `output`; the edge created along the clipping line is labelled `owner`, the pieces
/// of old edges keep their labels. `normal` must not be zero.
///
/// Vertices within [`ON_LINE_TOLERANCE`] of the line count as inside. If the whole polygon is
/// outside, `output` is empty.
pub(crate) fn clip_half_plane(
    input: &LabelledPolygon,
    normal: Vector,
    offset: Real,
    owner: EdgeOwner,
    output: &mut LabelledPolygon,
) {
    #[derive(Clone, Copy, PartialEq)]
    enum Side {
        In,
        On,
        Out,
    }
    output.clear();
    let n = input.len();
    if n == 0 {
        return;
    }
    let inv_len = 1.0 / normal.norm();
    let distance = |p: &Point| (p.coords.dot(&normal) - offset) * inv_len;
    let side = |d: Real| {
        if d > ON_LINE_TOLERANCE {
            Side::Out
        } else if d < -ON_LINE_TOLERANCE {
            Side::In
        } else {
            Side::On
        }
    };
    let first = distance(&input.points[0]);
    let mut da = first;
    for a_index in 0..n {
        let b_index = (a_index + 1) % n;
        let a = input.points[a_index];
        let b = input.points[b_index];
        let db = if b_index == 0 { first } else { distance(&b) };
        let label = input.owners[a_index];
        match (side(da), side(db)) {
            (Side::In, Side::Out) => {
                output.push(a, label);
                let t = da / (da - db);
                output.push(a + (b - a) * t, owner);
            }
            (Side::In, _) => output.push(a, label),
            // The edge leaving `a` now runs along the clipping line.
            (Side::On, Side::Out) => output.push(a, owner),
            (Side::On, _) => output.push(a, label),
            (Side::Out, Side::In) => {
                let t = da / (da - db);
                output.push(a + (b - a) * t, label);
            }
            // `b` itself is emitted by the next edge.
            (Side::Out, _) => {}
        }
        da = db;
    }
}

/// Drops vertices that start an edge shorter than [`DUPLICATE_TOLERANCE`].
pub(crate) fn remove_short_edges(poly: &mut LabelledPolygon) {
    let n = poly.len();
    if n < 2 {
        return;
    }
    let keep: Vec<bool> = (0..n)
        .map(|i| poly.edge_length(i) > DUPLICATE_TOLERANCE)
        .collect();
    if keep.iter().all(|&k| k) {
        return;
    }
    let mut i = 0;
    poly.points.retain(|_| {
        i += 1;
        keep[i - 1]
    });
    let mut i = 0;
    poly.owners.retain(|_| {
        i += 1;
        keep[i - 1]
    });
}

/// The lattice and its generators, shared read-only by all cell constructions.
pub(crate) struct Lattice<'a> {
    pub nx: u32,
    pub ny: u32,
    /// Generator of lattice cell (i, j) at index `j * nx + i`.
    pub generators: &'a [Point],
}

/// Half-size of the starting square about the generator; must exceed the bound √2 on the
/// distance from a generator to any point of its cell.
const START_HALF_SIZE: Real = 2.0;

/// Scratch buffers reused across cells.
#[derive(Default)]
pub(crate) struct Scratch {
    a: LabelledPolygon,
    b: LabelledPolygon,
}

/// Why a cell could not be built (never expected; reported instead of panicking).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CellFailure {
    /// Clipping left fewer than three vertices.
    Collapsed,
    /// A side of the starting square survived, so the √2 bound was violated by round-off.
    ArtificialEdge,
}

/// Builds the Voronoi cell of lattice cell `k` in the frame of its generator (coordinates
/// relative to the generator). The result is left in `scratch` and returned by reference.
pub(crate) fn build_cell<'s>(
    lattice: &Lattice<'_>,
    k: usize,
    scratch: &'s mut Scratch,
) -> Result<&'s LabelledPolygon, CellFailure> {
    let nx = lattice.nx as i64;
    let ny = lattice.ny as i64;
    let i = (k as i64) % nx;
    let j = (k as i64) / nx;
    let g = lattice.generators[k];

    // Rectangle ∩ [g − 2, g + 2]², in g's frame.
    let (x0, x0_owner) = side_limit(-g.x, -START_HALF_SIZE, true);
    let (x1, x1_owner) = side_limit(lattice.nx as Real - g.x, START_HALF_SIZE, false);
    let (y0, y0_owner) = side_limit(-g.y, -START_HALF_SIZE, true);
    let (y1, y1_owner) = side_limit(lattice.ny as Real - g.y, START_HALF_SIZE, false);
    let Scratch { a: cur, b: next } = scratch;
    cur.clear();
    cur.push(Point::new(x0, y0), y0_owner);
    cur.push(Point::new(x1, y0), x1_owner);
    cur.push(Point::new(x1, y1), y1_owner);
    cur.push(Point::new(x0, y1), x0_owner);

    let mut r2 = cur.max_norm_squared();
    let mut w: i64 = 1;
    loop {
        for b in (j - w).max(0)..=(j + w).min(ny - 1) {
            let on_row_edge = (b - j).abs() == w;
            let mut a = (i - w).max(0);
            while a <= (i + w).min(nx - 1) {
                // Only the ring at Chebyshev distance w: inner rows visit just the two ends.
                if !on_row_edge && (a - i).abs() != w {
                    a = if a < i + w { i + w } else { a + 1 };
                    continue;
                }
                let m = (b * nx + a) as usize;
                let q = lattice.generators[m] - g;
                let q2 = q.norm_squared();
                // |q| ≥ 2R: its bisector cannot reach the cell (see the module docs).
                if q2 < 4.0 * r2 && q2 > 0.0 {
                    clip_half_plane(cur, q, 0.5 * q2, EdgeOwner::Cell(m as u32), next);
                    std::mem::swap(cur, next);
                    if cur.len() < 3 {
                        return Err(CellFailure::Collapsed);
                    }
                    r2 = cur.max_norm_squared();
                }
                a += 1;
            }
        }
        let reach = 2.0 * r2.sqrt() + 1e-9;
        // Distance from g to the edge of the window of rings ≤ w on each side, infinite where the
        // window already reaches the rectangle's edge (no generators beyond it).
        let gap = |lo_cell: i64, hi_cell: i64, coord: Real, n: i64| {
            let lo = if lo_cell <= 0 {
                Real::INFINITY
            } else {
                coord - lo_cell as Real
            };
            let hi = if hi_cell >= n - 1 {
                Real::INFINITY
            } else {
                (hi_cell + 1) as Real - coord
            };
            lo.min(hi)
        };
        let min_gap = gap(i - w, i + w, g.x, nx).min(gap(j - w, j + w, g.y, ny));
        if min_gap >= reach {
            break;
        }
        w += 1;
    }
    remove_short_edges(cur);
    if cur.len() < 3 {
        return Err(CellFailure::Collapsed);
    }
    if cur.owners.contains(&EdgeOwner::Artificial) {
        return Err(CellFailure::ArtificialEdge);
    }
    Ok(cur)
}

/// One side of the starting box: the rectangle side `rect` if it is within the square side
/// `square`, else the square side. `lower` tells which way "within" is.
fn side_limit(rect: Real, square: Real, lower: bool) -> (Real, EdgeOwner) {
    let rect_binds = if lower {
        rect >= square
    } else {
        rect <= square
    };
    if rect_binds {
        (rect, EdgeOwner::Boundary)
    } else {
        (square, EdgeOwner::Artificial)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::area_centroid;

    fn unit_square() -> LabelledPolygon {
        LabelledPolygon {
            points: vec![
                Point::new(0.0, 0.0),
                Point::new(1.0, 0.0),
                Point::new(1.0, 1.0),
                Point::new(0.0, 1.0),
            ],
            owners: vec![EdgeOwner::Boundary; 4],
        }
    }

    fn area(p: &LabelledPolygon) -> Real {
        area_centroid(&p.points, Point::origin()).0
    }

    #[test]
    fn clip_through_the_middle_keeps_half_and_labels_the_cut() {
        let mut out = LabelledPolygon::default();
        // Keep x ≤ 0.5.
        clip_half_plane(
            &unit_square(),
            Vector::new(2.0, 0.0),
            1.0,
            EdgeOwner::Cell(7),
            &mut out,
        );
        assert_eq!(out.len(), 4);
        assert!((area(&out) - 0.5).abs() < 1e-15);
        let cut: Vec<usize> = (0..4)
            .filter(|&i| out.owners[i] == EdgeOwner::Cell(7))
            .collect();
        assert_eq!(cut.len(), 1);
        let e = cut[0];
        let (p, q) = (out.points[e], out.points[(e + 1) % 4]);
        assert!((p.x - 0.5).abs() < 1e-15 && (q.x - 0.5).abs() < 1e-15);
        // The cut runs counter-clockwise: upwards on the right side of the kept half.
        assert!(q.y > p.y);
    }

    #[test]
    fn clip_diagonal_makes_a_triangle() {
        let mut out = LabelledPolygon::default();
        // Keep x + y ≤ 1: the line passes through two vertices exactly.
        clip_half_plane(
            &unit_square(),
            Vector::new(1.0, 1.0),
            1.0,
            EdgeOwner::Cell(3),
            &mut out,
        );
        assert_eq!(out.len(), 3, "{out:?}");
        assert!((area(&out) - 0.5).abs() < 1e-15);
        assert_eq!(
            out.owners
                .iter()
                .filter(|o| **o == EdgeOwner::Cell(3))
                .count(),
            1
        );
    }

    #[test]
    fn line_outside_or_touching_leaves_polygon_unchanged() {
        let mut out = LabelledPolygon::default();
        clip_half_plane(
            &unit_square(),
            Vector::new(1.0, 0.0),
            3.0,
            EdgeOwner::Cell(1),
            &mut out,
        );
        assert_eq!(out, unit_square());
        // Touching along the edge x = 1.
        clip_half_plane(
            &unit_square(),
            Vector::new(1.0, 0.0),
            1.0,
            EdgeOwner::Cell(1),
            &mut out,
        );
        assert_eq!(out, unit_square());
        // Touching at the corner (1, 1) only.
        clip_half_plane(
            &unit_square(),
            Vector::new(1.0, 1.0),
            2.0,
            EdgeOwner::Cell(1),
            &mut out,
        );
        assert_eq!(out, unit_square());
    }

    #[test]
    fn line_beyond_everything_empties_the_polygon() {
        let mut out = LabelledPolygon::default();
        clip_half_plane(
            &unit_square(),
            Vector::new(1.0, 0.0),
            -1.0,
            EdgeOwner::Cell(1),
            &mut out,
        );
        assert_eq!(out.len(), 0);
    }

    #[test]
    fn corner_cut_adds_a_vertex() {
        let mut out = LabelledPolygon::default();
        clip_half_plane(
            &unit_square(),
            Vector::new(1.0, 1.0),
            1.5,
            EdgeOwner::Cell(9),
            &mut out,
        );
        assert_eq!(out.len(), 5);
        assert!((area(&out) - (1.0 - 0.125)).abs() < 1e-15);
    }

    #[test]
    fn short_edges_are_removed_with_their_label() {
        let mut p = unit_square();
        p.points.insert(2, Point::new(1.0, 1.0 - 1e-15));
        p.owners.insert(2, EdgeOwner::Cell(5));
        // Edge 1 (→ the near-duplicate) is now ~1 long, edge 2 is 1e-15 long.
        remove_short_edges(&mut p);
        assert_eq!(p.len(), 4);
        assert!(!p.owners.contains(&EdgeOwner::Cell(5)));
    }

    #[test]
    fn lone_cell_is_the_rectangle() {
        let generators = [Point::new(0.3, 0.8)];
        let lattice = Lattice {
            nx: 1,
            ny: 1,
            generators: &generators,
        };
        let mut scratch = Scratch::default();
        let cell = build_cell(&lattice, 0, &mut scratch).unwrap();
        assert_eq!(cell.len(), 4);
        assert!(cell.owners.iter().all(|o| *o == EdgeOwner::Boundary));
        assert!((area(cell) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn two_cells_split_at_the_bisector() {
        let generators = [Point::new(0.5, 0.5), Point::new(1.5, 0.5)];
        let lattice = Lattice {
            nx: 2,
            ny: 1,
            generators: &generators,
        };
        let mut scratch = Scratch::default();
        let left = build_cell(&lattice, 0, &mut scratch).unwrap().clone();
        assert!((area(&left) - 1.0).abs() < 1e-15);
        assert_eq!(
            left.owners
                .iter()
                .filter(|o| **o == EdgeOwner::Cell(1))
                .count(),
            1
        );
        let right = build_cell(&lattice, 1, &mut scratch).unwrap();
        assert!(right.owners.contains(&EdgeOwner::Cell(0)));
    }
}
