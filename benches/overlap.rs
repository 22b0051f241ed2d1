//! ns per overlap evaluation on pairs of neighbouring cells of a 10 × 10 sample pushed into each
//! other by a small random displacement: polypack's kernel against parry's convex polygon
//! intersection (+ shoelace for the area) on the same pairs.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use polypack::geometry::parry_bridge::to_parry;
use polypack::geometry::{Aabb, overlap};
use polypack::math::{Isometry, Point, Vector};
use polypack::sample::{Sample, SampleSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Pair {
    a: Vec<Point>,
    ca: Point,
    b: Vec<Point>,
    cb: Point,
}

fn pairs() -> Vec<Pair> {
    let sample = Sample::generate(&SampleSpec {
        nx: 10,
        ny: 10,
        seed: 1,
    })
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = sample.len();
    let boxes: Vec<Aabb> = (0..n)
        .map(|k| Aabb::from_points(&sample.world_vertices(k)))
        .collect();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if !boxes[i].intersects(&boxes[j]) {
                continue;
            }
            // Push j toward i by up to 2 % of the centroid distance, with a small twist.
            let d = sample.positions[i] - sample.positions[j];
            let shift = d * rng.random_range(0.0..0.02);
            let pose_j = Isometry::new(
                sample.positions[j].coords + shift,
                rng.random_range(-0.01..0.01),
            );
            let pose_i = Isometry::new(sample.positions[i].coords, 0.0);
            let a = sample.polygons[i].world_vertices(&pose_i);
            let b = sample.polygons[j].world_vertices(&pose_j);
            let (ca, cb) = (
                Point::from(pose_i.translation.vector),
                Point::from(pose_j.translation.vector),
            );
            if overlap(&a, &ca, &b, &cb).is_some() {
                out.push(Pair { a, ca, b, cb });
            }
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let pairs = pairs();
    let parry_pairs: Vec<(Vec<_>, Vec<_>)> = pairs
        .iter()
        .map(|p| {
            (
                p.a.iter().map(to_parry).collect(),
                p.b.iter().map(to_parry).collect(),
            )
        })
        .collect();
    eprintln!("{} overlapping neighbour pairs", pairs.len());
    let per_pair = pairs.len() as u64;
    let mut group = c.benchmark_group("overlap_per_pair");
    group.throughput(criterion::Throughput::Elements(per_pair));
    group.bench_function("polypack_kernel", |bencher| {
        bencher.iter(|| {
            let mut acc = 0.0;
            for p in &pairs {
                if let Some(o) = overlap(black_box(&p.a), &p.ca, black_box(&p.b), &p.cb) {
                    acc += o.delta;
                }
            }
            acc
        })
    });
    group.bench_function("parry_intersection_and_shoelace", |bencher| {
        let mut buf = Vec::with_capacity(32);
        bencher.iter(|| {
            let mut acc = 0.0;
            for (a, b) in &parry_pairs {
                buf.clear();
                parry2d_f64::transformation::convex_polygons_intersection_points(
                    black_box(a),
                    black_box(b),
                    &mut buf,
                );
                let n = buf.len();
                let mut twice = 0.0;
                for k in 0..n {
                    let (p, q) = (buf[k], buf[(k + 1) % n]);
                    twice += p.x * q.y - p.y * q.x;
                }
                acc += 0.5 * twice;
            }
            acc
        })
    });
    group.finish();
    let _ = Vector::zeros();
}

criterion_group!(benches, bench);
criterion_main!(benches);
