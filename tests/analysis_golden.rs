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
