//! The overlap kernel against an independent implementation (parry's convex polygon
//! intersection + shoelace) and its invariants: symmetry, rigid-motion invariance, bounds and
//! continuity.

use polypack::geometry::parry_bridge::{from_parry, to_parry};
use polypack::geometry::{
    ConvexPolygon, Overlap, PairHint, area_centroid, intersection_polygon, overlap, overlap_with,
};
use polypack::math::{Isometry, Point, Real, Vector};
use polypack::sample::{Sample, SampleSpec};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random convex polygon with 3–12 vertices: points at sorted random angles on an ellipse.
fn random_convex(rng: &mut impl Rng) -> ConvexPolygon {
    let n = rng.random_range(3..=12);
    loop {
        let (rx, ry) = (rng.random_range(0.3..1.5), rng.random_range(0.3..1.5));
        let mut angles: Vec<Real> = (0..n)
            .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
            .collect();
        angles.sort_by(f64::total_cmp);
        let pts: Vec<Point> = angles
            .iter()
            .map(|t| Point::new(rx * t.cos(), ry * t.sin()))
            .collect();
        if let Ok((poly, _)) = ConvexPolygon::from_world_vertices(&pts) {
            return poly;
        }
    }
}

fn parry_area(a: &[Point], b: &[Point]) -> Real {
    let pa: Vec<_> = a.iter().map(to_parry).collect();
    let pb: Vec<_> = b.iter().map(to_parry).collect();
    let mut out = Vec::new();
    parry2d_f64::transformation::convex_polygons_intersection_points(&pa, &pb, &mut out);
    if out.len() < 3 {
        return 0.0;
    }
    let pts: Vec<Point> = out.iter().map(from_parry).collect();
    area_centroid(&pts, pts[0]).0
}

struct Pair {
    a: Vec<Point>,
    ca: Point,
    b: Vec<Point>,
    cb: Point,
    area_a: Real,
    area_b: Real,
}

fn random_pair(rng: &mut impl Rng) -> Pair {
    let pa = random_convex(rng);
    let pb = random_convex(rng);
    let ia = Isometry::new(
        Vector::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)),
        rng.random_range(-3.2..3.2),
    );
    let dir = rng.random_range(0.0..std::f64::consts::TAU);
    let dist = rng.random_range(0.0..(pa.radius() + pb.radius()));
    let ib = Isometry::new(
        ia.translation.vector + Vector::new(dir.cos(), dir.sin()) * dist,
        rng.random_range(-3.2..3.2),
    );
    Pair {
        a: pa.world_vertices(&ia),
        ca: Point::from(ia.translation.vector),
        b: pb.world_vertices(&ib),
        cb: Point::from(ib.translation.vector),
        area_a: pa.area(),
        area_b: pb.area(),
    }
}

/// Relative agreement to 1e-9 on every pair whose overlap is at least 1e-6 of the smaller
/// polygon (δ/ℓ ≳ 1e-6, below the smallest σ/k_n = 1e-5 the program allows), and absolute
/// agreement to 1e-14 R² on every pair, slivers included, R being the largest vertex
/// coordinate (parry's shoelace runs in absolute coordinates and rounds at ε R²). Below that
/// size no floating-point implementation can promise 1e-9 relative: a sliver of area 5e-8 at
/// R ≈ 6 differs by 1.5e-9 relative between the two (seen on this seed), at round-off level.
#[test]
fn area_agrees_with_parry_on_ten_thousand_random_pairs() {
    let mut rng = ChaCha8Rng::seed_from_u64(20020820);
    let mut compared = 0;
    let mut slivers = 0;
    let mut worst: Real = 0.0;
    let mut worst_abs: Real = 0.0;
    while compared < 10_000 {
        let p = random_pair(&mut rng);
        let reference = parry_area(&p.a, &p.b);
        let ours = overlap(&p.a, &p.ca, &p.b, &p.cb);
        let scale = p.area_a.min(p.area_b);
        let r2 =
            p.a.iter()
                .chain(&p.b)
                .map(|q| q.coords.norm_squared())
                .fold(1.0, Real::max);
        let area = ours.map_or(0.0, |o| o.area);
        let abs = (area - reference).abs() / r2;
        assert!(
            abs < 1e-14,
            "area {area} vs parry {reference}: differs by {abs:e} R² for {:?} / {:?}",
            p.a,
            p.b
        );
        worst_abs = worst_abs.max(abs);
        if reference < 1e-6 * scale {
            slivers += usize::from(reference > 0.0);
            continue;
        }
        let rel = (area - reference).abs() / reference;
        assert!(
            rel < 1e-9,
            "area {area} vs parry {reference} (rel {rel:e}) for {:?} / {:?}",
            p.a,
            p.b
        );
        worst = worst.max(rel);
        compared += 1;
    }
    eprintln!(
        "against parry: worst relative area difference {worst:e} over {compared} pairs, \
         worst absolute {worst_abs:e} R² ({slivers} slivers compared absolutely)"
    );
}

#[test]
fn intersection_polygon_agrees_with_kernel() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..2000 {
        let p = random_pair(&mut rng);
        let Some(o) = overlap(&p.a, &p.ca, &p.b, &p.cb) else {
            continue;
        };
        let poly = intersection_polygon(&p.a, &p.b);
        let (area, c) = area_centroid(&poly, poly[0]);
        assert!((area - o.area).abs() <= 1e-10 * o.area.max(1e-3));
        if o.area > 1e-6 {
            assert!((c - o.point).norm() < 1e-8, "{c} vs {}", o.point);
        }
    }
}

fn check_symmetric(o: &Overlap, r: &Overlap) {
    let tol = 1e-9 * (1.0 + o.delta);
    assert!((o.area - r.area).abs() <= 1e-12 * o.area.max(1.0));
    assert!(
        (o.delta - r.delta).abs() <= tol,
        "{} vs {}",
        o.delta,
        r.delta
    );
    assert!((o.point - r.point).norm() <= 1e-9);
    assert!(
        (o.normal + r.normal).norm() <= 1e-9,
        "{} vs {}",
        o.normal,
        r.normal
    );
    assert!((o.chord - r.chord).abs() <= 1e-9);
}

proptest! {
    // A fixed seed keeps CI deterministic; change it to explore other cases.
    // A random run once found a case with o.area above the smaller area by more than 1e-12
    // relative (seed 14605326193012246917 of random_pair): not yet reproduced or explained.
    #![proptest_config(ProptestConfig { cases: 2000, rng_seed: proptest::test_runner::RngSeed::Fixed(20020820), ..ProptestConfig::default() })]

    #[test]
    fn swapping_flips_normal_and_keeps_the_rest(seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = random_pair(&mut rng);
        let o = overlap(&p.a, &p.ca, &p.b, &p.cb);
        let r = overlap(&p.b, &p.cb, &p.a, &p.ca);
        prop_assert_eq!(o.is_some(), r.is_some());
        if let (Some(o), Some(r)) = (o, r) {
            check_symmetric(&o, &r);
            prop_assert!((o.branch_a - r.branch_b).norm() < 1e-9);
        }
    }

    #[test]
    fn invariant_under_a_common_rigid_motion(seed in any::<u64>(), x in -50.0..50.0f64, y in -50.0..50.0f64, angle in -3.2..3.2f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = random_pair(&mut rng);
        let m = Isometry::new(Vector::new(x, y), angle);
        let a2: Vec<Point> = p.a.iter().map(|q| m * q).collect();
        let b2: Vec<Point> = p.b.iter().map(|q| m * q).collect();
        let o = overlap(&p.a, &p.ca, &p.b, &p.cb);
        let r = overlap(&a2, &(m * p.ca), &b2, &(m * p.cb));
        prop_assert_eq!(o.is_some(), r.is_some());
        if let (Some(o), Some(r)) = (o, r) {
            prop_assert!((o.area - r.area).abs() <= 1e-10 * o.area.max(1e-2));
            prop_assert!((m * o.point - r.point).norm() < 1e-8, "point {} vs {} area {:e} chord {:e} crossings {} {}", m * o.point, r.point, o.area, o.chord, o.crossings, r.crossings);
            prop_assert!((m * o.normal - r.normal).norm() < 1e-7 * (1.0 + 1.0 / o.chord));
            prop_assert!((o.delta - r.delta).abs() <= 1e-8 * (1.0 + o.delta));
            prop_assert!((m * o.branch_a - r.branch_a).norm() < 1e-8);
        }
    }

    #[test]
    fn area_bounded_by_both_polygons_and_everything_finite(seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = random_pair(&mut rng);
        if let Some(o) = overlap(&p.a, &p.ca, &p.b, &p.cb) {
            prop_assert!(o.area <= p.area_a.min(p.area_b) * (1.0 + 1e-12), "area {:e} vs {:e} {:e} crossings {}", o.area, p.area_a, p.area_b, o.crossings);
            prop_assert!(o.area > 0.0);
            for v in [o.area, o.delta, o.chord, o.point.x, o.point.y, o.normal.x, o.normal.y,
                      o.c1.x, o.c1.y, o.c2.x, o.c2.y] {
                prop_assert!(v.is_finite());
            }
            prop_assert!((o.normal.norm() - 1.0).abs() < 1e-12);
            prop_assert!(o.normal.dot(&o.tangent).abs() < 1e-12);
            // Below the chord floor (√a/4, deep overlaps) the chord is the floor, not |C1C2|.
            if o.crossings == 2 && (o.c2 - o.c1).norm() > 0.25 * o.area.sqrt() * (1.0 + 1e-9) {
                prop_assert!(((o.c2 - o.c1).norm() - o.chord).abs() < 1e-9);
                prop_assert!((o.c2 - o.c1).normalize().dot(&o.tangent) > 1.0 - 1e-9 || o.chord < 1e-6);
            }
        }
    }
}

/// Bisects the interval [s0, s1] of a one-parameter family of overlaps toward the larger jump.
/// A continuous family shrinks the jump with the interval; a discontinuity keeps it.
fn worst_jump_after_bisection(
    f: &dyn Fn(Real) -> Option<Overlap>,
    mut s0: Real,
    mut s1: Real,
    measure: &dyn Fn(&Overlap, &Overlap) -> Real,
) -> Real {
    let jump = |x: Real, y: Real| match (f(x), f(y)) {
        (Some(a), Some(b)) => measure(&a, &b),
        // Appearing or vanishing contacts must do so with δ → 0.
        (Some(a), None) | (None, Some(a)) => a.delta,
        (None, None) => 0.0,
    };
    for _ in 0..40 {
        let mid = 0.5 * (s0 + s1);
        if jump(s0, mid) >= jump(mid, s1) {
            s1 = mid;
        } else {
            s0 = mid;
        }
    }
    jump(s0, s1)
}

#[test]
fn delta_and_normal_are_continuous_as_one_polygon_slides_through_the_other() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for case in 0..200 {
        let pa = random_convex(&mut rng);
        let pb = random_convex(&mut rng);
        let a = pa.world_vertices(&Isometry::identity());
        let ca = Point::origin();
        let angle_b = rng.random_range(-3.2..3.2);
        let dir = rng.random_range(0.0..std::f64::consts::TAU);
        let offset = rng.random_range(-0.5..0.5);
        let reach = pa.radius() + pb.radius();
        let d = Vector::new(dir.cos(), dir.sin());
        let side = Vector::new(-d.y, d.x) * offset;
        let family = |s: Real| {
            let ib = Isometry::new(d * s + side, angle_b);
            let b = pb.world_vertices(&ib);
            overlap(&a, &ca, &b, &Point::from(ib.translation.vector))
        };
        let steps = 400;
        let (s_min, s_max) = (-reach * 1.05, reach * 1.05);
        let h = (s_max - s_min) / steps as Real;
        // Relative to 1 + δ: near containment δ grows large and carries round-off with it.
        let delta_jump =
            |x: &Overlap, y: &Overlap| (x.delta - y.delta).abs() / (1.0 + x.delta.abs());
        // The frame is compared through N = |S| n̂, whose continuity does not depend on |S|.
        let frame_jump =
            |x: &Overlap, y: &Overlap| (x.normal * x.chord - y.normal * y.chord).norm();
        for k in 0..steps {
            let s0 = s_min + k as Real * h;
            // Containment makes δ ∝ 1/floor: skip intervals where either end is (nearly) contained.
            let contained = [s0, s0 + h]
                .iter()
                .any(|&s| family(s).is_some_and(|o| o.crossings == 0 || o.chord < 1e-3));
            if contained {
                continue;
            }
            let jd = worst_jump_after_bisection(&family, s0, s0 + h, &delta_jump);
            let jn = worst_jump_after_bisection(&family, s0, s0 + h, &frame_jump);
            assert!(jd < 1e-9, "case {case}: δ jumps by {jd} near s = {s0}");
            assert!(jn < 1e-9, "case {case}: |S| n̂ jumps by {jn} near s = {s0}");
        }
    }
}

/// `overlap_with(.., PairHint::Overlapped)` skips the near-miss test; the clip must then reach
/// the same answer, to the last bit, for every pair: overlapping, touching, separated by a
/// hair or by a gap, and the Voronoi tiling's neighbours, whose common edges agree only up to
/// round-off (the snap's case).
#[test]
fn the_pair_hint_never_changes_the_result() {
    let bits = |o: Option<Overlap>| format!("{o:?}"); // Debug round-trips f64 exactly
    let mut apart = 0;
    let mut check = |a: &[Point], ca: &Point, b: &[Point], cb: &Point| {
        let plain = overlap(a, ca, b, cb);
        let hinted = overlap_with(a, ca, b, cb, PairHint::Overlapped);
        assert_eq!(
            bits(plain),
            bits(hinted),
            "a {a:?} at {ca:?}, b {b:?} at {cb:?}"
        );
        assert_eq!(
            bits(plain),
            bits(overlap_with(a, ca, b, cb, PairHint::Unknown))
        );
        apart += usize::from(plain.is_none());
    };
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    for _ in 0..100_000 {
        let p = random_pair(&mut rng);
        check(&p.a, &p.ca, &p.b, &p.cb);
    }
    // Pairs just apart and just touching: B moved out along the line of centroids until it
    // no longer overlaps, then back by 0, 1e-15 and 1e-9 of the distance.
    for _ in 0..20_000 {
        let p = random_pair(&mut rng);
        let d = p.cb - p.ca;
        let (mut lo, mut hi) = (0.0, 3.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let b: Vec<Point> = p.b.iter().map(|v| v + d * mid).collect();
            if overlap(&p.a, &p.ca, &b, &(p.cb + d * mid)).is_some() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        for back in [0.0, 1e-15, 1e-9] {
            let s = hi - back;
            let b: Vec<Point> = p.b.iter().map(|v| v + d * s).collect();
            check(&p.a, &p.ca, &b, &(p.cb + d * s));
        }
    }
    // The tiling as generated (neighbours touch along edges shared up to round-off), then
    // compressed by 0.1 % and by 1 % toward its centre.
    let sample = Sample::generate(&SampleSpec {
        nx: 12,
        ny: 12,
        seed: 5,
    })
    .expect("a sample");
    let centre = Point::new(6.0, 6.0);
    for scale in [1.0, 0.999, 0.99] {
        let placed: Vec<(Vec<Point>, Point)> = sample
            .polygons
            .iter()
            .zip(&sample.positions)
            .map(|(shape, x)| {
                let x = centre + (x - centre) * scale;
                (shape.world_vertices(&Isometry::new(x.coords, 0.0)), x)
            })
            .collect();
        for (i, (a, ca)) in placed.iter().enumerate() {
            for (b, cb) in &placed[i + 1..] {
                if (cb - ca).norm() < 3.0 {
                    check(a, ca, b, cb);
                    check(b, cb, a, ca);
                }
            }
        }
    }
    // The pairs the skipped test could have settled, those that do not overlap, are many.
    assert!(apart > 30_000, "{apart}");
}
