//! Counts and averages that describe a generated sample.

use std::fmt::Write as _;

use crate::math::Real;

use super::Sample;

/// What a sample is made of. Coordination numbers count Voronoi neighbours: cells sharing an edge
/// longer than [`SHARED_EDGE_MIN_LENGTH`](super::SHARED_EDGE_MIN_LENGTH); the rectangle boundary
/// is not a neighbour.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SampleSummary {
    pub nx: u32,
    pub ny: u32,
    pub seed: u64,
    /// Number of polygons, nx · ny.
    pub count: usize,
    /// Sum of the polygon areas; nx · ny up to round-off (the polygons tile the rectangle).
    pub total_area: Real,
    pub mean_area: Real,
    pub min_area: Real,
    pub max_area: Real,
    pub min_vertices: usize,
    pub max_vertices: usize,
    pub mean_vertices: Real,
    /// Mean number of neighbours over all cells.
    pub mean_coordination: Real,
    /// Number of cells with no edge on the rectangle boundary.
    pub interior_count: usize,
    /// Mean number of neighbours over the cells with no edge on the rectangle boundary; `None`
    /// when there are none (samples less than three cells wide or high may have none).
    pub mean_coordination_interior: Option<Real>,
    /// Aspect ratio W0/H0 = nx/ny.
    pub shape_ratio: Real,
    /// Granularity ℓ0/H0 = 1/ny.
    pub granularity: Real,
}

/// Compensated (Neumaier) sum, so the total area of a million cells is exact to round-off.
fn accurate_sum(values: impl Iterator<Item = Real>) -> Real {
    let mut sum = 0.0;
    let mut compensation = 0.0;
    for v in values {
        let t = sum + v;
        if Real::abs(sum) >= v.abs() {
            compensation += (sum - t) + v;
        } else {
            compensation += (v - t) + sum;
        }
        sum = t;
    }
    sum + compensation
}

impl SampleSummary {
    pub(super) fn of(sample: &Sample) -> SampleSummary {
        let n = sample.len();
        let areas = || sample.polygons.iter().map(|p| p.area());
        let total_area = accurate_sum(areas());
        let vertex_counts = || sample.polygons.iter().map(|p| p.len());
        let coordination = |k: usize| sample.neighbours(k).len();
        let (mut interior_count, mut interior_neighbours, mut all_neighbours) = (0, 0, 0);
        for k in 0..n {
            all_neighbours += coordination(k);
            if !sample.touches_boundary(k) {
                interior_count += 1;
                interior_neighbours += coordination(k);
            }
        }
        SampleSummary {
            nx: sample.spec.nx,
            ny: sample.spec.ny,
            seed: sample.spec.seed,
            count: n,
            total_area,
            mean_area: total_area / n as Real,
            min_area: areas().fold(Real::INFINITY, Real::min),
            max_area: areas().fold(Real::NEG_INFINITY, Real::max),
            min_vertices: vertex_counts().min().unwrap_or(0),
            max_vertices: vertex_counts().max().unwrap_or(0),
            mean_vertices: vertex_counts().sum::<usize>() as Real / n as Real,
            mean_coordination: all_neighbours as Real / n as Real,
            interior_count,
            mean_coordination_interior: (interior_count > 0)
                .then(|| interior_neighbours as Real / interior_count as Real),
            shape_ratio: sample.spec.nx as Real / sample.spec.ny as Real,
            granularity: 1.0 / sample.spec.ny as Real,
        }
    }

    /// The summary as one JSON object with the field names of the struct (what `serde_json`
    /// would write; the crate does not depend on it for this one flat object). Numbers are
    /// written in Rust's shortest round-trip form; `None` and non-finite numbers are `null`.
    pub fn to_json(&self) -> String {
        fn number(x: Real) -> String {
            if x.is_finite() {
                // `{:?}` keeps a decimal point or exponent and round-trips exactly.
                format!("{x:?}")
            } else {
                "null".to_string()
            }
        }
        let fields: [(&str, String); 16] = [
            ("nx", self.nx.to_string()),
            ("ny", self.ny.to_string()),
            ("seed", self.seed.to_string()),
            ("count", self.count.to_string()),
            ("total_area", number(self.total_area)),
            ("mean_area", number(self.mean_area)),
            ("min_area", number(self.min_area)),
            ("max_area", number(self.max_area)),
            ("min_vertices", self.min_vertices.to_string()),
            ("max_vertices", self.max_vertices.to_string()),
            ("mean_vertices", number(self.mean_vertices)),
            ("mean_coordination", number(self.mean_coordination)),
            ("interior_count", self.interior_count.to_string()),
            (
                "mean_coordination_interior",
                self.mean_coordination_interior
                    .map_or_else(|| "null".to_string(), number),
            ),
            ("shape_ratio", number(self.shape_ratio)),
            ("granularity", number(self.granularity)),
        ];
        let mut out = String::from("{");
        for (i, (name, value)) in fields.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            let _ = write!(out, "\"{name}\":{value}");
        }
        out.push('}');
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::SampleSpec;

    #[test]
    fn compensated_sum_beats_naive_sum() {
        let values = [1e16, 1.0, -1e16, 1.0];
        assert_eq!(accurate_sum(values.iter().copied()), 2.0);
    }

    #[test]
    fn json_has_every_field_and_null_for_no_interior() {
        let s = Sample::generate(&SampleSpec {
            nx: 1,
            ny: 5,
            seed: 3,
        })
        .unwrap();
        let summary = s.summary();
        assert_eq!(summary.interior_count, 0);
        assert_eq!(summary.mean_coordination_interior, None);
        let json = summary.to_json();
        for field in [
            "\"nx\":1,",
            "\"ny\":5,",
            "\"seed\":3,",
            "\"count\":5,",
            "\"total_area\":",
            "\"mean_coordination_interior\":null",
            "\"shape_ratio\":0.2,",
            "\"granularity\":0.2",
        ] {
            assert!(json.contains(field), "{field} missing in {json}");
        }
        assert!(json.starts_with('{') && json.ends_with('}'));
        assert!(!json.contains("NaN") && !json.contains("inf"));
    }
}
