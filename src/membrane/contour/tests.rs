use super::*;
use crate::geometry::PolygonsError;

/// The polygon with vertices `xy`, in order.
fn polygon(xy: &[(Real, Real)]) -> Vec<Point> {
    xy.iter().map(|&(x, y)| Point::new(x, y)).collect()
}

fn square(x: Real, y: Real, size: Real) -> Vec<Point> {
    polygon(&[(x, y), (x + size, y), (x + size, y + size), (x, y + size)])
}

/// Asserts that the contour's points are `expected`, in order, within `tol`.
fn assert_points(c: &Contour, expected: &[(Real, Real)], tol: Real) {
    let pos = c.positions();
    assert_eq!(pos.len(), expected.len(), "{pos:?}");
    for (p, e) in pos.iter().zip(expected) {
        assert!((p - Point::new(e.0, e.1)).norm() < tol, "{pos:?}");
    }
}

/// Asserts that the contour passes within 1e-12 of (x, y).
fn assert_passes(c: &Contour, x: Real, y: Real) {
    let pos = c.positions();
    let near = |p: &Point| (p - Point::new(x, y)).norm() < 1e-12;
    assert!(pos.iter().any(near), "{pos:?}");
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
fn single_polygon_contour_is_the_polygon_from_its_lowest_vertex() {
    let tri = polygon(&[(0.0, 1.0), (1.0, 0.0), (2.0, 2.0)]);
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
    let expected = [
        (0.0, 0.0),
        (1.0, 0.0),
        (2.0, 0.0),
        (2.0, 1.0),
        (1.0, 1.0),
        (0.0, 1.0),
    ];
    assert_points(&c, &expected, 1e-12);
    assert_eq!(c.points()[1].kind, PointKind::Crossing { other: 0 });
    assert_eq!(c.points()[1].particle, 1);
    assert_eq!(c.points()[4].kind, PointKind::Crossing { other: 1 });
}

#[test]
fn overlapping_squares_switch_at_the_crossing_points() {
    let c = walk_of(&[square(0.0, 0.0, 1.0), square(0.5, 0.5, 1.0)]).unwrap();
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
    assert_points(&c, &expected, 1e-9);
}

#[test]
fn a_polygon_touching_at_one_point_is_walked_around() {
    // A diamond touching the right edge of the square at (1, 0.5) from outside.
    let diamond = polygon(&[(1.5, 0.0), (2.0, 0.5), (1.5, 1.0), (1.0, 0.5)]);
    let c = walk_of(&[square(0.0, 0.0, 1.0), diamond]).unwrap();
    assert_passes(&c, 2.0, 0.5);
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
    let top = polygon(&[(0.0, 1.0), (2.0, 1.0), (2.0, 2.0), (0.0, 2.0)]);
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
    let diamond = polygon(&[(0.0, 0.0), (1.0, 1.0), (0.0, 2.0), (-1.0, 1.0)]);
    let tri = polygon(&[(0.5, 0.5), (0.7, 0.2), (0.9, 0.6)]);
    let c = walk_of(&[diamond, tri]).unwrap();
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
    assert_points(&c, &expected, 1e-9);
}

#[test]
fn a_point_near_the_start_on_another_polygon_does_not_end_the_walk() {
    // A gap a little wider than the tolerance between two lower polygons that meet at the
    // lowest point: the walk goes up the gap and down its other side, passing within a few
    // tolerances of the start on the right-hand polygon, and must go on round the sample.
    let (dx, dy) = (2.5e-10, 3e-10);
    let left = polygon(&[(0.0, 0.5), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]);
    let right = polygon(&[(1.0 + dx, dy), (2.0, 0.5), (2.0, 1.0), (1.0 + dx, 1.0)]);
    let top = polygon(&[(0.0, 1.0), (2.0, 1.0), (2.0, 2.0), (0.0, 2.0)]);
    let c = walk_of(&[left, right, top]).unwrap();
    assert!(c.tolerance() < dx && c.tolerance() < dy);
    assert_passes(&c, 2.0, 0.5);
    assert_passes(&c, 0.0, 2.0);
    let area = crate::membrane::enclosed_area(&c.positions());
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
    assert!(
        matches!(
            err,
            MembraneError::Polygons(PolygonsError::BadOffsets { .. })
        ),
        "{err}"
    );
    let err = Contour::walk(&v, &[0, 4], &[], &[]).unwrap_err();
    assert!(matches!(err, MembraneError::PoseCount { .. }), "{err}");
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
