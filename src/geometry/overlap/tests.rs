use super::*;
use crate::geometry::area_centroid;

fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> Vec<Point> {
    vec![
        Point::new(x0, y0),
        Point::new(x1, y0),
        Point::new(x1, y1),
        Point::new(x0, y1),
    ]
}

fn center(p: &[Point]) -> Point {
    area_centroid(p, p[0]).1
}

fn ov(a: &[Point], b: &[Point]) -> Option<Overlap> {
    overlap(a, &center(a), b, &center(b))
}

#[test]
fn strip_between_two_squares() {
    // B (taller than A) overlaps A's right side by a vertical strip of width w.
    let w = 0.1;
    let a = rect(0.0, 0.0, 1.0, 1.0);
    let b = rect(1.0 - w, -0.5, 2.0 - w, 1.5);
    let o = ov(&a, &b).unwrap();
    assert!((o.area - w).abs() < 1e-14);
    assert!((o.chord - 1.0).abs() < 1e-14);
    assert!((o.delta - w).abs() < 1e-14);
    assert!((o.point - Point::new(1.0 - w / 2.0, 0.5)).norm() < 1e-14);
    assert_eq!(o.crossings, 2);
    assert!((o.c1 - Point::new(1.0 - w, 0.0)).norm() < 1e-14);
    assert!((o.c2 - Point::new(1.0 - w, 1.0)).norm() < 1e-14);
    assert!((o.normal - Vector::x()).norm() < 1e-14);
    assert!((o.tangent - Vector::y()).norm() < 1e-14);
    assert!((o.branch_a - Vector::new(0.5 - w / 2.0, 0.0)).norm() < 1e-14);
    assert!((o.branch_b - Vector::new(-0.5 + w / 2.0, 0.0)).norm() < 1e-14);
}

#[test]
fn corner_overlap_of_two_squares() {
    // B shifted up by s: the overlap is the rectangle [1-w, 1] x [s, 1], whose crossing
    // points are its opposite corners (1, s) and (1-w, 1), so S is its diagonal.
    let (w, s) = (0.1, 0.3);
    let a = rect(0.0, 0.0, 1.0, 1.0);
    let b = rect(1.0 - w, s, 2.0 - w, 1.0 + s);
    let o = ov(&a, &b).unwrap();
    let h = 1.0 - s;
    let diag = (w * w + h * h).sqrt();
    assert!((o.area - w * h).abs() < 1e-14);
    assert!((o.chord - diag).abs() < 1e-14);
    assert!((o.delta - w * h / diag).abs() < 1e-14);
    assert!((o.c1 - Point::new(1.0, s)).norm() < 1e-14);
    assert!((o.c2 - Point::new(1.0 - w, 1.0)).norm() < 1e-14);
    assert!((o.normal - Vector::new(h, w) / diag).norm() < 1e-14);
    assert!((o.point - Point::new(1.0 - w / 2.0, s + h / 2.0)).norm() < 1e-14);
}

#[test]
fn collinear_edges_are_counted_once() {
    let a = rect(0.0, 0.0, 1.0, 1.0);
    let b = rect(0.5, 0.0, 1.5, 1.0);
    let o = ov(&a, &b).unwrap();
    assert!((o.area - 0.5).abs() < 1e-15);
    assert!((o.chord - 1.0).abs() < 1e-15);
    assert!((o.normal - Vector::x()).norm() < 1e-15);
    assert!((o.point - Point::new(0.75, 0.5)).norm() < 1e-15);
    let o2 = ov(&b, &a).unwrap();
    assert!((o2.area - 0.5).abs() < 1e-15);
    assert!((o2.normal + Vector::x()).norm() < 1e-15);
}

#[test]
fn touching_is_no_contact() {
    let a = rect(0.0, 0.0, 1.0, 1.0);
    assert!(ov(&a, &rect(1.0, 0.2, 2.0, 1.2)).is_none());
    assert!(ov(&a, &rect(1.0, 1.0, 2.0, 2.0)).is_none());
    assert!(ov(&a, &rect(1.5, 0.0, 2.5, 1.0)).is_none());
}

#[test]
fn containment_is_finite() {
    let a = rect(0.0, 0.0, 4.0, 4.0);
    let b = rect(1.0, 1.0, 2.0, 2.0);
    for (x, y) in [(&a, &b), (&b, &a)] {
        let o = ov(x, y).unwrap();
        assert!((o.area - 1.0).abs() < 1e-14);
        assert_eq!(o.crossings, 0);
        // δ = a/(√a/4) = 4: finite, and as deep as the floor allows.
        assert!((o.delta - 4.0).abs() < 1e-12, "{}", o.delta);
        assert!(o.normal.norm().is_finite() && (o.normal.norm() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn edges_shared_up_to_one_ulp_are_touching() {
    // Two cells of a tiling that computed their common edge separately: its upper end
    // differs by one ulp between the two.
    let y = 0.9221784961621328_f64;
    let a = vec![
        Point::new(5.042491818044777, 0.0),
        Point::new(5.577534180874665, 0.0),
        Point::new(6.04639110786805, y),
        Point::new(5.612322563525527, 1.1927997474906884),
        Point::new(5.324037203554408, 1.323754727303538),
    ];
    let b = vec![
        Point::new(5.577534180874665, 0.0),
        Point::new(6.77973719182883, 0.0),
        Point::new(6.7686861390070145, 0.9173553796885091),
        Point::new(6.04639110786805, y - f64::EPSILON / 2.0),
    ];
    assert!(ov(&a, &b).is_none(), "{:?}", ov(&a, &b));
    assert!(ov(&b, &a).is_none());
}

#[test]
fn plus_sign_has_four_crossings() {
    let a = rect(-2.0, -0.5, 2.0, 0.5);
    let b = rect(-0.5, -2.0, 0.5, 2.0);
    let o = ov(&a, &b).unwrap();
    assert_eq!(o.crossings, 4);
    assert!((o.area - 1.0).abs() < 1e-14);
    assert!(o.delta.is_finite() && o.normal.iter().all(|x| x.is_finite()));
}

#[test]
fn diamond_pressed_on_flat_face() {
    // A unit square rotated 45° with its lower tip a depth d into the floor y < 0.
    let d = 0.05;
    let r = 0.5_f64.sqrt();
    let cy = r - d;
    let diamond = vec![
        Point::new(0.0, cy - r),
        Point::new(r, cy),
        Point::new(0.0, cy + r),
        Point::new(-r, cy),
    ];
    let floor = rect(-3.0, -3.0, 3.0, 0.0);
    let o = ov(&floor, &diamond).unwrap();
    assert!((o.area - d * d).abs() < 1e-14);
    assert!((o.chord - 2.0 * d).abs() < 1e-14);
    assert!((o.delta - d / 2.0).abs() < 1e-13);
    assert!((o.point - Point::new(0.0, -d / 3.0)).norm() < 1e-14);
    assert!((o.normal - Vector::y()).norm() < 1e-14);
    // ∂A (the floor's top edge) runs right to left: it enters the diamond at x = +d.
    assert!((o.c1 - Point::new(d, 0.0)).norm() < 1e-14);
    assert!((o.c2 - Point::new(-d, 0.0)).norm() < 1e-14);
}

#[test]
fn intersection_polygon_matches_kernel_area() {
    let a = rect(0.0, 0.0, 1.0, 1.0);
    let b = vec![
        Point::new(0.5, -0.2),
        Point::new(1.4, 0.3),
        Point::new(0.9, 1.2),
    ];
    let p = intersection_polygon(&a, &b);
    let (area, c) = area_centroid(&p, p[0]);
    let o = ov(&a, &b).unwrap();
    assert!((area - o.area).abs() < 1e-14);
    assert!((c - o.point).norm() < 1e-14);
}
