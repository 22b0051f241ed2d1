//! The broad phase: a Verlet list of candidate contact pairs over skin-loosened bounding boxes.
//!
//! At a rebuild every particle's box is loosened by `skin/2` and binned, by its min corner, in a
//! uniform grid whose cells are at least as large as the largest loosened box. Two boxes can then
//! only intersect if their min corners lie in neighbouring cells, so each box is tested against
//! the (normally 3×3) cells around it: O(n) work per rebuild for packings of similar-sized
//! polygons. The grid is a counting sort of particle indices by cell (CSR), so a warm rebuild
//! allocates nothing.
//!
//! The list stays valid — it holds every pair whose *current* exact boxes intersect — as long as
//! no vertex has moved by more than `skin/2` since the rebuild: each box then still lies inside its
//! loosened box of the rebuild. For a rigid body a vertex at distance ≤ r from the centroid moves
//! by at most |Δx| + r·|Δθ|, which [`NeighbourList::update`] checks each call, rebuilding only when
//! the bound fails.
//!
//! The grid has at most 4n cells whatever the spread of the positions: when the boxes span more
//! cells than that (a particle flung far away), the grid wraps around — cell (cx, cy) is stored in
//! bucket (cx mod nx, cy mod ny) — which merges distant cells but never loses a pair.

use crate::geometry::{Aabb, PolygonsView};
use crate::math::{Point, Real, Vector};

/// Relative allowance for round-off in the caller's vertex positions and in the move test,
/// added to the `skin/2` margin of each box in units of the box's largest coordinate magnitude.
/// Those errors are a few ulps (~1e-16 relative); this is far above them and far below any
/// physical length.
const ROUNDOFF_SLACK: Real = 1.0e-12;

/// Relative growth of the grid cell over the largest loosened box, so that the cell bounds the
/// exact box extent despite the rounding of `maxs - mins`.
const CELL_GROWTH: Real = 1.0e-9;

/// A Verlet-style list of candidate contact pairs, rebuilt only when some particle has moved by
/// more than half the skin since the last rebuild.
#[derive(Clone, Debug)]
pub struct NeighbourList {
    skin: Real,
    /// Whether the next [`update`](Self::update) must rebuild regardless of motion.
    stale: bool,
    rebuilds: u64,
    /// Centroids and angles at the last rebuild: the reference of the move test.
    ref_positions: Vec<Point>,
    ref_angles: Vec<Real>,
    /// Loosened boxes at the last rebuild.
    boxes: Vec<Aabb>,
    /// Grid bucket of each particle at the last rebuild.
    bucket_of: Vec<u32>,
    /// The particles of bucket `b` are `cell_items[cell_start[b]..cell_start[b + 1]]`, ascending.
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    pairs: Vec<(u32, u32)>,
}

/// One axis of the grid: cell coordinate `c(x) = ⌊(x − origin)·inv_cell⌋` for `x ≥ origin`. Any
/// coordinate function monotone in `x` would be correct, whatever its rounding: that is the only
/// property the pair search relies on.
#[derive(Clone, Copy, Debug)]
struct GridAxis {
    origin: Real,
    cell: Real,
    inv_cell: Real,
    /// Largest cell coordinate of a stored min corner (the smallest is 0).
    last: i64,
    /// Buckets along this axis; `dim ≤ last + 1`, fewer when the grid wraps.
    dim: i64,
}

impl GridAxis {
    #[inline(always)]
    fn coord(&self, x: Real) -> i64 {
        // The cast truncates: the floor for `x ≥ origin` (all stored corners), and monotone
        // everywhere, saturating beyond i64. (`floor` is a libm call on baseline x86-64.)
        ((x - self.origin) * self.inv_cell) as i64
    }

    /// The bucket column of cell coordinate `c ≥ 0`; the division only when the grid wraps.
    #[inline(always)]
    fn wrap(&self, c: i64) -> i64 {
        if c < self.dim { c } else { c % self.dim }
    }

    /// The cell coordinates to scan for boxes that may meet `[lo, hi]` along this axis: a box `j`
    /// meeting it has `lo − cell ≤ minsⱼ ≤ hi`. Clamped to the occupied cells and to `dim`
    /// consecutive cells, which already reach every bucket column exactly once.
    #[inline(always)]
    fn range(&self, lo: Real, hi: Real) -> (i64, i64) {
        // `next_down` makes the rounded `lo − cell` a lower bound of the exact one.
        let a = self.coord((lo - self.cell).next_down()).max(0);
        let b = self
            .coord(hi)
            .min(self.last)
            .min(a.saturating_add(self.dim - 1));
        (a, b)
    }
}

impl NeighbourList {
    /// An empty list; the first [`update`](Self::update) builds it.
    ///
    /// `skin` > 0: the margin by which each box is loosened at a rebuild (each particle may move
    /// `skin/2` before the next one). Larger skins rebuild less often but carry more candidates.
    ///
    /// # Panics
    /// If `skin` is not finite and positive.
    pub fn new(skin: Real) -> Self {
        assert!(
            skin.is_finite() && skin > 0.0,
            "the broad-phase skin must be finite and positive, got {skin}"
        );
        NeighbourList {
            skin,
            stale: true,
            rebuilds: 0,
            ref_positions: Vec::new(),
            ref_angles: Vec::new(),
            boxes: Vec::new(),
            bucket_of: Vec::new(),
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            pairs: Vec::new(),
        }
    }

    /// Brings the list up to date with the current configuration; returns whether it rebuilt.
    ///
    /// `polygons` are the world vertices of all particles; `positions` are the
    /// centroids, `angles` the orientations, and `radii` bound the distance from centroid to
    /// vertex. The list is rebuilt on the first call, after [`invalidate`](Self::invalidate), when
    /// `n` changed, or when some particle has moved since the last rebuild by more than `skin/2`,
    /// measured conservatively as |Δx| + r·|Δθ| (an angle that wraps by 2π only costs a spurious
    /// rebuild). Otherwise only that O(n) test runs and `polygons` are not read.
    ///
    /// Afterwards [`pairs`](Self::pairs) holds every pair whose current exact boxes intersect.
    ///
    /// Non-finite input (a NaN or infinite position, angle, radius or vertex, or a box too large
    /// for `f64`) is not an error here: the list is left empty and stale, `true` is returned, and
    /// detecting the blow-up is left to the caller's own finiteness check.
    ///
    /// # Panics
    /// If the slice lengths disagree with the number of polygons.
    pub fn update(
        &mut self,
        polygons: PolygonsView<'_>,
        positions: &[Point],
        angles: &[Real],
        radii: &[Real],
    ) -> bool {
        let moved = self.moved_too_far_in(0, positions, angles, radii);
        self.update_checked(moved, polygons, positions, angles, radii)
    }

    /// [`update`](Self::update) with its displacement test already made: `moved` is whether
    /// [`moved_too_far_in`](Self::moved_too_far_in) found a particle that moved too far, asked
    /// of every particle (in blocks, e.g. in parallel beside other per-particle work).
    ///
    /// # Panics
    /// If the slice lengths disagree with the number of polygons.
    pub fn update_checked(
        &mut self,
        moved: bool,
        polygons: PolygonsView<'_>,
        positions: &[Point],
        angles: &[Real],
        radii: &[Real],
    ) -> bool {
        let n = positions.len();
        assert_eq!(polygons.len(), n, "one polygon per particle");
        assert_eq!(angles.len(), n, "one angle per particle");
        assert_eq!(radii.len(), n, "one radius per particle");
        if self.stale || self.ref_positions.len() != n || moved {
            self.rebuild(polygons, positions, angles, radii);
            true
        } else {
            false
        }
    }

    /// Forces a rebuild at the next [`update`](Self::update), e.g. after a checkpoint restore.
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// The candidate pairs `(i, j)`, `i < j`, sorted lexicographically without duplicates: every
    /// pair whose loosened boxes intersected at the last rebuild.
    pub fn pairs(&self) -> &[(u32, u32)] {
        &self.pairs
    }

    /// The number of rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// The margin by which boxes are loosened at a rebuild.
    pub fn skin(&self) -> Real {
        self.skin
    }

    /// Whether one of the particles `first, first + 1, …` (their `positions`, `angles` and
    /// `radii`) may have moved by more than `skin/2` since the last rebuild; also true when the
    /// list was built for fewer particles. Written as `!(d ≤ skin/2)` so that a NaN counts as a
    /// move.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: NaN must fail the test
    pub fn moved_too_far_in(
        &self,
        first: usize,
        positions: &[Point],
        angles: &[Real],
        radii: &[Real],
    ) -> bool {
        let last = first + positions.len();
        if last > self.ref_positions.len() {
            return true;
        }
        let half_skin = 0.5 * self.skin;
        positions
            .iter()
            .zip(angles)
            .zip(radii)
            .zip(
                self.ref_positions[first..last]
                    .iter()
                    .zip(&self.ref_angles[first..last]),
            )
            .any(|(((p, a), r), (p0, a0))| !((p - p0).norm() + r * (a - a0).abs() <= half_skin))
    }

    fn rebuild(
        &mut self,
        polygons: PolygonsView<'_>,
        positions: &[Point],
        angles: &[Real],
        radii: &[Real],
    ) {
        let n = positions.len();
        assert!(
            n < (u32::MAX / 4) as usize,
            "too many particles for u32 indices"
        );
        self.rebuilds += 1;
        self.stale = true;
        self.pairs.clear();
        self.boxes.clear();
        self.ref_positions.clear();
        self.ref_angles.clear();

        // Loosened boxes, and the largest extents for the cell size.
        let half_skin = 0.5 * self.skin;
        let mut finite = true;
        let mut extent = Vector::zeros();
        for vs in polygons.iter() {
            let (mut mins, mut maxs) = (vs[0], vs[0]);
            for p in vs {
                // `min`/`max` skip NaN, so finiteness is tracked separately.
                finite &= p.x.is_finite() & p.y.is_finite();
                mins.x = mins.x.min(p.x);
                mins.y = mins.y.min(p.y);
                maxs.x = maxs.x.max(p.x);
                maxs.y = maxs.y.max(p.y);
            }
            let magnitude = mins
                .x
                .abs()
                .max(mins.y.abs())
                .max(maxs.x.abs())
                .max(maxs.y.abs());
            let b = Aabb { mins, maxs }.loosened(half_skin + ROUNDOFF_SLACK * magnitude);
            extent.x = extent.x.max(b.maxs.x - b.mins.x);
            extent.y = extent.y.max(b.maxs.y - b.mins.y);
            self.boxes.push(b);
        }
        finite &= extent.x.is_finite() && extent.y.is_finite();
        finite &= positions.iter().all(|p| p.x.is_finite() && p.y.is_finite());
        finite &= angles.iter().chain(radii).all(|a| a.is_finite());
        if !finite {
            // Left empty and stale: the caller's NaN check reports the blow-up.
            self.boxes.clear();
            return;
        }
        #[cfg(debug_assertions)]
        for (k, vs) in polygons.iter().enumerate() {
            let reach = vs
                .iter()
                .map(|v| (v.x - positions[k].x).hypot(v.y - positions[k].y))
                .fold(0.0, Real::max);
            let tol = 1e-9 * radii[k] + ROUNDOFF_SLACK * positions[k].coords.abs().max();
            debug_assert!(
                reach <= radii[k] + tol,
                "radius {} of particle {k} is below its reach {reach}",
                radii[k]
            );
        }

        if n > 0 {
            let (gx, gy) = self.grid_axes(extent);
            self.bin(&gx, &gy);
            self.find_pairs(&gx, &gy);
        }
        self.ref_positions.extend_from_slice(positions);
        self.ref_angles.extend_from_slice(angles);
        self.stale = false;
    }

    /// The grid over the min corners of `self.boxes` (non-empty, finite): cells at least as large
    /// as the largest box, at most 4n buckets, wrapping when the occupied cells are more.
    fn grid_axes(&self, extent: Vector) -> (GridAxis, GridAxis) {
        let (mut lo, mut hi) = (self.boxes[0].mins, self.boxes[0].mins);
        for b in &self.boxes {
            lo = lo.inf(&b.mins);
            hi = hi.sup(&b.mins);
        }
        let axis = |origin: Real, last_min: Real, ext: Real| {
            let cell = ext * (1.0 + CELL_GROWTH);
            let inv_cell = 1.0 / cell;
            let mut axis = GridAxis {
                origin,
                cell,
                inv_cell,
                last: 0,
                dim: 1,
            };
            axis.last = axis.coord(last_min);
            axis
        };
        let mut gx = axis(lo.x, hi.x, extent.x);
        let mut gy = axis(lo.y, hi.y, extent.y);

        // Decide in f64: the occupied cell counts may be beyond any integer type.
        let cap = 4 * self.boxes.len() as i64;
        let (cx, cy) = (gx.last as Real + 1.0, gy.last as Real + 1.0);
        let side = (cap as Real).sqrt().floor() as i64;
        (gx.dim, gy.dim) = if cx * cy <= cap as Real {
            (gx.last + 1, gy.last + 1)
        } else if gx.last < side {
            (gx.last + 1, cap / (gx.last + 1))
        } else if gy.last < side {
            (cap / (gy.last + 1), gy.last + 1)
        } else {
            (side, side)
        };
        (gx, gy)
    }

    /// Counting sort of the particles by bucket into `cell_start` / `cell_items`.
    fn bin(&mut self, gx: &GridAxis, gy: &GridAxis) {
        let n = self.boxes.len();
        let buckets = (gx.dim * gy.dim) as usize;
        self.bucket_of.clear();
        self.bucket_of.extend(self.boxes.iter().map(|b| {
            // Min corners are ≥ the origin, so their coordinates are ≥ 0.
            let rx = gx.wrap(gx.coord(b.mins.x));
            let ry = gy.wrap(gy.coord(b.mins.y));
            (rx + gx.dim * ry) as u32
        }));
        self.cell_start.clear();
        self.cell_start.resize(buckets + 1, 0);
        for &b in &self.bucket_of {
            self.cell_start[b as usize] += 1;
        }
        // Running ends, then filled backwards so each bucket ends up ascending and `cell_start[b]`
        // ends up at the bucket's start.
        let mut end = 0;
        for s in &mut self.cell_start[..buckets] {
            end += *s;
            *s = end;
        }
        self.cell_start[buckets] = n as u32;
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        for (i, &b) in self.bucket_of.iter().enumerate().rev() {
            let s = &mut self.cell_start[b as usize];
            *s -= 1;
            self.cell_items[*s as usize] = i as u32;
        }
    }

    /// Every pair of intersecting boxes, each found once from its smaller index: the scanned cell
    /// ranges map to distinct buckets and each particle is in one bucket.
    fn find_pairs(&mut self, gx: &GridAxis, gy: &GridAxis) {
        let Self {
            boxes,
            cell_start,
            cell_items,
            pairs,
            ..
        } = self;
        for (i, bi) in boxes.iter().enumerate() {
            let i = i as u32;
            let first = pairs.len();
            let (x0, x1) = gx.range(bi.mins.x, bi.maxs.x);
            let (y0, y1) = gy.range(bi.mins.y, bi.maxs.y);
            let mut ry = gy.wrap(y0);
            for _ in y0..=y1 {
                let row = gx.dim * ry;
                let mut rx = gx.wrap(x0);
                for _ in x0..=x1 {
                    let b = (row + rx) as usize;
                    let items = &cell_items[cell_start[b] as usize..cell_start[b + 1] as usize];
                    // Ascending: the partners j > i are at the back.
                    for &j in items.iter().rev() {
                        if j <= i {
                            break;
                        }
                        if bi.intersects(&boxes[j as usize]) {
                            pairs.push((i, j));
                        }
                    }
                    rx += 1;
                    if rx == gx.dim {
                        rx = 0;
                    }
                }
                ry += 1;
                if ry == gy.dim {
                    ry = 0;
                }
            }
            insertion_sort(&mut pairs[first..]);
        }
    }
}

/// Sorts the few partners of one particle (a handful; `sort_unstable` costs more in calls).
#[inline]
fn insertion_sort(pairs: &mut [(u32, u32)]) {
    for k in 1..pairs.len() {
        let p = pairs[k];
        let mut m = k;
        while m > 0 && pairs[m - 1] > p {
            pairs[m] = pairs[m - 1];
            m -= 1;
        }
        pairs[m] = p;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ConvexPolygon;
    use crate::math::Isometry;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeSet;
    use std::f64::consts::TAU;

    /// Particles in the flat layout `update` takes, kept in sync with their poses.
    struct Scene {
        polygons: Vec<ConvexPolygon>,
        positions: Vec<Point>,
        angles: Vec<Real>,
        radii: Vec<Real>,
        vertices: Vec<Point>,
        offsets: Vec<usize>,
    }

    impl Scene {
        fn new() -> Self {
            Scene {
                polygons: Vec::new(),
                positions: Vec::new(),
                angles: Vec::new(),
                radii: Vec::new(),
                vertices: Vec::new(),
                offsets: vec![0],
            }
        }

        fn push(&mut self, world: &[Point]) {
            let (poly, centroid) = ConvexPolygon::from_world_vertices(world).unwrap();
            self.radii.push(poly.radius());
            self.polygons.push(poly);
            self.positions.push(centroid);
            self.angles.push(0.0);
        }

        /// Recomputes the world vertices from the poses.
        fn refresh(&mut self) {
            self.vertices.clear();
            self.offsets.clear();
            self.offsets.push(0);
            for ((poly, p), a) in self.polygons.iter().zip(&self.positions).zip(&self.angles) {
                self.vertices
                    .extend(poly.world_vertices(&Isometry::new(p.coords, *a)));
                self.offsets.push(self.vertices.len());
            }
        }

        fn update(&mut self, list: &mut NeighbourList) -> bool {
            self.refresh();
            list.update(
                polygons(&self.vertices, &self.offsets),
                &self.positions,
                &self.angles,
                &self.radii,
            )
        }

        fn exact_boxes(&self) -> Vec<Aabb> {
            polygons(&self.vertices, &self.offsets)
                .iter()
                .map(Aabb::from_points)
                .collect()
        }
    }

    fn polygons<'a>(vertices: &'a [Point], offsets: &'a [usize]) -> PolygonsView<'a> {
        PolygonsView::new(vertices, offsets).expect("polygons of 3 or more vertices")
    }

    /// A random convex polygon: 3–9 points in counter-clockwise order on a rotated ellipse.
    fn random_polygon(rng: &mut ChaCha8Rng, center: Point, size: Real) -> Vec<Point> {
        let m = rng.random_range(3..=9);
        let (a, b) = (size, size * rng.random_range(0.3..1.0));
        let tilt: Real = rng.random_range(0.0..TAU);
        let rot = Isometry::new(center.coords, tilt);
        (0..m)
            .map(|k| {
                let t = (k as Real + rng.random_range(-0.3..0.3)) * TAU / m as Real;
                rot * Point::new(a * t.cos(), b * t.sin())
            })
            .collect()
    }

    fn random_scene(rng: &mut ChaCha8Rng, n: usize, side: Real, sizes: (Real, Real)) -> Scene {
        let mut scene = Scene::new();
        for _ in 0..n {
            let c = Point::new(rng.random_range(0.0..side), rng.random_range(0.0..side));
            let size = rng.random_range(sizes.0..sizes.1);
            scene.push(&random_polygon(rng, c, size));
        }
        scene
    }

    fn brute_force(boxes: &[Aabb]) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if boxes[i].intersects(&boxes[j]) {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    /// The displacement test asked block by block says what it says of all particles at once,
    /// and only a block holding a particle that moved says so.
    #[test]
    fn displacement_test_in_blocks_agrees_with_the_whole() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut scene = random_scene(&mut rng, 40, 10.0, (0.3, 0.6));
        let mut list = NeighbourList::new(0.2);
        assert!(scene.update(&mut list), "the first update builds");
        let blocks = |list: &NeighbourList, scene: &Scene, size: usize| -> Vec<bool> {
            (0..scene.positions.len())
                .step_by(size)
                .map(|first| {
                    let last = (first + size).min(scene.positions.len());
                    list.moved_too_far_in(
                        first,
                        &scene.positions[first..last],
                        &scene.angles[first..last],
                        &scene.radii[first..last],
                    )
                })
                .collect()
        };
        assert!(blocks(&list, &scene, 7).iter().all(|&moved| !moved));
        // Particle 23 moves by more than skin/2, the others by less.
        for (k, x) in scene.positions.iter_mut().enumerate() {
            x.x += if k == 23 { 0.11 } else { 0.09 };
        }
        for size in [1, 7, 40, 64] {
            let moved = blocks(&list, &scene, size);
            assert_eq!(moved.iter().filter(|&&m| m).count(), 1, "blocks of {size}");
            assert!(moved[23 / size], "blocks of {size}");
        }
        let whole = list.moved_too_far_in(0, &scene.positions, &scene.angles, &scene.radii);
        assert!(whole);
        // A list built for fewer particles: any block past its end has moved.
        let (p, a, r) = (&scene.positions[..3], &scene.angles[..3], &scene.radii[..3]);
        assert!(list.moved_too_far_in(39, p, a, r));
        assert!(scene.update(&mut list), "the move rebuilds the list");
        assert!(!list.moved_too_far_in(0, &scene.positions, &scene.angles, &scene.radii));
    }

    /// The guarantee: every pair of currently intersecting exact boxes is a candidate.
    fn assert_covers(list: &NeighbourList, scene: &Scene) {
        let have: BTreeSet<_> = list.pairs().iter().copied().collect();
        for pair in brute_force(&scene.exact_boxes()) {
            assert!(have.contains(&pair), "missing pair {pair:?}");
        }
    }

    /// The grid finds exactly the intersecting loosened boxes, sorted and without duplicates.
    fn assert_exact(list: &NeighbourList) {
        assert_eq!(list.pairs(), brute_force(&list.boxes).as_slice());
        assert_sorted_unique(list);
    }

    fn assert_sorted_unique(list: &NeighbourList) {
        assert!(list.pairs().iter().all(|&(i, j)| i < j));
        assert!(list.pairs().windows(2).all(|w| w[0] < w[1]));
    }

    /// Moves every particle to a random pose within `budget` (|Δx| + r|Δθ|) of its `reference`.
    fn jiggle(
        rng: &mut ChaCha8Rng,
        scene: &mut Scene,
        reference: &(Vec<Point>, Vec<Real>),
        budget: Real,
    ) {
        for k in 0..scene.positions.len() {
            let total = budget * rng.random_range(0.0..1.0);
            let share = rng.random_range(0.0..1.0);
            let dir = rng.random_range(0.0..TAU);
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            scene.positions[k] =
                reference.0[k] + Vector::new(dir.cos(), dir.sin()) * (total * share);
            scene.angles[k] = reference.1[k] + sign * total * (1.0 - share) / scene.radii[k];
        }
    }

    #[test]
    fn matches_brute_force_on_random_scenes() {
        let skin = 0.2;
        for seed in 0..8 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            // Mixed sizes, dense enough for many overlaps.
            let mut scene = random_scene(&mut rng, 300, 12.0, (0.1, 1.2));
            let mut list = NeighbourList::new(skin);
            assert!(scene.update(&mut list));
            assert_exact(&list);
            assert_covers(&list, &scene);
            assert!(!list.pairs().is_empty());

            // Small moves below skin/2: no rebuild, still covered.
            let reference = (scene.positions.clone(), scene.angles.clone());
            for _ in 0..10 {
                jiggle(&mut rng, &mut scene, &reference, 0.499 * skin);
                assert!(!scene.update(&mut list));
                assert_covers(&list, &scene);
            }
            assert_eq!(list.rebuilds(), 1);

            // Big moves: rebuild, exact again.
            jiggle(&mut rng, &mut scene, &reference, 5.0 * skin);
            assert!(scene.update(&mut list));
            assert_eq!(list.rebuilds(), 2);
            assert_exact(&list);
            assert_covers(&list, &scene);
        }
    }

    #[test]
    fn random_walk_stays_covered() {
        let skin = 0.1;
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let mut scene = random_scene(&mut rng, 200, 10.0, (0.3, 0.8));
        let mut list = NeighbourList::new(skin);
        let steps = 300;
        for _ in 0..steps {
            for k in 0..scene.positions.len() {
                let d = Vector::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                scene.positions[k] += d * 0.005;
                scene.angles[k] += rng.random_range(-0.01..0.01);
            }
            if scene.update(&mut list) {
                assert_exact(&list);
            }
            assert_covers(&list, &scene);
        }
        assert!(list.rebuilds() > 1 && list.rebuilds() < steps / 2);
    }

    #[test]
    fn rebuilds_only_past_half_the_skin() {
        let skin = 0.1;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut scene = random_scene(&mut rng, 50, 5.0, (0.3, 0.8));
        let mut list = NeighbourList::new(skin);
        assert_eq!(list.skin(), skin);
        assert!(scene.update(&mut list));
        assert!(!scene.update(&mut list));
        assert!(!scene.update(&mut list));
        assert_eq!(list.rebuilds(), 1);

        let x0 = scene.positions[3];
        scene.positions[3] = x0 + Vector::new(0.5 * skin * (1.0 - 1e-9), 0.0);
        assert!(!scene.update(&mut list));
        scene.positions[3] = x0 + Vector::new(0.5 * skin * (1.0 + 1e-9), 0.0);
        assert!(scene.update(&mut list));
        assert_eq!(list.rebuilds(), 2);
        assert!(!scene.update(&mut list));

        // Rotation alone, through r·|Δθ|.
        let a0 = scene.angles[5];
        let r = scene.radii[5];
        scene.angles[5] = a0 - 0.5 * skin / r * (1.0 - 1e-9);
        assert!(!scene.update(&mut list));
        scene.angles[5] = a0 - 0.5 * skin / r * (1.0 + 1e-9);
        assert!(scene.update(&mut list));

        list.invalidate();
        assert!(scene.update(&mut list));
        assert_eq!(list.rebuilds(), 4);

        // A changed particle count rebuilds.
        scene.push(&random_polygon(&mut rng, Point::new(1.0, 1.0), 0.5));
        assert!(scene.update(&mut list));
        assert_exact(&list);
    }

    #[test]
    fn pairs_at_the_edge_of_the_skin() {
        // Unit-square pairs whose gap is just below the skin (in x, then in y), each square then
        // moved by the full skin/2 straight at the other: no rebuild, and the pair, now touching
        // or overlapping, must be present. Positions far from the origin exercise round-off.
        let skin = 0.1;
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let mut scene = Scene::new();
        let mut gaps = Vec::new();
        for k in 0..200 {
            let o = Point::new(rng.random_range(0.0..1.0), rng.random_range(0.0..1.0))
                + Vector::new(3.0 * k as Real, 1.0e3);
            let along = if k % 2 == 0 { Vector::x() } else { Vector::y() };
            let gap = if k % 4 < 2 {
                skin
            } else {
                skin * rng.random_range(0.9..1.0)
            };
            let unit = |o: Point| {
                [
                    o,
                    o + Vector::new(1.0, 0.0),
                    o + Vector::new(1.0, 1.0),
                    o + Vector::new(0.0, 1.0),
                ]
            };
            scene.push(&unit(o));
            scene.push(&unit(o + along * (1.0 + gap)));
            gaps.push(along);
        }
        let mut list = NeighbourList::new(skin);
        scene.update(&mut list);
        // The largest move the test |Δx| ≤ skin/2 accepts once rounded.
        let shift = |p: &mut Point, d: Vector| {
            let toward = |a: Real, b: Real| if a > b { a.next_down() } else { a.next_up() };
            let mut q = *p + d;
            while (q - *p).norm() > 0.5 * skin {
                // Only the moving coordinate differs from `p`.
                q = Point::new(
                    if q.x == p.x { q.x } else { toward(q.x, p.x) },
                    if q.y == p.y { q.y } else { toward(q.y, p.y) },
                );
            }
            *p = q;
        };
        for (k, along) in gaps.iter().enumerate() {
            shift(&mut scene.positions[2 * k], along * (0.5 * skin));
            shift(&mut scene.positions[2 * k + 1], -along * (0.5 * skin));
        }
        assert!(!scene.update(&mut list));
        assert_covers(&list, &scene);
        for k in 0..gaps.len() as u32 {
            assert!(list.pairs().contains(&(2 * k, 2 * k + 1)), "pair {k}");
        }
    }

    #[test]
    fn pairs_are_sorted_and_unique() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Very dense: each polygon meets dozens of others, over several cells.
        let mut scene = random_scene(&mut rng, 400, 4.0, (0.1, 1.0));
        let mut list = NeighbourList::new(0.3);
        scene.update(&mut list);
        assert!(list.pairs().len() > 10 * 400);
        assert_exact(&list);
        // Same input, same output.
        let first = list.pairs().to_vec();
        list.invalidate();
        scene.update(&mut list);
        assert_eq!(list.pairs(), first.as_slice());
    }

    /// Unit squares [i, i+1] × [j, j+1] given by exact vertices: every neighbour touches.
    fn square_lattice(side: usize, offset: Vector) -> (Vec<Point>, Vec<usize>, Vec<Point>) {
        let mut vertices = Vec::new();
        let mut offsets = vec![0];
        let mut positions = Vec::new();
        for j in 0..side {
            for i in 0..side {
                let o = Point::new(i as Real, j as Real) + offset;
                vertices.extend([
                    o,
                    o + Vector::new(1.0, 0.0),
                    o + Vector::new(1.0, 1.0),
                    o + Vector::new(0.0, 1.0),
                ]);
                offsets.push(vertices.len());
                positions.push(o + Vector::new(0.5, 0.5));
            }
        }
        (vertices, offsets, positions)
    }

    #[test]
    fn touching_unit_squares_are_all_found() {
        let side = 20;
        for offset in [
            Vector::zeros(),
            Vector::new(1.0e6, -3.0e6),
            Vector::new(-0.3, 0.7),
        ] {
            let (vertices, offsets, positions) = square_lattice(side, offset);
            let n = positions.len();
            let angles = vec![0.0; n];
            let radii = vec![0.5 * 2f64.sqrt(); n];
            let mut list = NeighbourList::new(0.01);
            list.update(polygons(&vertices, &offsets), &positions, &angles, &radii);
            // The 8-neighbourhood (corner contacts included), and nothing else for a small skin.
            let mut expected = Vec::new();
            for k in 0..n {
                let (i, j) = ((k % side) as i64, (k / side) as i64);
                for (di, dj) in [(1, 0), (-1, 1), (0, 1), (1, 1)] {
                    let (a, b) = (i + di, j + dj);
                    if (0..side as i64).contains(&a) && (0..side as i64).contains(&b) {
                        let l = (a + b * side as i64) as u32;
                        expected.push(((k as u32).min(l), (k as u32).max(l)));
                    }
                }
            }
            expected.sort_unstable();
            assert_eq!(
                expected.len(),
                2 * side * (side - 1) + 2 * (side - 1) * (side - 1)
            );
            assert_eq!(list.pairs(), expected.as_slice());
            let exact: Vec<Aabb> = polygons(&vertices, &offsets)
                .iter()
                .map(Aabb::from_points)
                .collect();
            assert_eq!(brute_force(&exact), expected);
        }
    }

    #[test]
    fn huge_spread_keeps_the_grid_small() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut scene = random_scene(&mut rng, 100, 6.0, (0.2, 0.7));
        // Outliers far away, two of them overlapping each other.
        for c in [
            Point::new(1.0e12, 5.0),
            Point::new(1.0e12 + 0.1, 5.2),
            Point::new(-4.0e9, 3.0e11),
        ] {
            scene.push(&random_polygon(&mut rng, c, 0.5));
        }
        let n = scene.positions.len();
        let mut list = NeighbourList::new(0.1);
        scene.update(&mut list);
        assert!(list.cell_start.len() <= 4 * n + 1);
        assert_exact(&list);
        assert_covers(&list, &scene);
        assert!(list.pairs().contains(&(n as u32 - 3, n as u32 - 2)));
    }

    #[test]
    fn wrapped_grid_on_a_diagonal_chain() {
        // A chain along the diagonal occupies n × n cells; the grid wraps into ≤ 4n buckets.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut scene = Scene::new();
        for k in 0..500 {
            let c = Point::new(0.8 * k as Real, 0.8 * k as Real);
            let size = rng.random_range(0.4..0.7);
            scene.push(&random_polygon(&mut rng, c, size));
        }
        let mut list = NeighbourList::new(0.05);
        scene.update(&mut list);
        assert!(list.cell_start.len() <= 4 * 500 + 1);
        assert_exact(&list);
        assert_covers(&list, &scene);
    }

    #[test]
    fn extreme_but_finite_coordinates() {
        // Raw triangles near ±f64::MAX (no polygon can be built there): the spread overflows to
        // infinity in the cell coordinates, which saturate.
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut scene = random_scene(&mut rng, 20, 3.0, (0.2, 0.7));
        scene.refresh();
        let (mut vertices, mut offsets) = (scene.vertices.clone(), scene.offsets.clone());
        let (mut positions, mut angles, mut radii) = (
            scene.positions.clone(),
            scene.angles.clone(),
            scene.radii.clone(),
        );
        let s = 1.0e295;
        for o in [
            Point::new(0.9e308, -0.9e308),
            Point::new(0.9e308 + 0.5 * s, -0.9e308),
            Point::new(-0.9e308, 0.9e308),
        ] {
            vertices.extend([o, o + Vector::new(s, 0.0), o + Vector::new(0.0, s)]);
            offsets.push(vertices.len());
            positions.push(o);
            angles.push(0.0);
            radii.push(2.0 * s);
        }
        let mut list = NeighbourList::new(0.1);
        let polys = polygons(&vertices, &offsets);
        assert!(list.update(polys, &positions, &angles, &radii));
        assert_exact(&list);
        assert!(list.pairs().contains(&(20, 21)));
        assert!(!list.update(polys, &positions, &angles, &radii));
    }

    #[test]
    fn non_finite_input_does_not_panic() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut scene = random_scene(&mut rng, 60, 5.0, (0.3, 0.8));
        let mut list = NeighbourList::new(0.1);

        // NaN position at the first build: empty, stale.
        scene.positions[4].x = Real::NAN;
        assert!(scene.update(&mut list));
        assert!(list.pairs().is_empty());
        assert!(scene.update(&mut list));

        // Recovered input rebuilds properly.
        scene.positions[4].x = 1.0;
        assert!(scene.update(&mut list));
        assert_exact(&list);
        assert!(!list.pairs().is_empty());

        // NaN appearing after a valid build is seen by the move test.
        scene.positions[9].y = Real::NAN;
        assert!(scene.update(&mut list));
        assert!(list.pairs().is_empty());
        scene.positions[9].y = 2.0;
        assert!(scene.update(&mut list));

        // Infinite angle, NaN radius.
        scene.angles[2] = Real::INFINITY;
        assert!(scene.update(&mut list));
        assert!(list.pairs().is_empty());
        scene.angles[2] = 0.0;
        scene.radii[2] = Real::NAN;
        assert!(scene.update(&mut list));
        assert!(list.pairs().is_empty());
        scene.radii[2] = scene.polygons[2].radius();

        // A NaN vertex with finite poses (e.g. a corrupted vertex buffer) at a rebuild.
        scene.refresh();
        let mut vertices = scene.vertices.clone();
        vertices[7].x = Real::NAN;
        list.invalidate();
        let rebuilt = list.update(
            polygons(&vertices, &scene.offsets),
            &scene.positions,
            &scene.angles,
            &scene.radii,
        );
        assert!(rebuilt && list.pairs().is_empty());
        assert!(scene.update(&mut list));
        assert_exact(&list);
    }

    #[test]
    fn empty_and_single() {
        let mut list = NeighbourList::new(0.1);
        let none = polygons(&[], &[0]);
        assert!(list.update(none, &[], &[], &[]));
        assert!(list.pairs().is_empty());
        assert!(!list.update(none, &[], &[], &[]));
        let sq = [
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 1.0),
        ];
        let one = polygons(&sq, &[0, 4]);
        assert!(list.update(one, &[Point::new(0.5, 0.5)], &[0.0], &[0.75]));
        assert!(list.pairs().is_empty());
    }
}
