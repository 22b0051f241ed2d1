//! Experiment: the work of the overlap law's elastic normal force on B round a small loop of B's
//! pose (two coordinates of (x, y, θ)), A fixed, for variants of the law:
//!   paper: δ n̂ at the overlap centroid; chordmid: δ n̂ at the chord midpoint;
//!   area: a·n̂·|S|/L0 ... (f'(a)|S| n̂ with U = a²/2: F = a|S| n̂) at the chord midpoint.
use polypack::geometry::overlap;
use polypack::math::{Isometry, Point, Real, Vector, cross};

fn poly(iso: &Isometry, pts: &[Point]) -> Vec<Point> {
    pts.iter().map(|p| iso * p).collect()
}

fn gen_force(a: &[Point], b_body: &[Point], pose: [Real; 3], variant: u8) -> [Real; 3] {
    let iso = Isometry::new(Vector::new(pose[0], pose[1]), pose[2]);
    let b = poly(&iso, b_body);
    let ca = Point::new(0.0, 0.0);
    let cb = Point::new(pose[0], pose[1]);
    let Some(o) = overlap(a, &ca, &b, &cb) else {
        return [0.0; 3];
    };
    let (f, at) = match variant {
        0 => (o.normal * o.delta, o.point),
        1 => (o.normal * o.delta, nalgebra::center(&o.c1, &o.c2)),
        _ => (
            o.normal * (o.area * o.chord),
            nalgebra::center(&o.c1, &o.c2),
        ),
    };
    [f.x, f.y, cross(&(at - cb), &f)]
}

fn main() {
    // A: a wide hexagon-ish block below; B: a block above, overlapping A's top face by ~0.008,
    // shifted so that the contact is face to face with two crossing points near its ends.
    let a = vec![
        Point::new(-0.6, -0.5),
        Point::new(0.6, -0.5),
        Point::new(0.7, 0.0),
        Point::new(0.5, 0.5),
        Point::new(-0.5, 0.5),
        Point::new(-0.7, 0.0),
    ];
    let b_body = vec![
        Point::new(-0.5, -0.5),
        Point::new(0.6, -0.5),
        Point::new(0.6, 0.4),
        Point::new(-0.5, 0.4),
    ];
    let base = [0.3, 0.5 + 0.5 - 0.008, 0.02];
    let amp = [1e-3, 1e-3, 1e-3];
    let names = ["x", "y", "θ"];
    for variant in 0..3u8 {
        for (i, j) in [(0, 2), (1, 2), (0, 1)] {
            let n = 200;
            let mut w = 0.0;
            let corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)];
            for leg in corners.windows(2) {
                for s in 0..n {
                    let t = (s as Real + 0.5) / n as Real;
                    let (u, v) = (
                        leg[0].0 + (leg[1].0 - leg[0].0) * t,
                        leg[0].1 + (leg[1].1 - leg[0].1) * t,
                    );
                    let mut pose = base;
                    pose[i] += amp[i] * u;
                    pose[j] += amp[j] * v;
                    let g = gen_force(&a, &b_body, pose, variant);
                    let mut d = [0.0; 3];
                    d[i] = amp[i] * (leg[1].0 - leg[0].0) / n as Real;
                    d[j] = amp[j] * (leg[1].1 - leg[0].1) / n as Real;
                    w += g[0] * d[0] + g[1] * d[1] + g[2] * d[2];
                }
            }
            let g0 = gen_force(&a, &b_body, base, variant);
            let scale = (g0[0].abs() + g0[1].abs()).max(1e-30) * amp[i].max(amp[j]);
            println!(
                "variant {variant} loop ({}, {}): work {w:+.3e}  (= {:+.3e} of |F|·amp)",
                names[i],
                names[j],
                w / scale
            );
        }
    }
}
