//! The Voronoi-lattice sample of Sec. II: one random point in each cell of an `nx × ny` square
//! lattice of unit cells, and for each point the part of the sample rectangle [0, nx] × [0, ny]
//! nearer to it than to any other point.
//!
//! The points come from a portable seeded stream (`ChaCha8Rng::seed_from_u64(seed)`), drawn in
//! row-major lattice order (row `j` outer, column `i` inner), x before y, each coordinate
//! `cell corner + u` with `u` uniform in [0, 1). The same `(nx, ny, seed)` gives bit-identical
//! polygons on every platform and at every thread count. How the cells are built, and why the
//! result is exact, is documented in `src/sample/voronoi.rs`.

mod summary;
pub mod svg;
mod voronoi;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::geometry::{ConvexPolygon, GeometryError};
use crate::math::{Isometry, Point, Real};

pub use summary::SampleSummary;
use voronoi::{CellFailure, EdgeOwner, Lattice, Scratch, build_cell};

/// Largest number of cells (`nx · ny`) a sample may have.
///
/// A cell costs about [`BYTES_PER_CELL`] at the peak of generation (polygon, centroid, generator,
/// neighbour lists and the construction's temporaries), so this cap keeps a sample near 1.4 GB.
/// The paper's samples have 10 × 10 cells; 2000 × 2000 is far beyond what the engine can relax.
pub const MAX_CELLS: u64 = 4_000_000;

/// Peak memory per cell while a sample is generated and summarised, measured as the peak resident
/// size of `polypack sample`: 355 MB for 1000 × 1000 cells, 1.41 GB for 2000 × 2000.
pub const BYTES_PER_CELL: u64 = 360;

/// Two cells are neighbours when they share an edge at least this long.
pub const SHARED_EDGE_MIN_LENGTH: Real = 1e-9;

/// What defines a sample: the lattice size and the seed of its random points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct SampleSpec {
    /// Lattice cells along x: the sample width W0 = nx.
    pub nx: u32,
    /// Lattice cells along y: the sample height H0 = ny (granularity 1/ny).
    pub ny: u32,
    /// Seed of the ChaCha8 stream that places one point per cell.
    pub seed: u64,
}

impl Default for SampleSpec {
    /// The paper's 10 × 10 sample (granularity 0.1, Table I), seed 1.
    fn default() -> Self {
        SampleSpec {
            nx: 10,
            ny: 10,
            seed: 1,
        }
    }
}

/// What can be wrong with a sample specification (or, never expected, with a generated cell).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleError {
    #[error(
        "{field} must be at least 1 (got 0); allowed: nx ≥ 1, ny ≥ 1 and nx · ny ≤ {}",
        MAX_CELLS
    )]
    NoCells { field: &'static str },
    #[error(
        "nx · ny = {nx} · {ny} = {cells} cells exceeds the limit of {limit} cells \
         (the sample would need about {estimate}; the limit keeps it near {limit_estimate}); \
         allowed: nx ≥ 1, ny ≥ 1 and nx · ny ≤ {limit}",
        estimate = human_bytes(cells * BYTES_PER_CELL),
        limit_estimate = human_bytes(limit * BYTES_PER_CELL)
    )]
    TooManyCells {
        nx: u32,
        ny: u32,
        cells: u64,
        limit: u64,
    },
    #[error("internal error: the Voronoi cell of lattice cell {index} collapsed during clipping")]
    CellCollapsed { index: usize },
    #[error(
        "internal error: the Voronoi cell of lattice cell {index} reaches farther than √2 from its point"
    )]
    CellTooLarge { index: usize },
    #[error(
        "internal error: the Voronoi cell of lattice cell {index} is not a valid polygon: {source}"
    )]
    CellInvalid {
        index: usize,
        #[source]
        source: GeometryError,
    },
}

fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "kB", "MB", "GB", "TB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1000.0 && unit + 1 < UNITS.len() {
        value /= 1000.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

impl SampleSpec {
    /// Checks the ranges: `nx ≥ 1`, `ny ≥ 1`, `nx · ny ≤ MAX_CELLS`.
    pub fn validate(&self) -> Result<(), SampleError> {
        if self.nx == 0 {
            return Err(SampleError::NoCells { field: "nx" });
        }
        if self.ny == 0 {
            return Err(SampleError::NoCells { field: "ny" });
        }
        let cells = self.nx as u64 * self.ny as u64;
        if cells > MAX_CELLS {
            return Err(SampleError::TooManyCells {
                nx: self.nx,
                ny: self.ny,
                cells,
                limit: MAX_CELLS,
            });
        }
        Ok(())
    }

    /// Number of cells, `nx · ny`.
    pub fn cells(&self) -> u64 {
        self.nx as u64 * self.ny as u64
    }
}

/// A generated sample: the polygons tile the rectangle [0, nx] × [0, ny] exactly (void ratio
/// e0 = 0, Sec. III). Everything is indexed by the lattice cell, `k = j · nx + i`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub spec: SampleSpec,
    /// Polygons in their body frames (origin at the centroid).
    pub polygons: Vec<ConvexPolygon>,
    /// World position of each polygon's centroid; every initial angle is 0.
    pub positions: Vec<Point>,
    /// The random point of each lattice cell, whose Voronoi cell the polygon is.
    pub generators: Vec<Point>,
    /// Voronoi adjacency in compressed rows: the neighbours of cell k are
    /// `neighbour_cells[neighbour_start[k]..neighbour_start[k + 1]]`, ascending.
    neighbour_start: Vec<u32>,
    neighbour_cells: Vec<u32>,
    /// Whether the cell has an edge on the rectangle boundary.
    on_boundary: Vec<bool>,
}

/// One cell as built, before it is split into the sample's arrays.
struct BuiltCell {
    polygon: ConvexPolygon,
    position: Point,
    neighbours: Vec<u32>,
    on_boundary: bool,
}

impl Sample {
    /// Generates the sample of `spec` (Sec. II). Cells are built in parallel; the result does not
    /// depend on the thread count.
    pub fn generate(spec: &SampleSpec) -> Result<Sample, SampleError> {
        spec.validate()?;
        Self::from_generators(spec, draw_generators(spec))
    }

    /// The sample whose cell k has generator `generators[k]`, which must lie in lattice cell k
    /// (closed): the exactness argument of `voronoi` relies on it.
    fn from_generators(spec: &SampleSpec, generators: Vec<Point>) -> Result<Sample, SampleError> {
        let lattice = Lattice {
            nx: spec.nx,
            ny: spec.ny,
            generators: &generators,
        };
        let built: Vec<BuiltCell> = (0..generators.len())
            .into_par_iter()
            .map_init(Scratch::default, |scratch, k| {
                build_sample_cell(&lattice, k, scratch)
            })
            .collect::<Result<_, _>>()?;

        let n = built.len();
        let mut polygons = Vec::with_capacity(n);
        let mut positions = Vec::with_capacity(n);
        let mut on_boundary = Vec::with_capacity(n);
        let mut lists = Vec::with_capacity(n);
        for cell in built {
            polygons.push(cell.polygon);
            positions.push(cell.position);
            on_boundary.push(cell.on_boundary);
            lists.push(cell.neighbours);
        }
        let (neighbour_start, neighbour_cells) = symmetric_adjacency(lists);
        Ok(Sample {
            spec: *spec,
            polygons,
            positions,
            generators,
            neighbour_start,
            neighbour_cells,
            on_boundary,
        })
    }

    /// Number of polygons, `nx · ny`.
    pub fn len(&self) -> usize {
        self.polygons.len()
    }

    /// Always false: a valid sample has at least one polygon.
    pub fn is_empty(&self) -> bool {
        self.polygons.is_empty()
    }

    /// Sample width W0 = nx.
    pub fn width(&self) -> Real {
        self.spec.nx as Real
    }

    /// Sample height H0 = ny.
    pub fn height(&self) -> Real {
        self.spec.ny as Real
    }

    /// The pose `world_from_body` of polygon `k` in the generated state (angle 0).
    pub fn world_from_body(&self, k: usize) -> Isometry {
        Isometry::translation(self.positions[k].x, self.positions[k].y)
    }

    /// World vertices of polygon `k`, counter-clockwise. Panics if `k ≥ len()`.
    pub fn world_vertices(&self, k: usize) -> Vec<Point> {
        self.polygons[k].world_vertices(&self.world_from_body(k))
    }

    /// The cells sharing an edge longer than [`SHARED_EDGE_MIN_LENGTH`] with cell `k`, ascending.
    /// The relation is symmetric. Panics if `k ≥ len()`.
    pub fn neighbours(&self, k: usize) -> &[u32] {
        let lo = self.neighbour_start[k] as usize;
        let hi = self.neighbour_start[k + 1] as usize;
        &self.neighbour_cells[lo..hi]
    }

    /// Whether cell `k` has an edge on the boundary of the rectangle. Panics if `k ≥ len()`.
    pub fn touches_boundary(&self, k: usize) -> bool {
        self.on_boundary[k]
    }

    /// Counts and averages of the sample (areas, vertices, coordination).
    pub fn summary(&self) -> SampleSummary {
        SampleSummary::of(self)
    }
}

/// One point per lattice cell, row-major (j outer, i inner), x then y.
fn draw_generators(spec: &SampleSpec) -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut points = Vec::with_capacity(spec.cells() as usize);
    for j in 0..spec.ny {
        for i in 0..spec.nx {
            let x = i as Real + rng.random::<f64>();
            let y = j as Real + rng.random::<f64>();
            points.push(Point::new(x, y));
        }
    }
    points
}

fn build_sample_cell(
    lattice: &Lattice<'_>,
    k: usize,
    scratch: &mut Scratch,
) -> Result<BuiltCell, SampleError> {
    let cell = build_cell(lattice, k, scratch).map_err(|failure| match failure {
        CellFailure::Collapsed => SampleError::CellCollapsed { index: k },
        CellFailure::ArtificialEdge => SampleError::CellTooLarge { index: k },
    })?;
    let mut neighbours: Vec<u32> = (0..cell.len())
        .filter_map(|e| match cell.owners[e] {
            EdgeOwner::Cell(m) if cell.edge_length(e) > SHARED_EDGE_MIN_LENGTH => Some(m),
            _ => None,
        })
        .collect();
    neighbours.sort_unstable();
    neighbours.dedup();
    let on_boundary = cell.owners.contains(&EdgeOwner::Boundary);
    // The cell is in its generator's frame: the centroid found there is relative to the generator.
    let (polygon, centroid) = ConvexPolygon::from_world_vertices(&cell.points)
        .map_err(|source| SampleError::CellInvalid { index: k, source })?;
    let g = lattice.generators[k];
    Ok(BuiltCell {
        polygon,
        position: g + centroid.coords,
        neighbours,
        on_boundary,
    })
}

/// Compressed rows of the adjacency, made symmetric: a shared edge whose length is measured
/// just above the threshold from one side and just below it from the other counts for both.
fn symmetric_adjacency(mut lists: Vec<Vec<u32>>) -> (Vec<u32>, Vec<u32>) {
    let mut missing = Vec::new();
    for (k, list) in lists.iter().enumerate() {
        for &m in list {
            if lists[m as usize].binary_search(&(k as u32)).is_err() {
                missing.push((m as usize, k as u32));
            }
        }
    }
    for (m, k) in missing {
        let list = &mut lists[m];
        if let Err(pos) = list.binary_search(&k) {
            list.insert(pos, k);
        }
    }
    let total: usize = lists.iter().map(Vec::len).sum();
    let mut start = Vec::with_capacity(lists.len() + 1);
    let mut cells = Vec::with_capacity(total);
    start.push(0);
    for list in lists {
        cells.extend_from_slice(&list);
        start.push(cells.len() as u32);
    }
    (start, cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(nx: u32, ny: u32) -> SampleSpec {
        SampleSpec { nx, ny, seed: 1 }
    }

    #[test]
    fn zero_sizes_name_the_field() {
        let err = spec(0, 5).validate().unwrap_err();
        assert_eq!(err, SampleError::NoCells { field: "nx" });
        let msg = err.to_string();
        assert!(msg.starts_with("nx must be at least 1"), "{msg}");
        assert!(msg.contains("nx · ny ≤ 4000000"), "{msg}");
        let msg = spec(5, 0).validate().unwrap_err().to_string();
        assert!(msg.starts_with("ny must be at least 1"), "{msg}");
        assert!(Sample::generate(&spec(0, 0)).is_err());
    }

    #[test]
    fn too_many_cells_names_the_limit_and_the_memory() {
        let err = spec(100_000, 100_000).validate().unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("10000000000 cells"), "{msg}");
        assert!(msg.contains("limit of 4000000 cells"), "{msg}");
        assert!(msg.contains("3.6 TB"), "{msg}");
        assert!(msg.contains("nx") && msg.contains("ny"), "{msg}");
        assert!(spec(u32::MAX, u32::MAX).validate().is_err());
        assert!(spec(4_000_001, 1).validate().is_err());
    }

    #[test]
    fn limits_are_inclusive() {
        assert!(spec(1, 1).validate().is_ok());
        assert!(spec(2000, 2000).validate().is_ok());
        assert!(spec(1, 4_000_000).validate().is_ok());
        assert!(spec(4_000_000, 1).validate().is_ok());
    }

    #[test]
    fn human_bytes_scales() {
        assert_eq!(human_bytes(999), "999 B");
        assert_eq!(human_bytes(1_200_000_000), "1.2 GB");
    }

    #[test]
    fn generators_lie_in_their_cells_in_row_major_order() {
        let s = Sample::generate(&SampleSpec {
            nx: 4,
            ny: 3,
            seed: 9,
        })
        .unwrap();
        for (k, g) in s.generators.iter().enumerate() {
            let (i, j) = ((k % 4) as Real, (k / 4) as Real);
            assert!(g.x >= i && g.x <= i + 1.0 && g.y >= j && g.y <= j + 1.0);
        }
    }

    /// Points at the cell centres: every Voronoi vertex is shared by four cells, the most
    /// degenerate lattice there is. The cells must be the unit squares, with 4 neighbours inside.
    #[test]
    fn centred_points_give_unit_squares() {
        let spec = spec(6, 5);
        let generators = (0..30)
            .map(|k| Point::new((k % 6) as Real + 0.5, (k / 6) as Real + 0.5))
            .collect();
        let s = Sample::from_generators(&spec, generators).unwrap();
        for k in 0..s.len() {
            assert_eq!(s.polygons[k].len(), 4);
            assert!((s.polygons[k].area() - 1.0).abs() < 1e-15);
            assert!((s.positions[k] - s.generators[k]).norm() < 1e-15);
            let (i, j) = (k % 6, k / 6);
            let expected = [i > 0, i < 5, j > 0, j < 4].iter().filter(|b| **b).count();
            assert_eq!(s.neighbours(k).len(), expected, "cell {k}");
        }
        let summary = s.summary();
        assert_eq!(summary.interior_count, 12);
        assert_eq!(summary.mean_coordination_interior, Some(4.0));
    }

    /// Points on the lattice corners (u = 0): generators on the rectangle's edge and corner.
    #[test]
    fn points_on_the_boundary_are_fine() {
        let spec = spec(4, 3);
        let generators = (0..12)
            .map(|k| Point::new((k % 4) as Real, (k / 4) as Real))
            .collect();
        let s = Sample::from_generators(&spec, generators).unwrap();
        assert!((s.summary().total_area - 12.0).abs() < 1e-13);
        assert!((s.polygons[0].area() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn adjacency_is_symmetric_and_made_so() {
        let (start, cells) = symmetric_adjacency(vec![vec![1, 2], vec![0], vec![]]);
        assert_eq!(start, vec![0, 2, 3, 4]);
        assert_eq!(cells, vec![1, 2, 0, 0]);
        let s = Sample::generate(&spec(8, 6)).unwrap();
        for k in 0..s.len() {
            for &m in s.neighbours(k) {
                assert!(s.neighbours(m as usize).contains(&(k as u32)));
            }
        }
    }
}
