//! The membrane of Fig. 3: with θ_th = π it is the convex hull of the contour (checked against an
//! independent monotone-chain hull), and lowering θ_th only adds contour points to it.

#[path = "membrane_support.rs"]
mod support;

use std::f64::consts::PI;

use polypack::math::Real;
use polypack::membrane::{DEFAULT_THETA_TH, Membrane};
use support::*;

const THRESHOLDS: [Real; 5] = [PI, 0.75 * PI, 0.5 * PI, 0.25 * PI, 0.125 * PI];

fn packings() -> Vec<(String, Packing)> {
    let mut all = Vec::new();
    for seed in [1, 2, 3] {
        all.push((format!("tiling 10x10/{seed}"), tiling(10, 10, seed)));
    }
    all.push(("tiling 7x13/4".into(), tiling(7, 13, 4)));
    for seed in [1, 2, 3, 4, 5, 6] {
        all.push((
            format!("perturbed 10x10/{seed}"),
            perturbed(10, 10, seed, 0.01, 0.01),
        ));
    }
    all.push(("perturbed 32x32/7".into(), perturbed(32, 32, 7, 0.01, 0.01)));
    for seed in [1, 2] {
        all.push((
            format!("squeezed 10x10/{seed}"),
            squeezed(10, 10, seed, 0.995, 0.01, 0.005),
        ));
    }
    all.push((
        "perturbed 10x10/8 coarse".into(),
        perturbed(10, 10, 8, 0.05, 0.03),
    ));
    all
}

/// The contour indices the membrane touches, as a sorted set.
fn vertex_set(m: &Membrane) -> Vec<u32> {
    m.vertex_indices().to_vec()
}

#[test]
fn pi_gives_exactly_the_convex_hull() {
    for (name, packing) in packings() {
        let m = packing.membrane(PI);
        let contour = m.contour().positions();
        let hull = monotone_chain(&contour);
        // The hull's corners and every contour point on a hull edge (bending angle π), nothing else.
        let expected: Vec<u32> = (0..contour.len() as u32)
            .filter(|&k| distance_to_boundary(&contour[k as usize], &hull) <= 1e-9)
            .collect();
        assert_eq!(vertex_set(&m), expected, "{name}");
        for corner in &hull {
            assert!(
                m.points().iter().any(|p| p == corner),
                "{name}: corner {corner:?} missing"
            );
        }
        let (area, hull_area) = (shoelace(&m.points()), shoelace(&hull));
        assert!(
            (area - hull_area).abs() < 1e-9 * hull_area,
            "{name}: {area} vs {hull_area}"
        );
    }
}

#[test]
fn lowering_the_threshold_only_adds_points() {
    for (name, packing) in packings() {
        let mut previous: Option<Vec<u32>> = None;
        let mut counts = Vec::new();
        for theta in THRESHOLDS {
            let m = packing.membrane(theta);
            let set = vertex_set(&m);
            assert!(
                set.windows(2).all(|w| w[0] < w[1]),
                "{name}: not increasing"
            );
            assert_eq!(set[0], 0, "{name}: does not start at the lowest point");
            if let Some(prev) = &previous {
                let missing: Vec<_> = prev
                    .iter()
                    .filter(|k| set.binary_search(k).is_err())
                    .collect();
                assert!(missing.is_empty(), "{name}, θ = {theta}: lost {missing:?}");
            }
            // Every membrane point is a contour point, on its own particle's boundary.
            let contour = m.contour().positions();
            for (a, p) in m.vertex_positions().iter().enumerate() {
                assert_eq!(*p, contour[set[a] as usize]);
                let owner = m.vertex(a).particle;
                assert!(
                    distance_to_boundary(p, packing.polygon(owner)) <= 1e-9,
                    "{name}"
                );
            }
            counts.push(set.len());
            previous = Some(set);
        }
        if !name.starts_with("tiling") {
            // A rough outline has dents the lower thresholds reach.
            assert!(counts[3] > counts[0], "{name}: {counts:?}");
        }
    }
}

#[test]
fn the_membrane_encloses_the_contour_at_the_default_threshold() {
    // Not guaranteed by the paper's algorithm in general, but on these packings a membrane that
    // cut through the sample would be a bug: its area must not be below the contour's, and at
    // θ_th → 0 it is the contour itself.
    for (name, packing) in packings() {
        let m = packing.membrane(DEFAULT_THETA_TH);
        let contour_area = shoelace(&m.contour().positions());
        assert!(shoelace(&m.points()) >= contour_area - 1e-9, "{name}");
        let all = packing.membrane(0.0);
        assert_eq!(all.vertex_indices().len(), all.contour().len(), "{name}");
    }
}

#[test]
fn bad_thresholds_are_refused() {
    let packing = tiling(4, 4, 1);
    for theta in [-0.1, PI + 1e-9, Real::NAN, Real::INFINITY] {
        let err = Membrane::build(
            &packing.vertices,
            &packing.offsets,
            &packing.poses,
            &packing.pairs,
            theta,
        )
        .unwrap_err();
        assert!(err.to_string().contains("θ_th"), "{err}");
    }
}
