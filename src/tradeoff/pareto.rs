//! The Pareto front of the tradeoff: the settings that no other setting beats in both wall
//! time and error, and the plot of time against error.

use std::path::{Path, PathBuf};

use crate::analysis::plot::{self, Chart, PlotError, Series, Style};

use super::{Against, Row};

/// What a run's cost is measured in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cost {
    /// Wall time (s): what the user waits, but noisy on a shared machine.
    Wall,
    /// Time steps times particles: the work, independent of the machine's load.
    ParticleSteps,
}

impl Cost {
    fn of(&self, row: &Row) -> Option<f64> {
        match self {
            Cost::Wall => row.wall_seconds(),
            Cost::ParticleSteps => row.trial.as_ref().ok().map(|t| t.particle_steps as f64),
        }
    }

    fn label(&self) -> &'static str {
        match self {
            Cost::Wall => "log10 wall time (s)",
            Cost::ParticleSteps => "log10 particle-steps",
        }
    }
}

/// (cost, error) of a row that has both, with a positive error (the reference's own row,
/// error 0, is left out: it has no place on a log scale and is the front's end anyway).
pub fn point(row: &Row, cost: Cost) -> Option<(f64, f64)> {
    if row.against != Against::Reference {
        return None;
    }
    let t = cost.of(row)?;
    let e = row.errors.response()?;
    (e > 0.0 && t > 0.0).then_some((t, e))
}

/// Indices of the points not dominated by another (one at most as slow and at most as wrong,
/// and better in one of the two), sorted by time.
pub fn front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len()).collect();
    idx.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[a].1.total_cmp(&points[b].1))
    });
    let mut out = Vec::new();
    let mut best = f64::INFINITY;
    for k in idx {
        if points[k].1 < best {
            best = points[k].1;
            out.push(k);
        }
    }
    out
}

/// Writes `<stem>.svg` and `.png`: log10 of the cost against log10 of the response error,
/// one point series per knob, the base marked, the front as a line.
pub fn write_plot(rows: &[Row], cost: Cost, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let point = |r: &Row| point(r, cost);
    let mut chart = Chart::new(
        "Speed against accuracy (error against the reference run)",
        cost.label(),
        "log10 strain-response error",
    );
    let log = |(t, e): (f64, f64)| (t.log10(), e.log10());
    let mut knobs: Vec<_> = rows.iter().filter_map(|r| r.knob).collect();
    knobs.dedup();
    for knob in knobs {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.knob == Some(knob) && !r.is_base)
            .filter_map(point)
            .map(log)
            .collect();
        if !pts.is_empty() {
            chart = chart.with_series(Series::new(knob.name(), pts, Style::Points));
        }
    }
    let base: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.is_base)
        .filter_map(point)
        .map(log)
        .take(1)
        .collect();
    if !base.is_empty() {
        chart = chart.with_series(Series::new("the scene as given", base, Style::Points));
    }
    let all: Vec<(f64, f64)> = rows.iter().filter_map(point).collect();
    let line: Vec<(f64, f64)> = front(&all).into_iter().map(|k| log(all[k])).collect();
    chart = chart.with_series(Series::new("Pareto front", line, Style::Line));
    plot::write(&chart, stem)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_keeps_only_undominated_points() {
        let pts = [
            (1.0, 0.5),
            (2.0, 0.1),
            (3.0, 0.2),
            (0.5, 0.9),
            (2.0, 0.3),
            (4.0, 0.01),
        ];
        let f = front(&pts);
        assert_eq!(f, vec![3, 0, 1, 5]);
        // Nothing on the front is dominated by any point.
        for &k in &f {
            for (j, p) in pts.iter().enumerate() {
                let dominates = p.0 <= pts[k].0 && p.1 <= pts[k].1 && p != &pts[k];
                assert!(!dominates, "{j} dominates {k}");
            }
        }
    }
}
