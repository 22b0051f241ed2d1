//! The strain of the sample from the membrane (docs/design.md §3): the average displacement gradient
//! over the area A enclosed by the membrane, ⟨∂u_i/∂x_j⟩ = (1/A)∮ u_i n_j ds, evaluated on the
//! membrane's material points in two states of the packing.
//!
//! With u linear along each membrane segment, the integral over a segment from X_a to X_b is
//! (u_a + u_b)/2 ⊗ N, with N = rot_cw(X_b − X_a) the outward normal times the length. By the
//! divergence theorem the result is exact for any affine displacement u = G X + c, rotations
//! included. Signs are those of G: extension positive (ε1 = G_yy < 0 when the sample shortens).

use nalgebra::Matrix2;

use crate::math::{Point, Real, cross, rot_cw};

/// The average displacement gradient G_ij = (1/A)∮ u_i n_j ds between the `reference` and
/// `current` positions of the same material points: a closed polygon, counter-clockwise in the
/// reference state, with area A. Row i is the displacement component, column j the direction.
/// Panics if the two slices differ in length; a reference polygon without area gives
/// non-finite entries.
pub fn average_displacement_gradient(reference: &[Point], current: &[Point]) -> Matrix2<Real> {
    assert_eq!(
        reference.len(),
        current.len(),
        "reference and current must hold the same material points"
    );
    let n = reference.len();
    let mut sum = Matrix2::zeros();
    for k in 0..n {
        let l = (k + 1) % n;
        let u = ((current[k] - reference[k]) + (current[l] - reference[l])) * 0.5;
        let normal = rot_cw(&(reference[l] - reference[k]));
        sum += u * normal.transpose();
    }
    sum / enclosed_area(reference)
}

/// The average displacement gradient of material points (each fixed in a particle's body frame)
/// between two states of the packing given by their particle poses: the membrane's points of
/// one state placed in `from` and in `to`, then [`average_displacement_gradient`]. This is how a
/// strain increment between any two states is measured (Eq. (6) from its diagonal), live and on
/// replay alike.
pub fn material_displacement_gradient(
    points: &[super::MaterialPoint],
    from: &[crate::math::Isometry],
    to: &[crate::math::Isometry],
) -> Matrix2<Real> {
    let place = |poses: &[crate::math::Isometry]| -> Vec<Point> {
        points
            .iter()
            .map(|m| poses[m.particle as usize] * m.body)
            .collect()
    };
    average_displacement_gradient(&place(from), &place(to))
}

/// ε1 = G_yy, the axial (vertical) strain.
pub fn axial_strain(gradient: &Matrix2<Real>) -> Real {
    gradient[(1, 1)]
}

/// ε3 = G_xx, the lateral (horizontal) strain.
pub fn lateral_strain(gradient: &Matrix2<Real>) -> Real {
    gradient[(0, 0)]
}

/// Signed area of a closed polygon (positive counter-clockwise), about its first point.
pub fn enclosed_area(points: &[Point]) -> Real {
    let Some(&origin) = points.first() else {
        return 0.0;
    };
    let n = points.len();
    let twice: Real = (0..n)
        .map(|k| cross(&(points[k] - origin), &(points[(k + 1) % n] - origin)))
        .sum();
    0.5 * twice
}

/// (W, H): the extents of a point set along x and along y (0 for an empty set).
pub fn extents(points: &[Point]) -> (Real, Real) {
    let Some(&first) = points.first() else {
        return (0.0, 0.0);
    };
    let (lo, hi) = points
        .iter()
        .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    (hi.x - lo.x, hi.y - lo.y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vector;

    fn pentagon() -> Vec<Point> {
        [(0.0, 0.0), (3.0, -0.5), (4.0, 2.0), (2.0, 3.5), (-0.5, 2.0)]
            .into_iter()
            .map(|(x, y)| Point::new(x, y))
            .collect()
    }

    #[test]
    fn affine_maps_are_measured_exactly() {
        let g = Matrix2::new(0.01, -0.003, 0.002, -0.02);
        let shift = Vector::new(0.7, -0.2);
        let reference = pentagon();
        let current: Vec<Point> = reference.iter().map(|x| x + g * x.coords + shift).collect();
        let measured = average_displacement_gradient(&reference, &current);
        assert!((measured - g).abs().max() < 1e-15, "{measured}");
        assert_eq!(axial_strain(&measured), measured[(1, 1)]);
        assert_eq!(lateral_strain(&measured), measured[(0, 0)]);
    }

    #[test]
    fn area_and_extents() {
        let p = pentagon();
        assert_eq!(extents(&p), (4.5, 4.0));
        let square = [
            Point::new(1.0, 1.0),
            Point::new(2.0, 1.0),
            Point::new(2.0, 2.0),
            Point::new(1.0, 2.0),
        ];
        assert_eq!(enclosed_area(&square), 1.0);
        assert_eq!(enclosed_area(&[]), 0.0);
        assert_eq!(extents(&[]), (0.0, 0.0));
    }
}
