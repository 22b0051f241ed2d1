//! Boundary loads f = −Σ·N^out (Sec. II B, docs/design.md §2): a closed membrane under a constant
//! symmetric stress is in equilibrium (zero net force and torque), the top half carries the
//! vertical load across the sample width, and each load sits on the particle it is applied to.

#[path = "membrane_support.rs"]
mod support;

use std::f64::consts::PI;

use polypack::math::{Point, Real, Vector, cross};
use polypack::membrane::{
    BoundaryLoad, DEFAULT_THETA_TH, Membrane, SegmentKind, boundary_loads, boundary_loads_at,
};
use support::*;

fn loads(m: &Membrane, s3: Real, s1: Real) -> Vec<BoundaryLoad> {
    let mut out = vec![BoundaryLoad {
        particle: 99_999,
        point: Point::origin(),
        force: Vector::zeros(),
    }];
    boundary_loads(m, s3, s1, &mut out);
    out
}

fn net(loads: &[BoundaryLoad], about: Point) -> (Vector, Real) {
    loads.iter().fold((Vector::zeros(), 0.0), |(f, t), l| {
        (f + l.force, t + cross(&(l.point - about), &l.force))
    })
}

fn membranes() -> Vec<(String, Membrane)> {
    let mut all = Vec::new();
    for theta in [PI, DEFAULT_THETA_TH] {
        all.push((
            format!("tiling θ={theta:.3}"),
            tiling(10, 10, 1).membrane(theta),
        ));
        for seed in [1, 2, 3] {
            all.push((
                format!("perturbed {seed} θ={theta:.3}"),
                perturbed(10, 10, seed, 0.01, 0.01).membrane(theta),
            ));
        }
        all.push((
            format!("squeezed θ={theta:.3}"),
            squeezed(10, 10, 4, 0.995, 0.01, 0.005).membrane(theta),
        ));
    }
    all
}

#[test]
fn constant_stress_gives_zero_net_force_and_torque() {
    let about = [
        Point::origin(),
        Point::new(5.0, 5.0),
        Point::new(-30.0, 170.0),
    ];
    for (name, m) in membranes() {
        for (s3, s1) in [(1e-3, 1e-3), (1e-3, 2.5e-3), (4e-3, 1e-4), (0.0, 1e-3)] {
            let l = loads(&m, s3, s1);
            assert!(l.iter().all(|l| l.particle != 99_999), "out is cleared");
            for o in about {
                let (f, t) = net(&l, o);
                // Round-off relative to the load scale s·perimeter and its lever arm.
                let scale = s3.max(s1) * 40.0;
                let arm = (o - Point::new(5.0, 5.0)).norm() + 10.0;
                assert!(
                    f.norm() < 1e-14 * scale,
                    "{name} ({s3}, {s1}): net force {f:?}"
                );
                assert!(
                    t.abs() < 1e-14 * scale * arm,
                    "{name} ({s3}, {s1}): torque {t} about {o:?}"
                );
            }
        }
    }
}

#[test]
fn the_top_half_carries_the_vertical_load_across_the_width() {
    let (s3, s1) = (1e-3, 3e-3);
    // The tiling: the top face is y = 10, the sides are vertical, so the split is exact.
    let m = tiling(10, 10, 1).membrane(DEFAULT_THETA_TH);
    let l = loads(&m, s3, s1);
    let top: Vector = l.iter().filter(|l| l.point.y > 5.0).map(|l| l.force).sum();
    assert!((top.y + s1 * 10.0).abs() < 1e-15, "{top:?}");
    let bottom: Vector = l.iter().filter(|l| l.point.y < 5.0).map(|l| l.force).sum();
    assert!((bottom.y - s1 * 10.0).abs() < 1e-15, "{bottom:?}");
    // Loads on the top face push down, on the bottom face up, on the sides inward.
    for load in &l {
        let p = load.point;
        // The B segments that join the two nodes of a crossing point (Membrane's docs) have zero
        // length at the build, so their loads are zero; every other load on a face pushes in.
        let joining = load.force == Vector::zeros();
        if p.y > 10.0 - 1e-12 && p.x > 1e-12 && p.x < 10.0 - 1e-12 {
            assert!((load.force.y < 0.0 || joining) && load.force.x.abs() < 1e-18);
        }
        if p.x < 1e-12 && p.y > 1e-12 && p.y < 10.0 - 1e-12 {
            assert!((load.force.x > 0.0 || joining) && load.force.y.abs() < 1e-18);
        }
    }

    // Perturbed samples: the top half's vertical load is s1 times the membrane's width at
    // mid-height, up to the loads of the segments that straddle the cut.
    for seed in [1, 2, 3, 4] {
        let m = perturbed(10, 10, seed, 0.01, 0.01).membrane(DEFAULT_THETA_TH);
        let pts = m.points();
        let mid = {
            let (lo, hi) = pts
                .iter()
                .fold((Real::INFINITY, -Real::INFINITY), |(lo, hi), p| {
                    (lo.min(p.y), hi.max(p.y))
                });
            0.5 * (lo + hi)
        };
        let longest = (0..pts.len())
            .map(|a| (pts[(a + 1) % pts.len()] - pts[a]).norm())
            .fold(0.0, Real::max);
        let l = loads(&m, s3, s1);
        let top: Vector = l.iter().filter(|l| l.point.y > mid).map(|l| l.force).sum();
        let (w, _) = m.extents();
        assert!(
            (top.y + s1 * w).abs() < s1 * (0.1 + longest),
            "seed {seed}: top {top:?}, width {w}"
        );
        assert!(top.x.abs() < s3 * longest, "seed {seed}: {top:?}");
    }
}

#[test]
fn loads_sit_on_their_particles_and_name_the_touching_ones() {
    for seed in [1, 2, 3] {
        let packing = perturbed(10, 10, seed, 0.01, 0.01);
        let m = packing.membrane(DEFAULT_THETA_TH);
        let pts = m.points();
        for (a, seg) in m.segments().iter().enumerate() {
            let (start, end) = (pts[a], pts[(a + 1) % pts.len()]);
            match seg.kind {
                SegmentKind::A { particle } => {
                    let poly = packing.polygon(particle);
                    assert!(
                        distance_to_boundary(&start, poly) < 1e-9,
                        "seed {seed} seg {a}"
                    );
                    assert!(
                        distance_to_boundary(&end, poly) < 1e-9,
                        "seed {seed} seg {a}"
                    );
                }
                SegmentKind::B {
                    start_particle,
                    end_particle,
                } => {
                    assert_ne!(start_particle, end_particle);
                    assert!(distance_to_boundary(&start, packing.polygon(start_particle)) < 1e-9);
                    assert!(distance_to_boundary(&end, packing.polygon(end_particle)) < 1e-9);
                }
            }
        }
        let touching = m.touching_particles();
        assert!(touching.windows(2).all(|w| w[0] < w[1]));
        let mut loaded: Vec<u32> = loads(&m, 1e-3, 1e-3).iter().map(|l| l.particle).collect();
        loaded.sort_unstable();
        loaded.dedup();
        assert_eq!(touching, loaded);
        // Each load's segment count: A gives one load, B two.
        let expected: usize = m
            .segments()
            .iter()
            .map(|s| match s.kind {
                SegmentKind::A { .. } => 1,
                SegmentKind::B { .. } => 2,
            })
            .sum();
        assert_eq!(loads(&m, 1e-3, 1e-3).len(), expected);
    }
}

#[test]
fn loads_follow_the_material_points_into_a_new_state() {
    let packing = perturbed(10, 10, 5, 0.01, 0.01);
    let m = packing.membrane(DEFAULT_THETA_TH);
    let mut placed = Vec::new();
    m.place(&packing.poses, &mut placed);
    let mut a = Vec::new();
    boundary_loads_at(&m, &placed, 1e-3, 2e-3, &mut a);
    let b = loads(&m, 1e-3, 2e-3);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.particle, y.particle);
        assert!((x.point - y.point).norm() < 1e-12 && (x.force - y.force).norm() < 1e-15);
    }
    // Rigidly turned and shifted, the whole membrane keeps its equilibrium.
    let motion = polypack::math::Isometry::new(Vector::new(3.0, -1.0), 0.3);
    let moved: Vec<_> = packing.poses.iter().map(|p| motion * p).collect();
    m.place(&moved, &mut placed);
    boundary_loads_at(&m, &placed, 1e-3, 2e-3, &mut a);
    let (f, t) = net(&a, Point::new(1.0, 2.0));
    assert!(f.norm() < 1e-15 && t.abs() < 1e-13, "{f:?} {t}");
}
