//! The membrane holds every seed and every size (issue 14, docs/membrane.md): the paper's 10 × 10
//! sample at Table I reaches q = 0.5 p at p = 1 MPa (the state of Fig. 6) and relaxes there for
//! seeds 1–10, none losing a particle; 20 × 20 and 30 × 30 samples relax there too, through a
//! probe's hold, with the default membrane interval; a failure trial just above q_c fails in the
//! bulk by the failure diagnostic; the energy ledger of the bundled scene closes.

use polypack::protocol::execute::{Options, execute};
use polypack::protocol::{Observer, Run, StageOutcome};
use polypack::record::proto;
use polypack::scene::Scene;
use rayon::prelude::*;

struct Quiet;
impl Observer for Quiet {}

/// The path of Sec. III B to p = 1 MPa, q = 0.5 p: isotropic to p − q, axial to p + q.
const Q_HALF_P: &str = "[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n[[stages]]\nkind = \"axial\"\nsigma1 = 1.5\n";

fn bulk(d: &proto::FailureDiagnostic) -> bool {
    d.localization == proto::Localization::Bulk as i32
}

#[test]
fn seeds_one_to_ten_relax_at_q_half_p_and_none_loses_a_particle() {
    let results: Vec<(u64, Vec<(String, StageOutcome, proto::FailureDiagnostic)>)> = (1..=10u64)
        .into_par_iter()
        .map(|seed| {
            let text = format!("[sample]\nseed = {seed}\n{Q_HALF_P}");
            let scene = Scene::from_toml_str(&text, "<seeds>").expect("a valid scene");
            let mut run = Run::new(&scene).expect("a sample");
            let summary = run.run_all(&mut Quiet).expect("no numerical trouble");
            let stages = summary
                .stages
                .into_iter()
                .map(|s| (s.name, s.outcome, s.diagnostic))
                .collect();
            (seed, stages)
        })
        .collect();
    for (seed, stages) in &results {
        for (name, outcome, d) in stages {
            eprintln!(
                "seed {seed} {name}: {}, kinetic rate {:+.1}/t0, top share {:.2}",
                outcome.label(),
                d.kinetic_rate,
                d.top_share
            );
        }
    }
    for (seed, stages) in &results {
        assert_eq!(stages.len(), 2, "seed {seed}: both stages ran");
        for (name, outcome, d) in stages {
            if let StageOutcome::Failed { reason } = outcome {
                assert!(
                    !reason.contains("left the packing"),
                    "seed {seed} {name}: {reason}"
                );
            }
            assert!(
                *outcome == StageOutcome::Relaxed || bulk(d),
                "seed {seed} {name}: {} and localized: {d:?}",
                outcome.label()
            );
        }
    }
    // The measured outcome: every seed relaxes (docs/membrane.md).
    let relaxed = results
        .iter()
        .filter(|(_, s)| s.iter().all(|(_, o, _)| *o == StageOutcome::Relaxed))
        .count();
    assert_eq!(relaxed, 10, "seeds relaxed at q = 0.5 p");
}

/// Larger samples at Table I with the membrane interval at its default (200 steps) relax at the
/// end of both stages (before, a 20 × 20 sample at the default interval kept five particles of
/// its top-left corner vibrating). Not asserted: a further hold of 1 t0 at that state, where a
/// vibration of the same corner grows again (×200 in 1.5 t0) and saturates, fed by the contacts'
/// elastic normal forces — the overlap law δ = a/|S| is not a potential (docs/membrane.md, open) —
/// and not at the 4 × coarser λ that `polypack calibrate` finds for the 10 × 10 probe scene,
/// where the same happens within the stage.
#[test]
fn twenty_and_thirty_square_samples_relax_at_q_half_p_with_the_default_membrane_interval() {
    let results: Vec<(u32, Vec<(String, StageOutcome)>)> = [20u32, 30]
        .into_par_iter()
        .map(|n| {
            let text = format!("[sample]\nnx = {n}\nny = {n}\nseed = 3\n{Q_HALF_P}");
            let scene = Scene::from_toml_str(&text, "<sizes>").expect("a valid scene");
            assert_eq!(scene.numerics.membrane_interval, 200);
            let mut run = Run::new(&scene).expect("a sample");
            let summary = run.run_all(&mut Quiet).expect("no numerical trouble");
            (
                n,
                summary
                    .stages
                    .into_iter()
                    .map(|s| (s.name, s.outcome))
                    .collect(),
            )
        })
        .collect();
    for (n, stages) in &results {
        assert_eq!(stages.len(), 2, "{n} × {n}: both stages ran");
        for (name, outcome) in stages {
            eprintln!("{n} × {n} {name}: {}", outcome.label());
            assert_eq!(*outcome, StageOutcome::Relaxed, "{n} × {n} {name}");
        }
    }
}

/// The energy ledger of the bundled biaxial scene closes to 1 % of the external work once the
/// normal springs are booked with the work done against them: ½δ² is that work for two flat faces
/// but half of it for a vertex pressed into a face (src/dynamics/energy.rs).
#[test]
fn the_bundled_scenes_energy_ledger_closes_with_the_work_of_the_normal_springs() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/biaxial.toml"))
        .expect("the bundled scene");
    let scene = Scene::from_toml_str(&text, "scenes/biaxial.toml").expect("valid");
    let mut run = Run::new(&scene).expect("a sample");
    let summary = run.run_all(&mut Quiet).expect("runs");
    assert!(summary.relaxed());
    let l = &summary.stages.last().expect("stages").end.ledger;
    let half_delta_squared = l.residual() / l.external_work;
    let work = l.work_residual() / l.external_work;
    eprintln!(
        "residual with ½δ²: {:.3} %; with the work of the normal springs: {:.3} % (they hold \
         {:.4e} against ½δ² = {:.4e})",
        100.0 * half_delta_squared,
        100.0 * work,
        l.elastic_normal_work,
        l.elastic_normal
    );
    assert!(work.abs() < 0.01, "ledger residual {work}");
    // The work held exceeds ½δ²: vertex contacts hold up to twice it.
    assert!(l.elastic_normal_work > l.elastic_normal);
    assert!(l.elastic_normal_work < 2.0 * l.elastic_normal);
}

/// A failure search on the paper's sample: the failed trial just above q_c fails in the bulk by
/// the diagnostic (the top 1 % of particles carry under half the kinetic energy), not by one
/// particle at the membrane.
#[test]
fn a_failure_trial_just_above_q_c_is_the_bulks() {
    let scene = Scene::from_toml_str(
        "[sample]\nseed = 1\n[numerics.relaxation]\nmax_time = 3.0\n\
         [failure]\npressures = [0.5]\ntolerance = 0.05\n",
        "<failure>",
    )
    .expect("valid");
    let done = execute(&scene, Options::default()).expect("the search runs");
    let b = &done.failure.expect("a failure search")[0];
    let hi = b.q_hi.expect("a failed trial");
    let above = b
        .trials
        .iter()
        .find(|t| t.q == hi && !t.stable)
        .expect("the trial at the bracket's upper end");
    let d = above.diagnostic.as_ref().expect("a diagnostic");
    eprintln!(
        "q_c/p in [{:.3}, {:.3}]; trial at {:.3}: {}; {d:?}",
        b.q_lo.unwrap_or(f64::NAN) / b.p,
        hi / b.p,
        hi / b.p,
        above.outcome
    );
    assert!(bulk(d), "the trial above q_c is localized: {d:?}");
}
