//! `stages.csv`: one row per stage of a run, at its end (stresses in MPa; strains are the
//! displacement gradient, extension positive, as `polypack run`'s stage table prints them).

use serde::Serialize;

use crate::csv_table::{self, Num};
use crate::scene::Scene;

use super::RunSummary;

/// A row of `stages.csv`.
#[derive(Debug, Default, Serialize)]
pub struct StageRow<'a> {
    stage: usize,
    name: &'a str,
    outcome: &'a str,
    sigma1_mpa: Num,
    sigma3_mpa: Num,
    love_sigma1_mpa: Num,
    love_sigma3_mpa: Num,
    eps1: Num,
    eps3: Num,
    width: Num,
    height: Num,
    coordination: Num,
    void_ratio: Num,
    unbalanced: Num,
    kinetic: Num,
    elastic: Num,
    dissipated: Num,
    external_work: Num,
    steps: u64,
    sim_time: Num,
    wall_s: Num,
}

/// One row per stage of `s`, a run of `scene`.
pub fn stages_rows<'a>(scene: &Scene, s: &'a RunSummary) -> Vec<StageRow<'a>> {
    let k_n = scene.material.k_n_mpa;
    s.stages
        .iter()
        .map(|r| {
            let m = &r.end;
            StageRow {
                stage: r.index,
                name: &r.name,
                outcome: r.outcome.label(),
                sigma1_mpa: Num(m.applied.0 * k_n),
                sigma3_mpa: Num(m.applied.1 * k_n),
                love_sigma1_mpa: Num(m.love[(1, 1)] * k_n),
                love_sigma3_mpa: Num(m.love[(0, 0)] * k_n),
                eps1: Num(m.eps1()),
                eps3: Num(m.eps3()),
                width: Num(m.extents.0),
                height: Num(m.extents.1),
                coordination: Num(m.coordination),
                void_ratio: Num(m.void_ratio),
                unbalanced: Num(m.unbalanced),
                kinetic: Num(m.ledger.kinetic()),
                elastic: Num(m.ledger.elastic()),
                dissipated: Num(m.ledger.dissipated()),
                external_work: Num(m.ledger.external_work),
                steps: r.steps,
                sim_time: Num(r.duration),
                wall_s: Num(r.wall.as_secs_f64()),
            }
        })
        .collect()
}

/// `stages.csv`: [`stages_rows`].
pub fn stages_csv(scene: &Scene, s: &RunSummary) -> String {
    csv_table::to_string(&stages_rows(scene, s))
}
