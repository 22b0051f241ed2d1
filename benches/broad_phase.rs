//! Broad-phase cost: one full rebuild of the neighbour list, and the per-step move test that
//! skips it, for side × side unit squares on a jittered lattice (neighbours touch or overlap
//! slightly). Throughput is per particle, so linear cost shows as constant time per element.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use polypack::contact::NeighbourList;
use polypack::geometry::{ConvexPolygon, Polygons};
use polypack::math::{Isometry, Point, Real, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIDES: [usize; 4] = [10, 32, 100, 316];
const SKIN: Real = 0.1;
/// Jitter of centres (±, per axis) and angles (±, radians).
const JITTER: Real = 0.02;

struct Lattice {
    polygons: Polygons,
    positions: Vec<Point>,
    angles: Vec<Real>,
    radii: Vec<Real>,
}

fn lattice(side: usize) -> Lattice {
    let (square, _) = ConvexPolygon::from_world_vertices(&[
        Point::new(-0.5, -0.5),
        Point::new(0.5, -0.5),
        Point::new(0.5, 0.5),
        Point::new(-0.5, 0.5),
    ])
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(side as u64);
    let (mut vertices, mut offsets) = (Vec::new(), vec![0]);
    let mut l = Lattice {
        polygons: Polygons::default(),
        positions: Vec::new(),
        angles: Vec::new(),
        radii: Vec::new(),
    };
    for j in 0..side {
        for i in 0..side {
            let c = Point::new(i as Real, j as Real)
                + Vector::new(
                    rng.random_range(-JITTER..JITTER),
                    rng.random_range(-JITTER..JITTER),
                );
            let a = rng.random_range(-JITTER..JITTER);
            vertices.extend(square.world_vertices(&Isometry::new(c.coords, a)));
            offsets.push(vertices.len());
            l.positions.push(c);
            l.angles.push(a);
            l.radii.push(square.radius());
        }
    }
    l.polygons = Polygons::new(vertices, offsets).expect("squares");
    l
}

fn update(list: &mut NeighbourList, l: &Lattice) -> bool {
    list.update(
        black_box(l.polygons.view()),
        black_box(&l.positions),
        &l.angles,
        &l.radii,
    )
}

/// The lattice of `side` × `side` squares, its neighbour list after a first build (the timed
/// rebuilds reuse its allocations), and the particle count.
fn warm(side: usize) -> (Lattice, NeighbourList, usize) {
    let l = lattice(side);
    let mut list = NeighbourList::new(SKIN);
    update(&mut list, &l);
    (l, list, side * side)
}

fn rebuild(c: &mut Criterion) {
    let mut group = c.benchmark_group("broad_phase_rebuild");
    for side in SIDES {
        let (l, mut list, n) = warm(side);
        // Interior squares have 8 neighbours, so about 4 pairs each.
        assert!(list.pairs().len() >= 4 * (side - 1) * (side - 1));
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &l, |b, l| {
            b.iter(|| {
                list.invalidate();
                assert!(update(&mut list, l));
                list.pairs().len()
            })
        });
    }
    group.finish();
}

fn skip(c: &mut Criterion) {
    let mut group = c.benchmark_group("broad_phase_no_rebuild");
    for side in SIDES {
        let (l, mut list, n) = warm(side);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &l, |b, l| {
            b.iter(|| assert!(!update(&mut list, l)))
        });
    }
    group.finish();
}

criterion_group!(benches, rebuild, skip);
criterion_main!(benches);
