//! The membrane wraps particles that have lost their contacts with the packing
//! (`Contour::walk_wrapping`, Sec. II B: the membrane "surrounds the sample"): a corner cell of
//! the tiling moved off the packing is wrapped over its far side and pushed back; one moved
//! farther than `MAX_WRAPPED_GAP` has left the packing; a cell shrunk inside its pore is a
//! rattler the membrane cannot touch. The paper's walk alone (`Contour::walk`) drops them all.

#[path = "membrane_support.rs"]
mod support;

use polypack::math::{Isometry, Point, Real, Vector, cross};
use polypack::membrane::{
    Contour, DEFAULT_THETA_TH, MAX_WRAPPED_GAP, Membrane, PointKind, SegmentKind, boundary_loads,
};
use support::*;

/// The 10 × 10 tiling of seed 1 with particle `k` moved by `shift`.
fn moved(k: usize, shift: Vector) -> Packing {
    let s = sample(10, 10, 1);
    let mut poses: Vec<Isometry> = (0..s.len()).map(|i| s.world_from_body(i)).collect();
    poses[k] = Isometry::new(
        poses[k].translation.vector + shift,
        poses[k].rotation.angle(),
    );
    let mut p = packing_with_poses(&s, poses);
    // Candidate pairs with a margin wide enough to see the gap (the engine's neighbour list
    // has a skin; the wrapping does not depend on pairs across the gap).
    p.pairs = aabb_pairs(&p.vertices, &p.offsets, 0.1);
    p
}

fn build(p: &Packing) -> Membrane {
    Membrane::build(
        &p.vertices,
        &p.offsets,
        &p.poses,
        &p.pairs,
        DEFAULT_THETA_TH,
    )
    .expect("the membrane builds")
}

#[test]
fn a_corner_cell_off_the_packing_is_wrapped_over_its_far_side_and_pushed_back() {
    // Cell 0 is the bottom-left corner; move it out diagonally by 0.02 so it touches nothing.
    let out = Vector::new(-1.0, -1.0).normalize();
    let p = moved(0, out * 0.02);
    let plain = Contour::walk(&p.vertices, &p.offsets, &p.poses, &p.pairs).unwrap();
    assert_eq!(plain.detached(), &[0], "the paper's walk drops the cell");

    let m = build(&p);
    let c = m.contour();
    assert_eq!(c.wrapped(), &[0]);
    assert!(c.detached().is_empty() && c.enclosed().is_empty());
    // Two gap bridges: onto the cell and back.
    let gaps = c
        .points()
        .iter()
        .filter(|q| matches!(q.kind, PointKind::Gap { .. }))
        .count();
    assert_eq!(gaps, 2, "{:?}", c.points());
    // Only the far side is on the contour: no contour point of cell 0 lies in the gap, i.e.
    // every one is at least as far out (along `out`) as the cell's nearest point to the packing.
    let cell = p.polygon(0);
    let nearest = cell
        .iter()
        .map(|v| v.coords.dot(&-out))
        .fold(Real::NEG_INFINITY, Real::max);
    for q in c.points().iter().filter(|q| q.particle == 0) {
        assert!(
            q.pos.coords.dot(&-out) <= nearest + 1e-12,
            "{q:?} faces the gap"
        );
    }
    // The membrane loads it and pushes it back towards the packing.
    let mut loads = Vec::new();
    boundary_loads(&m, 3e-3, 6e-3, &mut loads);
    let push: Vector = loads
        .iter()
        .filter(|l| l.particle == 0)
        .map(|l| l.force)
        .sum();
    assert!(
        push.norm() > 0.0 && push.dot(&-out) > 0.5 * push.norm(),
        "push {push:?}"
    );
    // And the whole membrane stays in equilibrium.
    let total: Vector = loads.iter().map(|l| l.force).sum();
    let scale: Real = loads.iter().map(|l| l.force.norm()).sum();
    assert!(total.norm() < 1e-14 * scale);
    let torque: Real = loads.iter().map(|l| cross(&l.point.coords, &l.force)).sum();
    assert!(torque.abs() < 1e-13 * scale * 10.0);
    // Every load sits on its particle's boundary (the bridges' ends are on their particles).
    for l in &loads {
        let d = distance_to_boundary(&l.point, p.polygon(l.particle));
        let on_a_segment = m
            .segments()
            .iter()
            .any(|s| matches!(s.kind, SegmentKind::A { particle } if particle == l.particle));
        assert!(
            d < 1e-9 || on_a_segment,
            "load {l:?} off its particle by {d}"
        );
    }
}

#[test]
fn a_cell_farther_than_the_largest_bridged_gap_has_left_the_packing() {
    let out = Vector::new(-1.0, -1.0).normalize();
    // Mean bounding-box diagonal of the tiling's cells is about 1.5 cells.
    let p = moved(0, out * (2.0 * MAX_WRAPPED_GAP * 1.6));
    let m = build(&p);
    assert_eq!(m.contour().detached(), &[0]);
    assert!(m.contour().wrapped().is_empty());
    assert!(!m.touching_particles().contains(&0));
}

#[test]
fn a_rattler_in_a_pore_is_enclosed_not_wrapped() {
    // Shrink interior cell 55 about its centroid: it touches nothing and lies inside the outline.
    let mut p = tiling(10, 10, 1);
    let (a, b) = (p.offsets[55], p.offsets[56]);
    let centroid = Point::from(p.poses[55].translation.vector);
    for v in &mut p.vertices[a..b] {
        *v = centroid + (*v - centroid) * 0.9;
    }
    p.pairs = aabb_pairs(&p.vertices, &p.offsets, 0.1);
    let m = build(&p);
    assert_eq!(m.contour().enclosed(), &[55]);
    assert!(m.contour().wrapped().is_empty() && m.contour().detached().is_empty());
    assert!(!m.touching_particles().contains(&55));
}
