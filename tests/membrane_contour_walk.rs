//! The boundary contour walk (Sec. II B, Fig. 2) on real samples: the exact Voronoi tiling, whose
//! contour is the sample rectangle, and tilings whose polygons were randomly rotated and shifted
//! so that neighbours overlap slightly or open gaps.

#[path = "membrane_support.rs"]
mod support;

use polypack::math::{Point, Real};
use polypack::membrane::{Contour, MembraneError, PointKind};
use support::*;

/// Properties every contour must have: it starts at the lowest vertex of the main cluster, every
/// point lies on the boundary of its particle at the body point the pose gives, and the piece to
/// the next point runs along the recorded edge of that particle.
fn check_contour_structure(packing: &Packing, contour: &Contour, tol: Real) {
    let pts = contour.points();
    let n = pts.len();
    assert!(n >= 3);
    let lowest = (0..packing.len() as u32)
        .filter(|k| !contour.detached().contains(k))
        .flat_map(|k| packing.polygon(k).iter().map(|p| p.y))
        .fold(Real::INFINITY, Real::min);
    assert!(
        pts[0].pos.y <= lowest + tol,
        "start {:?} not lowest",
        pts[0].pos
    );
    for (k, c) in pts.iter().enumerate() {
        let poly = packing.polygon(c.particle);
        assert!(
            distance_to_boundary(&c.pos, poly) <= tol,
            "point {k} {:?} is not on particle {}",
            c.pos,
            c.particle
        );
        let placed = packing.poses[c.particle as usize] * c.body;
        assert!((placed - c.pos).norm() <= 1e-12, "body point of {k}");
        let e = c.edge as usize;
        let (a, b) = (poly[e], poly[(e + 1) % poly.len()]);
        let next = pts[(k + 1) % n].pos;
        assert!(
            distance_to_segment(&c.pos, &a, &b) <= tol && distance_to_segment(&next, &a, &b) <= tol,
            "piece {k}→{} does not run along edge {e} of particle {}",
            (k + 1) % n,
            c.particle
        );
        if let PointKind::Crossing { other } = c.kind {
            assert!(distance_to_boundary(&c.pos, packing.polygon(other)) <= 1e3 * tol);
        }
    }
}

/// Independent check that a simple closed contour is the outer boundary of the union of the main
/// cluster: no contour point or piece lies inside any polygon (it is on the union's boundary),
/// and every vertex of the cluster is inside the contour or on it (it is the outer boundary).
fn check_outer_boundary(packing: &Packing, contour: &Contour, tol: Real) {
    assert_eq!(self_intersection(&contour.positions()), None);
    check_outer_boundary_up_to_tolerance(packing, contour, tol);
}

/// [`check_outer_boundary`] without exact simplicity: for perturbations at the scale of the walk's
/// tolerance, where the walls of a gap narrower than that may cross by less than it.
fn check_outer_boundary_up_to_tolerance(packing: &Packing, contour: &Contour, tol: Real) {
    let pos = contour.positions();
    let n = pos.len();
    for k in 0..n {
        let (a, b) = (pos[k], pos[(k + 1) % n]);
        for probe in [
            a,
            a + (b - a) * 0.25,
            nalgebra::center(&a, &b),
            a + (b - a) * 0.75,
        ] {
            for q in 0..packing.len() as u32 {
                let depth = depth_inside(&probe, packing.polygon(q));
                assert!(
                    depth <= tol,
                    "piece {k} at {probe:?} is {depth} inside particle {q}"
                );
            }
        }
    }
    for q in (0..packing.len() as u32).filter(|q| !contour.detached().contains(q)) {
        for v in packing.polygon(q) {
            let on = (0..n).any(|k| distance_to_segment(v, &pos[k], &pos[(k + 1) % n]) <= tol);
            assert!(
                on || winding_number(v, &pos) == 1,
                "vertex {v:?} of {q} outside"
            );
        }
    }
    for &q in contour.detached() {
        // Detached particles really are apart from the cluster: none touches a cluster member.
        for p in (0..packing.len() as u32).filter(|p| !contour.detached().contains(p)) {
            let gap = packing
                .polygon(q)
                .iter()
                .map(|v| depth_inside(v, packing.polygon(p)))
                .fold(-Real::INFINITY, Real::max);
            assert!(gap < 0.0, "detached {q} touches {p}");
        }
    }
}

#[test]
fn tiling_contour_is_the_sample_rectangle() {
    for (nx, ny, seed) in [
        (10, 10, 1),
        (10, 10, 2),
        (10, 10, 7),
        (7, 13, 3),
        (32, 32, 5),
    ] {
        let packing = tiling(nx, ny, seed);
        let contour = packing.walk();
        let (w, h) = (nx as Real, ny as Real);
        for c in contour.points() {
            let p = c.pos;
            let off =
                p.x.abs()
                    .min((p.x - w).abs())
                    .min(p.y.abs())
                    .min((p.y - h).abs());
            let inside = p.x >= -1e-12 && p.x <= w + 1e-12 && p.y >= -1e-12 && p.y <= h + 1e-12;
            assert!(
                off <= 1e-12 && inside,
                "{nx}x{ny}/{seed}: {p:?} off the rectangle"
            );
        }
        let area = shoelace(&contour.positions());
        assert!((area - w * h).abs() < 1e-9, "{nx}x{ny}/{seed}: area {area}");
        check_outer_boundary(&packing, &contour, 1e-9);
        assert!((contour.points()[0].pos - Point::origin()).norm() < 1e-12);
        assert!(contour.detached().is_empty());
        assert_eq!(self_intersection(&contour.positions()), None);
        check_contour_structure(&packing, &contour, 1e-9);

        // Exactly the cells with an edge on the rectangle are on the contour.
        let s = sample(nx, ny, seed);
        let mut on_contour: Vec<u32> = contour.points().iter().map(|c| c.particle).collect();
        on_contour.sort_unstable();
        on_contour.dedup();
        let boundary: Vec<u32> = (0..s.len() as u32)
            .filter(|&k| s.touches_boundary(k as usize))
            .collect();
        assert_eq!(on_contour, boundary, "{nx}x{ny}/{seed}");
    }
}

#[test]
fn perturbed_tiling_contour_closes_and_is_simple() {
    // Independent shifts open about half of the contacts: gaps become fjords of the contour and
    // some corner cells, even small groups, come loose from the main cluster.
    for seed in 1..=12 {
        let packing = perturbed(10, 10, seed, 0.01, 0.01);
        let contour = packing.walk();
        assert_eq!(self_intersection(&contour.positions()), None, "seed {seed}");
        check_outer_boundary(&packing, &contour, 1e-9);
        check_contour_structure(&packing, &contour, 1e-9);
        // Any overlap means there are real crossings (not only shared vertices).
        assert!(
            contour
                .points()
                .iter()
                .any(|c| matches!(c.kind, PointKind::Crossing { .. })),
            "seed {seed}"
        );
    }
}

#[test]
fn squeezed_and_perturbed_tiling_is_one_cluster_with_the_area_of_the_outline() {
    // Squeezed by 0.5 % about the centre, every contact overlaps; the outline moves by ≤ 0.03 + 0.01.
    for seed in 1..=8 {
        let packing = squeezed(10, 10, seed, 0.995, 0.01, 0.005);
        let contour = packing.walk();
        assert!(
            contour.detached().is_empty(),
            "seed {seed}: {:?}",
            contour.detached()
        );
        check_outer_boundary(&packing, &contour, 1e-9);
        check_contour_structure(&packing, &contour, 1e-9);
        let area = shoelace(&contour.positions());
        let squeezed_area = 100.0 * 0.995 * 0.995;
        assert!(
            (area - squeezed_area).abs() < 40.0 * 0.02,
            "seed {seed}: area {area}"
        );
    }
}

#[test]
fn larger_perturbations_and_samples_still_close() {
    for (nx, ny, seed, angle, shift) in [
        (32, 32, 1, 0.01, 0.01),
        (20, 10, 2, 0.03, 0.02),
        (10, 10, 3, 0.05, 0.0),
        (10, 10, 4, 0.0, 0.03),
    ] {
        let packing = perturbed(nx, ny, seed, angle, shift);
        let contour = packing.walk();
        check_outer_boundary(&packing, &contour, 1e-9);
        check_contour_structure(&packing, &contour, 1e-9);
    }
}

#[test]
fn pairs_given_twice_or_reversed_change_nothing() {
    let packing = perturbed(10, 10, 9, 0.01, 0.01);
    let reference = packing.walk();
    let mut pairs: Vec<(u32, u32)> = packing.pairs.iter().map(|&(i, j)| (j, i)).collect();
    pairs.extend_from_slice(&packing.pairs);
    let again = Contour::walk(&packing.vertices, &packing.offsets, &packing.poses, &pairs).unwrap();
    assert_eq!(again, reference);
}

#[test]
fn a_polygon_that_flew_away_is_detached_and_ignored() {
    let s = sample(10, 10, 1);
    let mut poses: Vec<_> = (0..s.len()).map(|k| s.world_from_body(k)).collect();
    // A corner cell far below the sample: it is the lowest polygon, but not in the main cluster.
    poses[0].translation.vector.y -= 50.0;
    let packing = packing_with_poses(&s, poses);
    let contour = packing.walk();
    assert_eq!(contour.detached(), &[0]);
    assert!(contour.points().iter().all(|c| c.particle != 0));
    assert!(contour.points()[0].pos.y.abs() < 1e-12);
    assert_eq!(self_intersection(&contour.positions()), None);
    // The rest of the tiling: 100 minus the corner cell's area.
    let area = shoelace(&contour.positions());
    assert!(
        (area - (100.0 - s.polygons[0].area())).abs() < 1e-9,
        "{area}"
    );
}

#[test]
fn a_non_finite_polygon_is_named() {
    let mut packing = tiling(4, 4, 1);
    let k = 5;
    packing.vertices[packing.offsets[k] + 1].y = Real::NAN;
    let err = Contour::walk(
        &packing.vertices,
        &packing.offsets,
        &packing.poses,
        &packing.pairs,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            MembraneError::NonFiniteVertex {
                particle: 5,
                vertex: 1,
                ..
            }
        ),
        "{err}"
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

    /// Random samples, squeezes and perturbations: the walk always closes on the outer boundary.
    #[test]
    fn random_packings_give_the_outer_boundary(
        nx in 2u32..14,
        ny in 2u32..14,
        seed in 0u64..1_000_000,
        squeeze in 0.97f64..=1.0,
        angle in 0.0f64..0.05,
        shift in 0.0f64..0.03,
    ) {
        let packing = squeezed(nx, ny, seed, squeeze, angle, shift);
        let contour = packing.walk();
        check_outer_boundary(&packing, &contour, 1e-9);
        check_contour_structure(&packing, &contour, 1e-9);
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

    /// Squeezes, rotations and shifts at every scale from far below the walk's tolerance (1e-10 of
    /// the polygon size) to a fifth of a cell: the walk closes on the outer boundary, exactly
    /// simple once the perturbation is well above the tolerance.
    #[test]
    fn random_packings_at_every_scale_give_the_outer_boundary(
        nx in 1u32..12,
        ny in 1u32..12,
        seed in 0u64..1_000_000,
        squeeze_exp in -13.0f64..-0.9,
        angle_exp in -13.0f64..-0.7,
        shift_exp in -13.0f64..-0.9,
        squeeze_on in proptest::bool::ANY,
    ) {
        let squeeze = if squeeze_on { 1.0 - 10f64.powf(squeeze_exp) } else { 1.0 };
        let packing = squeezed(nx, ny, seed, squeeze, 10f64.powf(angle_exp), 10f64.powf(shift_exp));
        let contour = packing.walk();
        let coarse = angle_exp > -7.0 || shift_exp > -7.0 || (squeeze_on && squeeze_exp > -7.0);
        if coarse {
            check_outer_boundary(&packing, &contour, 1e-9);
            check_contour_structure(&packing, &contour, 1e-9);
        } else {
            check_outer_boundary_up_to_tolerance(&packing, &contour, 1e-8);
            check_contour_structure(&packing, &contour, 1e-8);
        }
    }
}
