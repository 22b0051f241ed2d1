//! Whether the membrane's loads can do net work on a closed cycle of particle motions
//! (docs/membrane.md): a boundary particle of the exact 10 × 10 tiling is moved round a small
//! loop of poses with the membrane's topology fixed, and the work of the loads on it,
//! ∮ F·dx + τ dθ, is integrated by the midpoint rule.
//! - A pressure σ1 = σ3 on the current shape is conservative (its loads are −p ∂A/∂vertex): no
//!   net work.
//! - The stress tensor's traction −Σ·N^out on the current shape with σ1 ≠ σ3 is a circulatory
//!   follower load: net work ∝ (σ1 − σ3) times the loop's area.
//! - The engine's split loads — pressure on the current shape, deviatoric part on a fixed
//!   reference shape (src/protocol/loading.rs) — do no net work.

#[path = "membrane_support.rs"]
mod support;

use polypack::math::{Isometry, Point, Real, Vector, cross};
use polypack::membrane::{
    BoundaryLoad, DEFAULT_THETA_TH, Membrane, boundary_loads_at, boundary_loads_split,
};
use support::*;

/// Generalized force (F, τ about the centroid) of `loads` on particle `k` at `centroid`.
fn on_particle(loads: &[BoundaryLoad], k: u32, centroid: Point) -> (Vector, Real) {
    loads
        .iter()
        .filter(|l| l.particle == k)
        .fold((Vector::zeros(), 0.0), |(f, t), l| {
            (f + l.force, t + cross(&(l.point - centroid), &l.force))
        })
}

/// Which loads to apply at a configuration (the membrane placed on `poses`).
#[derive(Clone, Copy)]
enum Loads {
    Tensor,
    Split,
}

/// The work of the loads on particle `k` round the loop of its poses
/// (u, θ) = (0, 0) → (du, 0) → (du, dθ) → (0, dθ) → (0, 0), u along `axis`, in `n` steps a leg.
fn loop_work(
    m: &Membrane,
    base: &[Isometry],
    k: usize,
    axis: Vector,
    (du, dtheta): (Real, Real),
    (s3, s1): (Real, Real),
    loads: Loads,
    n: usize,
) -> Real {
    let mut reference = Vec::new();
    m.place(base, &mut reference);
    let pose_at = |u: Real, th: Real| {
        let mut poses = base.to_vec();
        let b = base[k];
        poses[k] = Isometry::new(b.translation.vector + axis * u, b.rotation.angle() + th);
        poses
    };
    let corners = [
        (0.0, 0.0),
        (du, 0.0),
        (du, dtheta),
        (0.0, dtheta),
        (0.0, 0.0),
    ];
    let (mut points, mut out) = (Vec::new(), Vec::new());
    let mut work = 0.0;
    for leg in corners.windows(2) {
        let ((u0, t0), (u1, t1)) = (leg[0], leg[1]);
        for i in 0..n {
            let s = (i as Real + 0.5) / n as Real;
            let (u, th) = (u0 + (u1 - u0) * s, t0 + (t1 - t0) * s);
            let poses = pose_at(u, th);
            m.place(&poses, &mut points);
            match loads {
                Loads::Tensor => boundary_loads_at(m, &points, s3, s1, &mut out),
                Loads::Split => boundary_loads_split(
                    m,
                    &points,
                    &reference,
                    0.5 * (s1 + s3),
                    0.5 * (s1 - s3),
                    &mut out,
                ),
            }
            let centroid = Point::from(poses[k].translation.vector);
            let (f, tau) = on_particle(&out, k as u32, centroid);
            work += f.dot(&(axis * ((u1 - u0) / n as Real))) + tau * (t1 - t0) / n as Real;
        }
    }
    work
}

#[test]
fn only_the_deviatoric_traction_on_the_current_shape_does_work_on_a_cycle() {
    let packing = tiling(10, 10, 1);
    let m = packing.membrane(DEFAULT_THETA_TH);
    let touching = m.touching_particles();
    // Boundary particles: a corner cell (0), and cells in the middle of the bottom and left faces.
    let picks: Vec<usize> = [0u32, 4, 50]
        .into_iter()
        .filter(|k| touching.contains(k))
        .map(|k| k as usize)
        .collect();
    assert_eq!(picks.len(), 3, "cells 0, 4 and 50 touch the membrane");
    let amplitude = (1e-3, 1e-3);
    let (p, q) = (1e-2, 5e-3);
    let deviatoric = (p - q, p + q);
    let pressure = (p, p);
    let mut largest = 0.0_f64;
    for &k in &picks {
        for axis in [Vector::x(), Vector::y()] {
            let w = |stress, loads, n| {
                loop_work(&m, &packing.poses, k, axis, amplitude, stress, loads, n)
            };
            let tensor = w(deviatoric, Loads::Tensor, 64);
            let tensor_fine = w(deviatoric, Loads::Tensor, 128);
            let pressure_only = w(pressure, Loads::Tensor, 64);
            let split = w(deviatoric, Loads::Split, 64);
            // Work per unit deviatoric stress and loop area.
            let per = |work: Real| work / (q * amplitude.0 * amplitude.1);
            eprintln!(
                "particle {k}, u along ({}, {}): tensor {:+.4e} ({:+.4e} at 2n), pressure {:+.2e}, \
                 split {:+.2e}  [per q du dθ]",
                axis.x,
                axis.y,
                per(tensor),
                per(tensor_fine),
                per(pressure_only),
                per(split)
            );
            // The circulatory part is a property of the field, not of the quadrature.
            assert!((tensor - tensor_fine).abs() < 1e-3 * tensor.abs().max(1e-30));
            assert!(
                per(pressure_only).abs() < 1e-6,
                "pressure did work {pressure_only}"
            );
            assert!(per(split).abs() < 1e-6, "split loads did work {split}");
            largest = largest.max(per(tensor).abs());
        }
    }
    // Order one: the circulation is q times a length of the particle (its loaded edges).
    assert!(
        largest > 0.05,
        "the tensor traction's largest circulation is {largest}"
    );
}
