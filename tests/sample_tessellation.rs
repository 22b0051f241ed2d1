//! The Voronoi-lattice sample (Sec. II) is an exact tessellation of the rectangle: checked against
//! independent computations (brute-force cells, parry's polygon intersection, the empty-circle
//! property of Voronoi vertices), and reproducible bit for bit.

use polypack::geometry::area_centroid;
use polypack::geometry::parry_bridge::{from_parry, to_parry};
use polypack::math::{Point, Real, Vector, cross};
use polypack::sample::{Sample, SampleSpec};

const SIZES: [(u32, u32); 5] = [(10, 10), (7, 13), (1, 1), (1, 5), (30, 30)];
const SEEDS: [u64; 4] = [1, 2, 42, 0xDEAD_BEEF];

fn generate(nx: u32, ny: u32, seed: u64) -> Sample {
    Sample::generate(&SampleSpec { nx, ny, seed }).expect("valid spec")
}

fn all_samples() -> impl Iterator<Item = Sample> {
    SIZES
        .into_iter()
        .flat_map(|(nx, ny)| SEEDS.into_iter().map(move |seed| generate(nx, ny, seed)))
}

fn shoelace(points: &[Point]) -> Real {
    if points.len() < 3 {
        return 0.0;
    }
    area_centroid(points, points[0]).0
}

/// Every distance from `p` to a generator, nearest first (brute force).
fn nearest_generator_distances(sample: &Sample, p: &Point) -> Vec<(Real, usize)> {
    let mut d: Vec<(Real, usize)> = sample
        .generators
        .iter()
        .enumerate()
        .map(|(m, g)| ((p - g).norm(), m))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    d
}

/// Keeps the part of the convex polygon with (p − origin)·n ≤ 0 (plain Sutherland–Hodgman,
/// written independently of the crate's labelled clipper).
fn clip(poly: &[Point], origin: Point, n: Vector) -> Vec<Point> {
    let mut out = Vec::with_capacity(poly.len() + 1);
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let (da, db) = ((a - origin).dot(&n), (b - origin).dot(&n));
        if da <= 0.0 {
            out.push(a);
        }
        if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
    out
}

#[test]
fn total_area_is_the_rectangle() {
    for s in all_samples() {
        let summary = s.summary();
        let expected = (s.spec.nx * s.spec.ny) as Real;
        assert_eq!(s.len(), expected as usize);
        assert_eq!(summary.count, s.len());
        let rel = (summary.total_area - expected).abs() / expected;
        assert!(
            rel <= 1e-12,
            "{:?}: total area {}",
            s.spec,
            summary.total_area
        );
        // Independently of the summary: world vertices through the shoelace formula.
        let total: Real = (0..s.len()).map(|k| shoelace(&s.world_vertices(k))).sum();
        assert!((total - expected).abs() / expected <= 1e-12, "{:?}", s.spec);
        assert!((summary.mean_area - 1.0).abs() <= 1e-12);
        assert_eq!(summary.shape_ratio, s.spec.nx as Real / s.spec.ny as Real);
        assert_eq!(summary.granularity, 1.0 / s.spec.ny as Real);
        assert!(summary.min_vertices >= 3 && summary.max_vertices <= 32);
    }
}

#[test]
fn overlapping_bounding_boxes_share_no_area() {
    // parry's convex intersection as the independent reference.
    let mut out = Vec::new();
    let mut checked_neighbours = 0;
    for s in all_samples() {
        let verts: Vec<Vec<Point>> = (0..s.len()).map(|k| s.world_vertices(k)).collect();
        let boxes: Vec<_> = (0..s.len())
            .map(|k| s.polygons[k].aabb(&s.world_from_body(k)))
            .collect();
        for a in 0..s.len() {
            for b in a + 1..s.len() {
                if !boxes[a].intersects(&boxes[b]) {
                    assert!(!s.neighbours(a).contains(&(b as u32)));
                    continue;
                }
                let pa: Vec<_> = verts[a].iter().map(to_parry).collect();
                let pb: Vec<_> = verts[b].iter().map(to_parry).collect();
                out.clear();
                parry2d_f64::transformation::convex_polygons_intersection_points(
                    &pa, &pb, &mut out,
                );
                let inter: Vec<Point> = out.iter().map(from_parry).collect();
                let area = shoelace(&inter).abs();
                assert!(
                    area < 1e-12,
                    "{:?}: cells {a} and {b} overlap by {area}",
                    s.spec
                );
                if s.neighbours(a).contains(&(b as u32)) {
                    checked_neighbours += 1;
                }
            }
        }
    }
    assert!(checked_neighbours > 1000);
}

#[test]
fn each_cell_contains_its_generator() {
    for s in all_samples() {
        for k in 0..s.len() {
            let v = s.world_vertices(k);
            let g = s.generators[k];
            for i in 0..v.len() {
                let e = v[(i + 1) % v.len()] - v[i];
                // Left of (or on) every counter-clockwise edge.
                assert!(
                    cross(&e, &(g - v[i])) >= -1e-12 * e.norm(),
                    "{:?}: generator {k} outside its cell",
                    s.spec
                );
            }
        }
    }
}

/// Each vertex of cell k is at distance d from generator k, no generator is nearer than d (the
/// empty circle of a Voronoi vertex), and
/// - a vertex inside the rectangle is a Voronoi vertex: equidistant from k and at least two other
///   generators;
/// - a vertex on the rectangle's edge (not a corner) is where a bisector meets the edge:
///   equidistant from k and at least one other generator;
/// - a corner of the rectangle is equidistant from nothing in particular and is exempt.
///
/// With the polygons inside the rectangle and their areas summing to it, this makes every cell the
/// exact Voronoi cell of its generator clipped to the rectangle.
#[test]
fn vertices_are_voronoi_vertices() {
    const TOL: Real = 1e-9;
    for s in all_samples() {
        let (w, h) = (s.width(), s.height());
        for k in 0..s.len() {
            for v in s.world_vertices(k) {
                assert!(
                    v.x >= -TOL && v.x <= w + TOL && v.y >= -TOL && v.y <= h + TOL,
                    "{:?}: vertex {v} of cell {k} outside the rectangle",
                    s.spec
                );
                let d = (v - s.generators[k]).norm();
                let nearest = nearest_generator_distances(&s, &v);
                assert!(
                    nearest[0].0 >= d - TOL,
                    "{:?}: generator {} is nearer to vertex {v} of cell {k}",
                    s.spec,
                    nearest[0].1
                );
                let equidistant_others = nearest
                    .iter()
                    .filter(|(dm, m)| *m != k && (dm - d).abs() <= TOL)
                    .count();
                let on_x_edge = v.x.abs() <= TOL || (v.x - w).abs() <= TOL;
                let on_y_edge = v.y.abs() <= TOL || (v.y - h).abs() <= TOL;
                let required = match (on_x_edge, on_y_edge) {
                    (true, true) => 0,
                    (true, false) | (false, true) => 1,
                    (false, false) => 2,
                };
                assert!(
                    equidistant_others >= required.min(s.len() - 1),
                    "{:?}: vertex {v} of cell {k} is equidistant from {equidistant_others} other \
                     generators, needs {required}",
                    s.spec
                );
            }
        }
    }
}

#[test]
fn cells_match_brute_force_voronoi_cells() {
    for (nx, ny) in [(10, 10), (7, 13), (1, 5), (2, 3)] {
        for seed in SEEDS {
            let s = generate(nx, ny, seed);
            let (w, h) = (nx as Real, ny as Real);
            for k in 0..s.len() {
                let g = s.generators[k];
                let mut cell = vec![
                    Point::new(0.0, 0.0),
                    Point::new(w, 0.0),
                    Point::new(w, h),
                    Point::new(0.0, h),
                ];
                for (m, q) in s.generators.iter().enumerate() {
                    if m != k {
                        cell = clip(&cell, Point::from((g.coords + q.coords) * 0.5), q - g);
                    }
                }
                let (area, centroid) = area_centroid(&cell, g);
                assert!(
                    (area - s.polygons[k].area()).abs() <= 1e-12,
                    "{nx}×{ny} seed {seed}: cell {k} area {} vs brute force {area}",
                    s.polygons[k].area()
                );
                assert!((centroid - s.positions[k]).norm() <= 1e-11);
            }
        }
    }
}

/// Neighbours found independently: cells whose polygons have a common edge (same endpoints,
/// opposite directions) longer than 1e-9.
fn neighbours_by_shared_edges(s: &Sample) -> Vec<Vec<u32>> {
    let verts: Vec<Vec<Point>> = (0..s.len()).map(|k| s.world_vertices(k)).collect();
    let edges = |k: usize| {
        let v = &verts[k];
        (0..v.len()).map(move |i| (v[i], v[(i + 1) % v.len()]))
    };
    let boxes: Vec<_> = (0..s.len())
        .map(|k| s.polygons[k].aabb(&s.world_from_body(k)))
        .collect();
    (0..s.len())
        .map(|k| {
            let mut list = Vec::new();
            for m in 0..s.len() {
                if m == k || !boxes[k].intersects(&boxes[m]) {
                    continue;
                }
                let shared = edges(k).any(|(a, b)| {
                    (b - a).norm() > 1e-9
                        && edges(m).any(|(c, d)| (a - d).norm() < 1e-9 && (b - c).norm() < 1e-9)
                });
                if shared {
                    list.push(m as u32);
                }
            }
            list
        })
        .collect()
}

#[test]
fn neighbours_are_the_cells_sharing_an_edge() {
    for (nx, ny) in [(10, 10), (7, 13), (1, 5), (30, 30)] {
        for seed in SEEDS {
            let s = generate(nx, ny, seed);
            let reference = neighbours_by_shared_edges(&s);
            for (k, expected) in reference.iter().enumerate() {
                assert_eq!(
                    s.neighbours(k),
                    expected.as_slice(),
                    "{nx}×{ny} seed {seed} cell {k}"
                );
            }
            // Boundary contact, independently: some vertex on the rectangle's edge.
            for k in 0..s.len() {
                let on_edge = s.world_vertices(k).iter().any(|v| {
                    v.x.abs() < 1e-9
                        || v.y.abs() < 1e-9
                        || (v.x - nx as Real).abs() < 1e-9
                        || (v.y - ny as Real).abs() < 1e-9
                });
                assert_eq!(s.touches_boundary(k), on_edge, "cell {k}");
            }
        }
    }
}

#[test]
fn interior_coordination_is_close_to_six() {
    let mut values = Vec::new();
    for seed in SEEDS {
        let summary = generate(30, 30, seed).summary();
        let c = summary
            .mean_coordination_interior
            .expect("a 30 × 30 sample has interior cells");
        assert!((5.5..=6.5).contains(&c), "seed {seed}: {c}");
        assert!(summary.interior_count > 700);
        assert!(summary.mean_coordination < c);
        values.push(c);
    }
    // Seed 1 measured 5.987 when this test was written.
    println!("mean interior coordination, 30 × 30: {values:?}");
    // Samples less than three cells across have no interior cell.
    assert_eq!(generate(1, 5, 1).summary().mean_coordination_interior, None);
    assert_eq!(generate(1, 1, 1).summary().mean_coordination, 0.0);
}

fn bits(s: &Sample) -> Vec<u64> {
    let mut out = Vec::new();
    for k in 0..s.len() {
        out.extend([s.generators[k].x, s.generators[k].y].map(f64::to_bits));
        out.extend([s.positions[k].x, s.positions[k].y].map(f64::to_bits));
        let p = &s.polygons[k];
        out.extend([p.area(), p.inertia(), p.radius()].map(f64::to_bits));
        out.extend(
            p.vertices()
                .iter()
                .flat_map(|v| [v.x.to_bits(), v.y.to_bits()]),
        );
        out.extend(s.neighbours(k).iter().map(|&m| m as u64));
    }
    out
}

#[test]
fn same_seed_same_bits_at_any_thread_count() {
    for (nx, ny) in [(10, 10), (7, 13), (30, 30)] {
        let reference = bits(&generate(nx, ny, 7));
        assert_eq!(bits(&generate(nx, ny, 7)), reference);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let again = pool.install(|| generate(nx, ny, 7));
            assert_eq!(bits(&again), reference, "{nx}×{ny} with {threads} threads");
        }
        assert_ne!(bits(&generate(nx, ny, 8)), reference);
        assert_ne!(
            generate(nx, ny, 8).generators[0],
            generate(nx, ny, 7).generators[0]
        );
    }
}

/// Guards the random stream: ChaCha8Rng::seed_from_u64 (rand_chacha 0.9), `random::<f64>()`,
/// cells in row-major order and x before y. If this changes, every seed names a different sample.
#[test]
fn first_points_of_seed_1_are_golden() {
    let s = generate(10, 10, 1);
    let golden = [
        (GOLDEN_X0, GOLDEN_Y0), // cell (0, 0)
        (GOLDEN_X1, GOLDEN_Y1), // cell (1, 0)
    ];
    for (k, (x, y)) in golden.into_iter().enumerate() {
        assert_eq!(
            (s.generators[k].x.to_bits(), s.generators[k].y.to_bits()),
            (x.to_bits(), y.to_bits()),
            "generator {k}: {:?}",
            s.generators[k]
        );
    }
    // The first row of a wider lattice starts with the same draws.
    assert_eq!(generate(30, 2, 1).generators[..2], s.generators[..2]);
}

const GOLDEN_X0: Real = 0.40248566366484806;
const GOLDEN_Y0: Real = 0.08038370892978197;
const GOLDEN_X1: Real = 1.5965601809348549;
const GOLDEN_Y1: Real = 0.2193245804838001;

#[test]
fn large_and_elongated_samples_tile_exactly() {
    for (nx, ny) in [(100, 100), (3, 200), (200, 1), (2, 2)] {
        let s = generate(nx, ny, 5);
        let expected = (nx * ny) as Real;
        assert!((s.summary().total_area - expected).abs() / expected <= 1e-12);
        for k in 0..s.len() {
            assert!(s.polygons[k].area() > 0.0);
            // R ≤ √2: no point of a cell is farther than √2 from its generator.
            for v in s.world_vertices(k) {
                assert!((v - s.generators[k]).norm() <= 2f64.sqrt() + 1e-12);
            }
        }
    }
}
