//! Shared helpers of the membrane tests (included by them with `#[path]`): packings built from the
//! Voronoi sample, random perturbations of them, brute-force candidate pairs, and independent
//! geometry (monotone-chain hull, segment intersection) written without the crate's code.
#![allow(dead_code)]

use polypack::math::{Isometry, Point, Real, Vector, cross};
use polypack::membrane::{Contour, Membrane};
use polypack::sample::{Sample, SampleSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Polygons in one state: world vertices (flat + offsets) and the poses that produced them.
pub struct Packing {
    pub vertices: Vec<Point>,
    pub offsets: Vec<usize>,
    pub poses: Vec<Isometry>,
    pub pairs: Vec<(u32, u32)>,
}

impl Packing {
    pub fn walk(&self) -> Contour {
        Contour::walk(&self.vertices, &self.offsets, &self.poses, &self.pairs)
            .expect("the walk closes")
    }

    pub fn membrane(&self, theta_th: Real) -> Membrane {
        Membrane::build(
            &self.vertices,
            &self.offsets,
            &self.poses,
            &self.pairs,
            theta_th,
        )
        .expect("the membrane builds")
    }

    pub fn polygon(&self, k: u32) -> &[Point] {
        &self.vertices[self.offsets[k as usize]..self.offsets[k as usize + 1]]
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }
}

pub fn sample(nx: u32, ny: u32, seed: u64) -> Sample {
    Sample::generate(&SampleSpec { nx, ny, seed }).expect("valid spec")
}

/// The packing of `sample` with every polygon at `poses[k]`.
pub fn packing_with_poses(sample: &Sample, poses: Vec<Isometry>) -> Packing {
    let mut vertices = Vec::new();
    let mut offsets = vec![0];
    for (k, polygon) in sample.polygons.iter().enumerate() {
        vertices.extend(polygon.vertices().iter().map(|p| poses[k] * p));
        offsets.push(vertices.len());
    }
    let pairs = aabb_pairs(&vertices, &offsets, 1e-6);
    Packing {
        vertices,
        offsets,
        poses,
        pairs,
    }
}

/// The sample as generated (the exact tiling).
pub fn tiling(nx: u32, ny: u32, seed: u64) -> Packing {
    let s = sample(nx, ny, seed);
    let poses = (0..s.len()).map(|k| s.world_from_body(k)).collect();
    packing_with_poses(&s, poses)
}

/// The sample with every polygon rotated about its centroid by up to `max_angle` and shifted by
/// up to `max_shift` in x and y (uniform), so that neighbours overlap slightly or open gaps.
pub fn perturbed(nx: u32, ny: u32, seed: u64, max_angle: Real, max_shift: Real) -> Packing {
    let s = sample(nx, ny, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let poses = s
        .positions
        .iter()
        .map(|c| {
            let angle = rng.random_range(-max_angle..=max_angle);
            let dx = rng.random_range(-max_shift..=max_shift);
            let dy = rng.random_range(-max_shift..=max_shift);
            Isometry::new(Vector::new(c.x + dx, c.y + dy), angle)
        })
        .collect();
    packing_with_poses(&s, poses)
}

/// All pairs i < j whose bounding boxes, grown by `margin`, intersect (brute force).
pub fn aabb_pairs(vertices: &[Point], offsets: &[usize], margin: Real) -> Vec<(u32, u32)> {
    let boxes: Vec<(Point, Point)> = offsets
        .windows(2)
        .map(|w| {
            let poly = &vertices[w[0]..w[1]];
            let lo = poly.iter().fold(poly[0], |a, p| a.inf(p));
            let hi = poly.iter().fold(poly[0], |a, p| a.sup(p));
            (lo - Vector::repeat(margin), hi + Vector::repeat(margin))
        })
        .collect();
    let mut pairs = Vec::new();
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            let (a, b) = (boxes[i], boxes[j]);
            if a.0.x <= b.1.x && b.0.x <= a.1.x && a.0.y <= b.1.y && b.0.y <= a.1.y {
                pairs.push((i as u32, j as u32));
            }
        }
    }
    pairs
}

/// Strict convex hull (Andrew's monotone chain), counter-clockwise, collinear points dropped.
pub fn monotone_chain(points: &[Point]) -> Vec<Point> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<Point> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2 {
                let a = hull[hull.len() - 2];
                let b = hull[hull.len() - 1];
                if cross(&(b - a), &(q - b)) <= 0.0 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

/// Distance from `p` to the segment a b.
pub fn distance_to_segment(p: &Point, a: &Point, b: &Point) -> Real {
    let d = b - a;
    let t = if d.norm_squared() > 0.0 {
        ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm()
}

/// Distance from `p` to the boundary of a closed polygon.
pub fn distance_to_boundary(p: &Point, polygon: &[Point]) -> Real {
    let n = polygon.len();
    (0..n)
        .map(|k| distance_to_segment(p, &polygon[k], &polygon[(k + 1) % n]))
        .fold(Real::INFINITY, Real::min)
}

/// Whether the closed segments a b and c d share a point (orientation tests).
pub fn segments_intersect(a: &Point, b: &Point, c: &Point, d: &Point) -> bool {
    let o = |p: &Point, q: &Point, r: &Point| cross(&(q - p), &(r - p));
    let on = |p: &Point, q: &Point, r: &Point| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

/// The first pair of non-adjacent edges of the closed polyline that intersect, if any.
pub fn self_intersection(points: &[Point]) -> Option<(usize, usize)> {
    let n = points.len();
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if segments_intersect(
                &points[i],
                &points[(i + 1) % n],
                &points[j],
                &points[(j + 1) % n],
            ) {
                return Some((i, j));
            }
        }
    }
    None
}

/// The sample with its polygons moved toward the centre by the factor `squeeze` (< 1, so every
/// pair of neighbours overlaps) and then perturbed as in [`perturbed`] by less than the squeeze.
pub fn squeezed(
    nx: u32,
    ny: u32,
    seed: u64,
    squeeze: Real,
    max_angle: Real,
    max_shift: Real,
) -> Packing {
    let s = sample(nx, ny, seed);
    let centre = Point::new(0.5 * nx as Real, 0.5 * ny as Real);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xc0de);
    let poses = s
        .positions
        .iter()
        .map(|c| {
            let c = centre + (c - centre) * squeeze;
            let angle = rng.random_range(-max_angle..=max_angle);
            let dx = rng.random_range(-max_shift..=max_shift);
            let dy = rng.random_range(-max_shift..=max_shift);
            Isometry::new(Vector::new(c.x + dx, c.y + dy), angle)
        })
        .collect();
    packing_with_poses(&s, poses)
}

/// Winding number of the closed polygon `points` around `p` (0 outside).
pub fn winding_number(p: &Point, points: &[Point]) -> i32 {
    let n = points.len();
    let mut w = 0;
    for k in 0..n {
        let (a, b) = (points[k], points[(k + 1) % n]);
        if a.y <= p.y {
            if b.y > p.y && cross(&(b - a), &(p - a)) > 0.0 {
                w += 1;
            }
        } else if b.y <= p.y && cross(&(b - a), &(p - a)) < 0.0 {
            w -= 1;
        }
    }
    w
}

/// How deep `p` lies inside the convex counter-clockwise polygon (negative outside).
pub fn depth_inside(p: &Point, polygon: &[Point]) -> Real {
    let n = polygon.len();
    (0..n)
        .map(|k| {
            let (a, b) = (polygon[k], polygon[(k + 1) % n]);
            cross(&(b - a), &(p - a)) / (b - a).norm()
        })
        .fold(Real::INFINITY, Real::min)
}

/// Signed area by the shoelace formula, about the first point.
pub fn shoelace(points: &[Point]) -> Real {
    let o = points[0];
    let n = points.len();
    0.5 * (0..n)
        .map(|k| cross(&(points[k] - o), &(points[(k + 1) % n] - o)))
        .sum::<Real>()
}
