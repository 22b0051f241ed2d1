//! ns per overlap evaluation, polypack's kernel against parry's convex polygon intersection
//! (+ shoelace for the area) on the same pairs of cells of a 10 × 10 sample, in two groups:
//! - `overlap_per_pair`: neighbouring cells pushed into each other by a small random
//!   displacement (every pair overlaps);
//! - `near_miss_per_pair`: the time stepper's typical rejected candidate, cells whose boxes
//!   loosened by 0.025 (half the default skin) intersect but which do not overlap: the
//!   unpushed tiling with one cell of each pair pulled 1 % of the centroid distance away.
//!
//! `reference_kernel` is the kernel as it was before the edge-culling rewrite, kept verbatim
//! (module `reference`) to time against and to check that the two agree bit for bit on every
//! pair of both groups before anything is timed. `OVERLAP_FUZZ=1 cargo bench --bench overlap`
//! instead compares them bit for bit on a few million pairs chosen to hit the degenerate cases
//! (integer-grid polygons with collinear edges and vertices on edges, the tiling displaced by
//! 0 to 1e-10, needles) and exits.

use criterion::{Criterion, criterion_group, criterion_main};
use polypack::geometry::parry_bridge::to_parry;
use polypack::geometry::{Aabb, Overlap, PairHint, Polygons, overlap, overlap_with};
use polypack::math::{Isometry, Point};
use polypack::sample::{Sample, SampleSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

/// The overlap kernel before the edge-culling rewrite: every edge clipped against every
/// half-plane of the other polygon, line by line.
mod reference {
    use polypack::geometry::{MAX_VERTICES, Overlap, area_centroid, intersection_polygon};
    use polypack::math::{Point, Real, Vector, cross, rot_ccw, rot_cw};

    /// Floor of the chord relative to √a: the kernel's current value (commit 98bca10 raised it
    /// from 1e-6 after the rewrite), so that the two still agree bit for bit.
    const CHORD_FLOOR: Real = 0.25;
    /// Distance from an edge line, relative to the coordinates' magnitude, below which a vertex
    /// counts as on the line (a few hundred ulps of the coordinates).
    const SNAP_DISTANCE: Real = 1e-13;
    /// Relative mismatch of the pieces' chain (Σ (q − p) against Σ |q − p|) above which they are
    /// taken not to close.
    const CLOSURE: Real = 1e-9;
    /// Overlaps with a ≤ this · |S|² are touching contacts and count as none.
    const TOUCH_AREA: Real = 1e-12;
    /// Below this · R² (R: the overlap's distance from the sums' origin) the centroid is taken
    /// from the clipped polygon about its own first vertex (the kernel's rule since c5ffc3d).
    const SLIVER_AREA: Real = 1e-6;

    /// Parameter intervals [t_in, t_out] of the edges of one polygon that lie inside the other.
    struct EdgeIntervals {
        t_in: [Real; MAX_VERTICES],
        t_out: [Real; MAX_VERTICES],
    }

    impl EdgeIntervals {
        #[inline(always)]
        fn nonempty(&self, i: usize) -> bool {
            self.t_out[i] > self.t_in[i]
        }
    }

    /// Clips every edge of `sub` against the half-planes of `clip` (both counter-clockwise) into
    /// `iv`. Returns `false` when an edge line of `clip` separates the polygons.
    /// `sub_is_first` decides collinear same-direction edges: kept for the first polygon, dropped
    /// for the second, so that a shared segment of ∂P is counted once.
    #[inline(always)]
    fn clip_edges(
        sub: &[Point],
        clip: &[Point],
        sub_is_first: bool,
        iv: &mut EdgeIntervals,
    ) -> bool {
        let n = sub.len();
        let m = clip.len();
        iv.t_in[..n].fill(0.0);
        iv.t_out[..n].fill(1.0);
        let mut f = [0.0; MAX_VERTICES + 1];
        for j in 0..m {
            let b0 = clip[j];
            let e = clip[if j + 1 == m { 0 } else { j + 1 }] - b0;
            // A vertex within round-off of the line is on it: edges that two polygons share up to
            // the last bit (the Voronoi tiling) must be classified the same way from both sides.
            let snap = SNAP_DISTANCE * (1.0 + b0.x.abs().max(b0.y.abs())) * e.norm();
            let mut any_inside = false;
            let mut all_inside = true;
            for i in 0..n {
                let c = cross(&e, &(sub[i] - b0));
                let v = if c.abs() <= snap { 0.0 } else { c };
                f[i] = v;
                any_inside |= v >= 0.0;
                all_inside &= v > 0.0;
            }
            if !any_inside {
                return false;
            }
            if all_inside {
                continue;
            }
            f[n] = f[0];
            for i in 0..n {
                let (f0, f1) = (f[i], f[i + 1]);
                if f0 >= 0.0 && f1 >= 0.0 {
                    if f0 == 0.0 && f1 == 0.0 && !sub_is_first {
                        let es = sub[if i + 1 == n { 0 } else { i + 1 }] - sub[i];
                        if es.dot(&e) > 0.0 {
                            iv.t_in[i] = 1.0;
                            iv.t_out[i] = 0.0;
                        }
                    }
                    continue;
                }
                // Both outside: empty (t_in = 2 > t_out). One end strictly inside, the other
                // strictly outside: f0 − f1 ≠ 0 and t* = f0/(f0 − f1) ∈ [0, 1].
                let t = if (f0 < 0.0) == (f1 < 0.0) {
                    2.0
                } else {
                    f0 / (f0 - f1)
                };
                if f0 < 0.0 {
                    iv.t_in[i] = iv.t_in[i].max(t);
                } else {
                    iv.t_out[i] = iv.t_out[i].min(t);
                }
            }
        }
        true
    }

    /// Running Green's-theorem sums over the pieces of ∂P, about a local origin.
    struct BoundarySums {
        origin: Point,
        twice_area: Real,
        moment: Vector,
        mins: Point,
        maxs: Point,
        /// Σ (q − p) and Σ |q − p| over the pieces: a closed boundary sums to zero.
        chain: Vector,
        length: Real,
    }

    impl BoundarySums {
        #[inline(always)]
        fn add_piece(&mut self, p: Point, q: Point) {
            let u = p - self.origin;
            let v = q - self.origin;
            let w = cross(&u, &v);
            self.twice_area += w;
            self.moment += (u + v) * w;
            self.chain += v - u;
            self.length += (v - u).norm();
            for r in [p, q] {
                self.mins.x = self.mins.x.min(r.x);
                self.mins.y = self.mins.y.min(r.y);
                self.maxs.x = self.maxs.x.max(r.x);
                self.maxs.y = self.maxs.y.max(r.y);
            }
        }
    }

    /// The overlap of the convex polygons `a` and `b`, given by their world-frame vertices
    /// (counter-clockwise) and the world positions of their centroids, or `None` when they do not
    /// overlap (including touching only). Never returns non-finite values for finite input.
    pub fn overlap_reference_kernel(
        a: &[Point],
        center_a: &Point,
        b: &[Point],
        center_b: &Point,
    ) -> Option<Overlap> {
        debug_assert!(a.len() >= 3 && a.len() <= MAX_VERTICES);
        debug_assert!(b.len() >= 3 && b.len() <= MAX_VERTICES);
        let mut in_b = EdgeIntervals {
            t_in: [0.0; MAX_VERTICES],
            t_out: [1.0; MAX_VERTICES],
        };
        let mut in_a = EdgeIntervals {
            t_in: [0.0; MAX_VERTICES],
            t_out: [1.0; MAX_VERTICES],
        };
        if !clip_edges(a, b, true, &mut in_b) || !clip_edges(b, a, false, &mut in_a) {
            return None;
        }

        let n = a.len();
        let m = b.len();
        let origin = Point::from((center_a.coords + center_b.coords) * 0.5);
        let mut sums = BoundarySums {
            origin,
            twice_area: 0.0,
            moment: Vector::zeros(),
            mins: Point::new(Real::INFINITY, Real::INFINITY),
            maxs: Point::new(Real::NEG_INFINITY, Real::NEG_INFINITY),
            chain: Vector::zeros(),
            length: 0.0,
        };
        let mut normal_a = Vector::zeros();
        // Entry and exit points of the arcs of ∂A inside B.
        let mut n_cross = 0;
        let mut first_entry = None;
        let mut first_exit = None;
        for i in 0..n {
            if !in_b.nonempty(i) {
                continue;
            }
            let p0 = a[i];
            let e = a[if i + 1 == n { 0 } else { i + 1 }] - p0;
            let (t0, t1) = (in_b.t_in[i], in_b.t_out[i]);
            let p = p0 + e * t0;
            let q = p0 + e * t1;
            sums.add_piece(p, q);
            normal_a += rot_cw(&e) * (t1 - t0);
            let prev = if i == 0 { n - 1 } else { i - 1 };
            let next = if i + 1 == n { 0 } else { i + 1 };
            if t0 > 0.0 || !(in_b.nonempty(prev) && in_b.t_out[prev] == 1.0) {
                n_cross += 1;
                first_entry.get_or_insert(p);
            }
            if t1 < 1.0 || !(in_b.nonempty(next) && in_b.t_in[next] == 0.0) {
                n_cross += 1;
                first_exit.get_or_insert(q);
            }
        }
        for i in 0..m {
            if !in_a.nonempty(i) {
                continue;
            }
            let p0 = b[i];
            let e = b[if i + 1 == m { 0 } else { i + 1 }] - p0;
            sums.add_piece(p0 + e * in_a.t_in[i], p0 + e * in_a.t_out[i]);
        }

        if sums.chain.norm() > CLOSURE * sums.length {
            // The pieces do not close: two nearly coincident edges were classified inconsistently
            // beyond what the snap absorbs. The clipped polygon is closed by construction.
            closed_polygon_sums(a, b, &mut sums);
        }
        let area = 0.5 * sums.twice_area;
        let chord_a = normal_a.norm();
        if !(area > TOUCH_AREA * chord_a * chord_a) {
            return None;
        }
        let mut point = origin + sums.moment / (3.0 * sums.twice_area);
        let r2 = (sums.mins - origin)
            .norm_squared()
            .max((sums.maxs - origin).norm_squared());
        if area < SLIVER_AREA * r2 {
            let poly = intersection_polygon(a, b);
            if poly.len() >= 3 {
                let (sliver, c) = area_centroid(&poly, poly[0]);
                if sliver > 0.0 && c.x.is_finite() && c.y.is_finite() {
                    point = c;
                }
            }
        }
        point.x = point.x.clamp(sums.mins.x, sums.maxs.x);
        point.y = point.y.clamp(sums.mins.y, sums.maxs.y);

        let floor = CHORD_FLOOR * area.sqrt();
        let chord = chord_a.max(floor);
        let normal = if chord_a >= floor {
            normal_a / chord_a
        } else {
            let d = center_b - center_a;
            let d = if d.norm() > 0.0 {
                d / d.norm()
            } else {
                Vector::x()
            };
            let blended = normal_a + d * (floor - chord_a);
            let len = blended.norm();
            if len > 0.0 && len.is_finite() {
                blended / len
            } else {
                d
            }
        };
        let tangent = rot_ccw(&normal);

        let (c1, c2) = match (n_cross, first_entry, first_exit) {
            (2, Some(entry), Some(exit)) => (entry, exit),
            (0, _, _) => (point, point),
            _ => extreme_crossings(a, &in_b, &tangent),
        };

        Some(Overlap {
            area,
            point,
            c1,
            c2,
            crossings: n_cross,
            chord,
            tangent,
            normal,
            delta: area / chord,
            branch_a: point - center_a,
            branch_b: point - center_b,
        })
    }

    /// Replaces the boundary sums by those of the Sutherland–Hodgman polygon A ∩ B.
    #[cold]
    fn closed_polygon_sums(a: &[Point], b: &[Point], sums: &mut BoundarySums) {
        sums.twice_area = 0.0;
        sums.moment = Vector::zeros();
        sums.mins = Point::new(Real::INFINITY, Real::INFINITY);
        sums.maxs = Point::new(Real::NEG_INFINITY, Real::NEG_INFINITY);
        sums.chain = Vector::zeros();
        sums.length = 0.0;
        let poly = intersection_polygon(a, b);
        for k in 0..poly.len() {
            sums.add_piece(poly[k], poly[(k + 1) % poly.len()]);
        }
    }

    /// The crossing points of ∂A with ∂B that lie farthest apart along `tangent` (the rare case of
    /// more than two crossings; recomputed here so that the common case stores none).
    fn extreme_crossings(a: &[Point], in_b: &EdgeIntervals, tangent: &Vector) -> (Point, Point) {
        let n = a.len();
        let mut lo: Option<Point> = None;
        let mut hi: Option<Point> = None;
        let mut consider = |p: Point| {
            let s = tangent.dot(&p.coords);
            if lo.is_none_or(|q| s < tangent.dot(&q.coords)) {
                lo = Some(p);
            }
            if hi.is_none_or(|q| s > tangent.dot(&q.coords)) {
                hi = Some(p);
            }
        };
        for i in 0..n {
            if !in_b.nonempty(i) {
                continue;
            }
            let prev = if i == 0 { n - 1 } else { i - 1 };
            let next = if i + 1 == n { 0 } else { i + 1 };
            let e = a[next] - a[i];
            if in_b.t_in[i] > 0.0 || !(in_b.nonempty(prev) && in_b.t_out[prev] == 1.0) {
                consider(a[i] + e * in_b.t_in[i]);
            }
            if in_b.t_out[i] < 1.0 || !(in_b.nonempty(next) && in_b.t_in[next] == 0.0) {
                consider(a[i] + e * in_b.t_out[i]);
            }
        }
        let lo = lo.expect("more than two crossings were counted");
        (lo, hi.unwrap_or(lo))
    }
}

struct Pair {
    a: Vec<Point>,
    ca: Point,
    b: Vec<Point>,
    cb: Point,
}

fn sample() -> Sample {
    Sample::generate(&SampleSpec {
        nx: 10,
        ny: 10,
        seed: 1,
    })
    .unwrap()
}

fn boxes(sample: &Sample) -> Vec<Aabb> {
    (0..sample.len())
        .map(|k| Aabb::from_points(&sample.world_vertices(k)))
        .collect()
}

/// Neighbouring cells pushed into each other: every pair overlaps.
fn pushed_pairs(sample: &Sample) -> Vec<Pair> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = sample.len();
    let boxes = boxes(sample);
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
            if reference::overlap_reference_kernel(&a, &ca, &b, &cb).is_some() {
                out.push(Pair { a, ca, b, cb });
            }
        }
    }
    out
}

/// Half the default neighbour-list skin: the stepper's candidates have boxes loosened by this
/// that intersect.
const CANDIDATE_MARGIN: f64 = 0.025;

/// Candidate pairs that do not overlap: cells of the unpushed tiling whose loosened boxes
/// intersect, the second pulled 1 % of the centroid distance away from the first.
fn near_miss_pairs(sample: &Sample) -> Vec<Pair> {
    let n = sample.len();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let d = sample.positions[j] - sample.positions[i];
            let pose_i = Isometry::new(sample.positions[i].coords, 0.0);
            let pose_j = Isometry::new(sample.positions[j].coords + d * 0.01, 0.0);
            let a = sample.polygons[i].world_vertices(&pose_i);
            let b = sample.polygons[j].world_vertices(&pose_j);
            let (ca, cb) = (
                Point::from(pose_i.translation.vector),
                Point::from(pose_j.translation.vector),
            );
            let (box_a, box_b) = (Aabb::from_points(&a), Aabb::from_points(&b));
            if box_a
                .loosened(CANDIDATE_MARGIN)
                .intersects(&box_b.loosened(CANDIDATE_MARGIN))
                && reference::overlap_reference_kernel(&a, &ca, &b, &cb).is_none()
            {
                out.push(Pair { a, ca, b, cb });
            }
        }
    }
    out
}

fn bits(o: &Option<Overlap>) -> Option<Vec<u64>> {
    o.map(|o| {
        [
            o.area,
            o.point.x,
            o.point.y,
            o.c1.x,
            o.c1.y,
            o.c2.x,
            o.c2.y,
            o.crossings as f64,
            o.chord,
            o.tangent.x,
            o.tangent.y,
            o.normal.x,
            o.normal.y,
            o.delta,
            o.branch_a.x,
            o.branch_a.y,
            o.branch_b.x,
            o.branch_b.y,
        ]
        .iter()
        .map(|x| x.to_bits())
        .collect()
    })
}

/// Both kernels must give the same result to the last bit on every pair (both orders).
fn check_against_reference(pairs: &[Pair]) {
    for p in pairs {
        for (a, ca, b, cb) in [(&p.a, &p.ca, &p.b, &p.cb), (&p.b, &p.cb, &p.a, &p.ca)] {
            let ours = overlap(a, ca, b, cb);
            let theirs = reference::overlap_reference_kernel(a, ca, b, cb);
            assert_eq!(
                bits(&ours),
                bits(&theirs),
                "kernel {ours:?} vs reference {theirs:?} for {a:?} / {b:?}"
            );
        }
    }
}

fn bench_group(c: &mut Criterion, name: &str, pairs: &[Pair]) {
    let parry_pairs: Vec<(Vec<_>, Vec<_>)> = pairs
        .iter()
        .map(|p| {
            (
                p.a.iter().map(to_parry).collect(),
                p.b.iter().map(to_parry).collect(),
            )
        })
        .collect();
    let mut group = c.benchmark_group(name);
    group.throughput(criterion::Throughput::Elements(pairs.len() as u64));
    // `Overlapped` is the hint the engine gives a pair in contact at the last evaluation (for
    // the near misses the kernel then runs the clip instead of the near-miss test: what a pair
    // that came apart costs).
    for (label, hint) in [
        ("polypack_kernel", PairHint::Unknown),
        ("polypack_kernel_hinted_overlapped", PairHint::Overlapped),
    ] {
        group.bench_function(label, |bencher| {
            bencher.iter(|| {
                let mut acc = 0.0;
                for p in pairs {
                    let (a, b, hint) = (black_box(&p.a), black_box(&p.b), black_box(hint));
                    if let Some(o) = overlap_with(a, &p.ca, b, &p.cb, hint) {
                        acc += o.delta;
                    }
                }
                acc
            })
        });
    }
    group.bench_function("reference_kernel", |bencher| {
        bencher.iter(|| {
            let mut acc = 0.0;
            for p in pairs {
                if let Some(o) = reference::overlap_reference_kernel(
                    black_box(&p.a),
                    &p.ca,
                    black_box(&p.b),
                    &p.cb,
                ) {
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
}

fn bench(c: &mut Criterion) {
    if std::env::var_os("OVERLAP_FUZZ").is_some() {
        fuzz::run();
        std::process::exit(0);
    }
    let sample = sample();
    let pushed = pushed_pairs(&sample);
    let near_miss = near_miss_pairs(&sample);
    check_against_reference(&pushed);
    check_against_reference(&near_miss);
    eprintln!(
        "{} overlapping neighbour pairs, {} near-miss candidate pairs; the kernel agrees with \
         the reference bit for bit on all of them",
        pushed.len(),
        near_miss.len()
    );
    bench_group(c, "overlap_per_pair", &pushed);
    bench_group(c, "near_miss_per_pair", &near_miss);
}

/// The step bench's dense packing (benches/step.rs): a `side` × `side` tiling compressed by
/// 0.1 % about its centre, its world vertices in one flat array as the engine holds them, and
/// its candidate pairs (boxes loosened by half the default skin intersect) in the engine's order,
/// by first then second particle.
struct Packing {
    world: Polygons,
    centres: Vec<Point>,
    pairs: Vec<(u32, u32)>,
}

fn packing(side: u32) -> Packing {
    let sample = Sample::generate(&SampleSpec {
        nx: side,
        ny: side,
        seed: 1,
    })
    .unwrap();
    let centre = Point::new(f64::from(side) / 2.0, f64::from(side) / 2.0);
    let (mut vertices, mut offsets, mut centres) = (Vec::new(), vec![0], Vec::new());
    for (shape, x) in sample.polygons.iter().zip(&sample.positions) {
        let x = centre + (x - centre) * 0.999;
        vertices.extend(shape.world_vertices(&Isometry::new(x.coords, 0.0)));
        offsets.push(vertices.len());
        centres.push(x);
    }
    let world = Polygons::new(vertices, offsets).unwrap();
    let view = world.view();
    let boxes: Vec<Aabb> = (0..view.len())
        .map(|k| Aabb::from_points(view.get(k)).loosened(CANDIDATE_MARGIN))
        .collect();
    // Cells are in lattice order, row by row: a cell's neighbours are within a few rows.
    let reach = 3 * side as usize;
    let mut pairs = Vec::new();
    for i in 0..boxes.len() {
        for j in i + 1..(i + reach).min(boxes.len()) {
            if boxes[i].intersects(&boxes[j]) {
                pairs.push((i as u32, j as u32));
            }
        }
    }
    Packing {
        world,
        centres,
        pairs,
    }
}

/// The kernel over `pairs` of the packing `p`, in their order (the sum of δ, so that nothing is
/// optimised away), each pair with the hint `hint(k)`.
fn sweep_with(p: &Packing, pairs: &[(u32, u32)], hint: impl Fn(usize) -> PairHint) -> f64 {
    let view = p.world.view();
    let mut acc = 0.0;
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        if let Some(o) = overlap_with(
            black_box(view.get(i)),
            &p.centres[i],
            black_box(view.get(j)),
            &p.centres[j],
            black_box(hint(k)),
        ) {
            acc += o.delta;
        }
    }
    acc
}

/// [`sweep_with`] without hints.
fn sweep(p: &Packing, pairs: &[(u32, u32)]) -> f64 {
    sweep_with(p, pairs, |_| PairHint::Unknown)
}

/// [`sweep_with`] with the hint the engine gives each pair: `Overlapped` for those in contact
/// at the last evaluation (`overlapped[k]`, here the same packing), so that the near-miss test
/// runs only for the others.
fn sweep_hinted(p: &Packing, pairs: &[(u32, u32)], overlapped: &[bool]) -> f64 {
    sweep_with(p, pairs, |k| {
        if overlapped[k] {
            PairHint::Overlapped
        } else {
            PairHint::Unknown
        }
    })
}

/// The kernel over every candidate pair of the step bench's packings, in the engine's order and
/// memory layout: what a step's contact phase asks of it, without the rest of the step.
///
/// `_hinted`: the same sweep with the hint the engine gives ([`PairHint::Overlapped`] for the
/// pairs in contact at the last evaluation, which skips their near-miss test).
///
/// For 100 × 100 also two subsets of its pairs, those of 100 and of 1 000 consecutive particles
/// from the middle: both sit in the caches, but only the first is few enough pairs for the
/// branch predictor to learn them over the repeats. What the first saves against the others
/// is what the kernel's branches cost on pairs it meets once per step — as at 10⁴ particles,
/// and unlike the 262 pairs of `overlap_per_pair` or a 10 × 10 sample.
fn bench_packings(c: &mut Criterion) {
    let mut group = c.benchmark_group("step_packing");
    for side in [10u32, 32, 100, 316] {
        let p = packing(side);
        let view = p.world.view();
        let overlapped: Vec<bool> = p
            .pairs
            .iter()
            .map(|&(i, j)| {
                let (i, j) = (i as usize, j as usize);
                overlap(view.get(i), &p.centres[i], view.get(j), &p.centres[j]).is_some()
            })
            .collect();
        let overlapping = overlapped.iter().filter(|&&o| o).count();
        eprintln!(
            "step_packing/{side}x{side}: {} particles, {} candidate pairs, {overlapping} overlapping",
            view.len(),
            p.pairs.len()
        );
        group.throughput(criterion::Throughput::Elements(p.pairs.len() as u64));
        group.sample_size(if side >= 100 { 10 } else { 50 });
        group.bench_function(format!("{side}x{side}"), |bencher| {
            bencher.iter(|| sweep(&p, &p.pairs))
        });
        group.bench_function(format!("{side}x{side}_hinted"), |bencher| {
            bencher.iter(|| sweep_hinted(&p, &p.pairs, &overlapped))
        });
        if side == 100 {
            let middle = side * side / 2;
            for count in [100, 1000] {
                let subset: Vec<(u32, u32)> = p
                    .pairs
                    .iter()
                    .copied()
                    .filter(|&(i, _)| (middle..middle + count).contains(&i))
                    .collect();
                group.throughput(criterion::Throughput::Elements(subset.len() as u64));
                group.sample_size(50);
                group.bench_function(format!("{side}x{side}_{count}_particles"), |bencher| {
                    bencher.iter(|| sweep(&p, &subset))
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench, bench_packings);
criterion_main!(benches);

/// The kernel against the reference, bit for bit, on pairs chosen to hit the degenerate cases.
mod fuzz {
    use super::*;
    use polypack::geometry::{ConvexPolygon, area_centroid};
    use polypack::math::{Real, Vector};

    /// The strictly convex hull of `pts`, counter-clockwise (monotone chain).
    fn hull(mut pts: Vec<Point>) -> Vec<Point> {
        pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        pts.dedup();
        if pts.len() < 3 {
            return pts;
        }
        let turn =
            |o: &Point, a: &Point, b: &Point| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
        let chain = |pts: &mut dyn Iterator<Item = &Point>| {
            let mut out: Vec<Point> = Vec::new();
            for p in pts {
                while out.len() >= 2 && turn(&out[out.len() - 2], &out[out.len() - 1], p) <= 0.0 {
                    out.pop();
                }
                out.push(*p);
            }
            out.pop();
            out
        };
        let mut lower = chain(&mut pts.iter());
        lower.extend(chain(&mut pts.iter().rev()));
        lower
    }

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

    #[derive(Default)]
    struct Tally {
        compared: usize,
        overlapping: usize,
        mismatches: usize,
        /// Pairs whose result with `PairHint::Overlapped` differs from the plain kernel's.
        hint_mismatches: usize,
    }

    impl Tally {
        /// Both orders of the pair, centroids from the shoelace formula.
        fn check(&mut self, a: &[Point], b: &[Point]) {
            if !(3..=32).contains(&a.len()) || !(3..=32).contains(&b.len()) {
                return;
            }
            let ca = area_centroid(a, a[0]).1;
            let cb = area_centroid(b, b[0]).1;
            for (x, cx, y, cy) in [(a, &ca, b, &cb), (b, &cb, a, &ca)] {
                let ours = overlap(x, cx, y, cy);
                let theirs = reference::overlap_reference_kernel(x, cx, y, cy);
                // The engine's hint for a pair that was in contact skips the near-miss test;
                // the result must not change.
                let hinted = overlap_with(x, cx, y, cy, PairHint::Overlapped);
                self.compared += 1;
                self.overlapping += usize::from(theirs.is_some());
                if bits(&hinted) != bits(&ours) {
                    self.hint_mismatches += 1;
                    if self.hint_mismatches <= 10 {
                        eprintln!("hint mismatch: {hinted:?}\n   vs {ours:?}\n  for {x:?} / {y:?}");
                    }
                }
                if bits(&ours) != bits(&theirs) {
                    self.mismatches += 1;
                    if self.mismatches <= 10 {
                        eprintln!(
                            "mismatch: {ours:?}\n   vs reference {theirs:?}\n  for {x:?} / {y:?}"
                        );
                    }
                }
            }
        }

        fn report(&self, what: &str) {
            eprintln!(
                "{what}: {} compared so far ({} overlapping), {} mismatches, {} with the hint",
                self.compared, self.overlapping, self.mismatches, self.hint_mismatches
            );
        }
    }

    pub fn run() {
        let mut tally = Tally::default();
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        // Random ellipse polygons, from deep overlaps to just apart.
        for _ in 0..300_000 {
            let (pa, pb) = (random_convex(&mut rng), random_convex(&mut rng));
            let ia = Isometry::new(
                Vector::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)),
                rng.random_range(-3.2..3.2),
            );
            let dir = rng.random_range(0.0..std::f64::consts::TAU);
            let dist = rng.random_range(0.0..(pa.radius() + pb.radius()) * 1.2);
            let ib = Isometry::new(
                ia.translation.vector + Vector::new(dir.cos(), dir.sin()) * dist,
                rng.random_range(-3.2..3.2),
            );
            tally.check(&pa.world_vertices(&ia), &pb.world_vertices(&ib));
        }
        tally.report("ellipses");
        // Hulls of integer-grid points at integer offsets (collinear edges, vertices on edges,
        // touching), and the same scaled, shifted and perturbed by 0 to 1e-9.
        for _ in 0..300_000 {
            let k = rng.random_range(3..9);
            let r = rng.random_range(2..6);
            let grid_polygon = |rng: &mut ChaCha8Rng| {
                hull(
                    (0..k)
                        .map(|_| {
                            let (x, y) = (rng.random_range(-r..=r), rng.random_range(-r..=r));
                            Point::new(x as Real, y as Real)
                        })
                        .collect(),
                )
            };
            let a = grid_polygon(&mut rng);
            let (ox, oy) = (
                rng.random_range(-2 * r..=2 * r),
                rng.random_range(-2 * r..=2 * r),
            );
            let off = Vector::new(ox as Real, oy as Real);
            let b: Vec<Point> = grid_polygon(&mut rng)
                .into_iter()
                .map(|p| p + off)
                .collect();
            tally.check(&a, &b);
            let scale = rng.random_range(0.1..3.0);
            let shift = Vector::new(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
            let tiny =
                [0.0, 1e-16, 1e-15, 1e-14, 1e-13, 1e-12, 1e-11, 1e-9][rng.random_range(0..8)];
            let nudge = Vector::new(
                rng.random_range(-tiny..=tiny),
                rng.random_range(-tiny..=tiny),
            );
            let a: Vec<Point> = a
                .iter()
                .map(|p| Point::from(p.coords * scale + shift))
                .collect();
            let b: Vec<Point> = b
                .iter()
                .map(|p| Point::from(p.coords * scale + shift + nudge))
                .collect();
            tally.check(&a, &b);
        }
        tally.report("grid hulls");
        // The tiling as generated (shared edges equal up to round-off) and with one cell of each
        // neighbouring pair displaced along the centroid line by 0 to 1e-10, pushed 1e-3 and
        // 5 % or pulled 1e-3, and twisted by 0, 1e-14 or 1e-9.
        for seed in 1..6 {
            let sample = Sample::generate(&SampleSpec {
                nx: 10,
                ny: 10,
                seed,
            })
            .unwrap();
            let boxes = boxes(&sample);
            for i in 0..sample.len() {
                for j in i + 1..sample.len() {
                    if !boxes[i].loosened(0.05).intersects(&boxes[j].loosened(0.05)) {
                        continue;
                    }
                    tally.check(&sample.world_vertices(i), &sample.world_vertices(j));
                    let d = sample.positions[j] - sample.positions[i];
                    let a = sample.polygons[i]
                        .world_vertices(&Isometry::new(sample.positions[i].coords, 0.0));
                    for eps in [
                        0.0, 1e-16, -1e-16, 1e-15, -1e-15, 1e-14, -1e-14, 1e-13, -1e-13, 1e-12,
                        -1e-12, 1e-10, -1e-10, -1e-3, 1e-3, -0.05,
                    ] {
                        for twist in [0.0, 1e-14, 1e-9] {
                            let pose = Isometry::new(sample.positions[j].coords + d * eps, twist);
                            tally.check(&a, &sample.polygons[j].world_vertices(&pose));
                        }
                    }
                }
            }
        }
        tally.report("tiling");
        // Needles (interior angles down to 2e-8) against random polygons, and a box edge just
        // beyond a needle's tip, by 1e-16 to 1e-2.
        for _ in 0..200_000 {
            let w = [1e-2, 1e-4, 1e-6, 1e-8][rng.random_range(0..4)];
            let needle = [
                Point::new(0.0, 0.0),
                Point::new(1.0, -w),
                Point::new(1.0, w),
            ];
            let pose = Isometry::new(
                Vector::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)),
                rng.random_range(-3.2..3.2),
            );
            let a: Vec<Point> = needle.iter().map(|p| pose * p).collect();
            let other = Isometry::new(
                Vector::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)),
                rng.random_range(-3.2..3.2),
            );
            tally.check(&a, &random_convex(&mut rng).world_vertices(&other));
        }
        for w in [1e-2, 1e-4, 1e-6, 1e-8, 1e-10] {
            for k in 0..200 {
                let gap = 10f64.powf(-16.0 + 14.0 * k as f64 / 200.0);
                for side in [1.0, -1.0] {
                    let needle = [
                        Point::new(0.0, 0.0),
                        Point::new(1.0, -w),
                        Point::new(1.0, w),
                    ];
                    let x = -side * gap;
                    let wall = [
                        Point::new(x - 1.0, -1.0),
                        Point::new(x, -1.0),
                        Point::new(x, 1.0),
                        Point::new(x - 1.0, 1.0),
                    ];
                    tally.check(&needle, &wall);
                    let pose = Isometry::new(Vector::new(0.3, 0.7), 0.4);
                    let moved = |p: &[Point]| p.iter().map(|p| pose * p).collect::<Vec<_>>();
                    tally.check(&moved(&needle), &moved(&wall));
                }
            }
        }
        tally.report("needles");
        assert_eq!(tally.mismatches, 0, "the kernel differs from the reference");
        assert_eq!(
            tally.hint_mismatches, 0,
            "the pair hint changes the kernel's result"
        );
    }
}
