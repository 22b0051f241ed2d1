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
