//! Strain from the membrane's contour integral (docs/design.md §3): an affine map applied to the
//! membrane's material points is measured exactly, whether it is applied to the points directly
//! or comes from moving the particles rigidly.

#[path = "membrane_support.rs"]
mod support;

use nalgebra::Matrix2;
use polypack::math::{Isometry, Point, Real, Vector};
use polypack::membrane::{
    DEFAULT_THETA_TH, average_displacement_gradient, axial_strain, extents, lateral_strain,
};
use support::*;

fn deformed(points: &[Point], g: &Matrix2<Real>, shift: Vector) -> Vec<Point> {
    points.iter().map(|x| x + g * x.coords + shift).collect()
}

fn gradients() -> Vec<(&'static str, Matrix2<Real>)> {
    vec![
        ("axial compression", Matrix2::new(0.002, 0.0, 0.0, -0.01)),
        ("rotation-free shear", Matrix2::new(0.0, 0.004, 0.004, 0.0)),
        ("simple shear", Matrix2::new(0.0, 0.01, 0.0, 0.0)),
        (
            "infinitesimal rotation",
            Matrix2::new(0.0, -0.003, 0.003, 0.0),
        ),
        ("large general map", Matrix2::new(0.3, -0.2, 0.15, -0.25)),
    ]
}

#[test]
fn affine_maps_of_the_material_points_are_measured_exactly() {
    for packing in [
        tiling(10, 10, 1),
        perturbed(10, 10, 2, 0.01, 0.01),
        perturbed(32, 32, 3, 0.01, 0.01),
    ] {
        let m = packing.membrane(DEFAULT_THETA_TH);
        let mut reference = Vec::new();
        m.place(&packing.poses, &mut reference);
        for (name, g) in gradients() {
            let current = deformed(&reference, &g, Vector::new(0.3, -1.7));
            let measured = average_displacement_gradient(&reference, &current);
            let err = (measured - g).abs().max();
            assert!(err < 1e-12, "{name}: {measured} vs {g} (error {err:e})");
            assert!((axial_strain(&measured) - g[(1, 1)]).abs() < 1e-12);
            assert!((lateral_strain(&measured) - g[(0, 0)]).abs() < 1e-12);
        }
    }
}

#[test]
fn rigid_motions_of_the_particles_give_the_rotation_gradient() {
    let packing = perturbed(10, 10, 4, 0.01, 0.01);
    let m = packing.membrane(DEFAULT_THETA_TH);
    let mut reference = Vec::new();
    m.place(&packing.poses, &mut reference);
    for (placed, built) in reference.iter().zip(m.points()) {
        assert!((placed - built).norm() < 1e-13);
    }
    for (angle, shift) in [
        (0.0, Vector::new(0.5, 0.25)),
        (0.01, Vector::zeros()),
        (0.7, Vector::new(-2.0, 3.0)),
    ] {
        let motion = Isometry::new(shift, angle);
        let poses: Vec<Isometry> = packing.poses.iter().map(|p| motion * p).collect();
        let mut current = Vec::new();
        m.place(&poses, &mut current);
        let measured = average_displacement_gradient(&reference, &current);
        let (c, s) = (angle.cos(), angle.sin());
        let expected = Matrix2::new(c - 1.0, -s, s, c - 1.0);
        assert!(
            (measured - expected).abs().max() < 1e-12,
            "angle {angle}: {measured}"
        );
        let direct = m.displacement_gradient(&packing.poses, &poses);
        assert!(
            (direct - expected).abs().max() < 1e-12,
            "angle {angle}: {direct}"
        );
    }
}

#[test]
fn membrane_extents_of_the_tiling_are_the_sample_size() {
    let packing = tiling(7, 13, 2);
    let m = packing.membrane(DEFAULT_THETA_TH);
    let (w, h) = m.extents();
    assert!(
        (w - 7.0).abs() < 1e-12 && (h - 13.0).abs() < 1e-12,
        "{w} {h}"
    );
    assert_eq!(extents(&m.points()), (w, h));
    assert!((m.area() - 91.0).abs() < 1e-9);
}
