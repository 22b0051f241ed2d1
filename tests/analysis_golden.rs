//! Replay equals live on the committed golden recording: every state it holds, not only the
//! relaxed ones, recomputed from its raw frames.

use std::path::Path;

use polypack::analysis::recording::analyse;
use polypack::analysis::tables::replay_check;

#[test]
fn golden_recording_replays_bitwise() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/small_biaxial.mcap");
    let a = analyse(&path).expect("the golden recording analyses");
    let c = replay_check(&a);
    assert!(
        c.love_states >= 2 && c.gradient_states >= 2 && c.kinetic_states >= 2,
        "{c:?}"
    );
    assert_eq!(
        (
            c.love,
            c.gradient,
            c.extents,
            c.coordination,
            c.void_ratio,
            c.kinetic
        ),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        "{c:?}"
    );
    // Sliding and near-cap contacts (issue 15): the live counts in /state equal those counted
    // from the recorded contacts of the same step with the recorded scene's contact law, and the
    // ramps do slide contacts (the stages dissipate by sliding).
    assert!(c.friction_states >= 2, "{c:?}");
    assert_eq!(c.friction_mismatches, 0, "{c:?}");
    assert!(a.states.iter().any(|s| s.sliding_live > 0));
    assert!(a.states.iter().all(|s| s.near_cap_live >= s.sliding_live));
    // Strain increments between relaxed states, measured on the earlier state's membrane, agree
    // with the difference of the strains since t = 0 (another membrane, another reference) to
    // first order in the strain.
    assert!(!a.increments_between_states.is_empty());
    for i in &a.increments_between_states {
        let at = |step: u64| a.states.iter().find(|s| s.step == step).expect("state");
        let (sa, sb) = (at(i.from_step), at(i.to_step));
        let (e1, e3) = (sb.eps1 - sa.eps1, sb.eps3 - sa.eps3);
        let size = e1.abs().max(e3.abs());
        let tol = 0.05 * size + 2.0 * sa.eps1.abs().max(sa.eps3.abs()) * size;
        assert!(
            (i.d_eps1 - e1).abs() <= tol && (i.d_eps3 - e3).abs() <= tol,
            "{i:?} vs ({e1:e}, {e3:e})"
        );
    }
    // N0 of the tiling from the recorded polygons matches the damage the states report.
    assert!(a.n0 > 3.0 && a.n0 < 6.0, "N0 = {}", a.n0);
    // ... and equals the generator's own count of Voronoi neighbours (an independent route).
    let rec = polypack::record::Recording::open(&path).expect("opens");
    let (_, sample) = rec
        .messages::<polypack::record::proto::Sample>(polypack::record::topic::SAMPLE)
        .next()
        .expect("a sample")
        .expect("decodes");
    let spec = polypack::sample::SampleSpec {
        nx: sample.nx,
        ny: sample.ny,
        seed: sample.seed,
    };
    let tiling = polypack::sample::Sample::generate(&spec)
        .expect("generates")
        .summary();
    assert!(
        (tiling.mean_coordination - a.n0).abs() < 1e-12,
        "{} vs {}",
        tiling.mean_coordination,
        a.n0
    );
    for s in &a.states {
        assert!((s.damage - (a.n0 - s.coordination) / a.n0).abs() < 1e-15);
    }
}

/// Recordings made before the failure diagnostic (issue 14) still read: the golden one, whose
/// stages relaxed, has no stage diagnosis; a failure search whose trials lack the field is
/// analysed with empty diagnostic cells and counted as undiagnosed, not refused.
#[test]
fn recordings_without_the_failure_diagnostic_still_analyse() {
    use polypack::analysis::tables::failure_trials_csv;
    use polypack::record::synthetic::Synthetic;
    use polypack::record::{Frame, Recorder, RecordingInfo, WriterOptions, proto, topic};

    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/small_biaxial.mcap");
    let a = analyse(&golden).expect("the golden recording analyses");
    assert!(a.stage_diagnoses.is_empty() && a.failure_trials.is_empty());
    assert!(a.failure_localization.is_none());

    let tmp = tempfile::tempdir().expect("temp dir");
    let path = tmp.path().join("old-failure.mcap");
    let info = RecordingInfo {
        scene_name: "failure.toml".into(),
        scene_toml: "[failure]\npressures = [0.5]\n".into(),
        resolved_config: String::new(),
        seed: 3,
        extra: Default::default(),
    };
    let mut rec = Recorder::create(&path, &info, WriterOptions::default()).expect("create");
    let mut synthetic = Synthetic::new(4, 4, 3);
    rec.log(topic::SAMPLE, 0.0, synthetic.sample(3))
        .expect("log");
    for (k, (q, stable)) in [(2.0e-3, true), (3.0e-3, false)].into_iter().enumerate() {
        let t = proto::FailureTrial {
            trial: k as u32,
            q,
            stable,
            diagnostic: None,
            ..synthetic.failure_trial(0, 0.0)
        };
        rec.log(topic::FAILURE, 0.0, Frame::Trial(Box::new(t)))
            .expect("log");
    }
    rec.finish().expect("finish");
    let a = analyse(&path).expect("an old failure recording analyses");
    assert_eq!(a.failure_trials.len(), 2);
    assert!(a.failure_trials.iter().all(|t| t.diagnostic.is_none()));
    let c = a.failure_localization.expect("counts");
    assert_eq!((c.failed, c.undiagnosed, c.bulk_fraction()), (1, 1, None));
    let csv = failure_trials_csv(&a).expect("a table");
    let row = csv.lines().nth(2).expect("the failed trial's row");
    assert!(row.ends_with(",,,,,,,,,,,,"), "{row}");
    assert_eq!(
        row.matches(',').count(),
        csv.lines().next().unwrap().matches(',').count(),
        "{csv}"
    );
}
