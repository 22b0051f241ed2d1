//! A real probe (Sec. III B) on the paper's 10 × 10 sample at q = 0.5 p, recorded, then
//! analysed from the recording alone: replay equals live, the noise floor is far below the
//! response, the elastic envelope is a centred ellipse, and `polypack analyze` writes every
//! table and figure.

use std::path::Path;
use std::process::Command;

use polypack::analysis::envelope::Envelope;
use polypack::analysis::probe::envelope;
use polypack::analysis::recording::analyse;
use polypack::analysis::tables::replay_check;
use polypack::protocol::execute::{Executed, Options, execute};
use polypack::scene::Scene;

const SCENE: &str = r#"
[sample]
nx = 10
ny = 10
seed = 3

[[stages]]
kind = "isotropic"
pressure = 0.5

[[stages]]
kind = "axial"
sigma1 = 1.5

[probe]
directions = 6

[recording]
particles = "relaxed"
membrane = "relaxed"
contacts = "relaxed"
state = "relaxed"
"#;

fn run(dir: &Path) -> (Scene, Executed) {
    let scene = Scene::from_toml_str(SCENE, "probe_replay.toml")
        .expect("valid")
        .with_probe_hold();
    let done = execute(
        &scene,
        Options {
            recording: Some(dir.join("run.mcap")),
            ..Options::default()
        },
    )
    .expect("the probe runs");
    (scene, done)
}

#[test]
fn probe_replays_bitwise_and_meets_the_noise_and_ellipse_checks() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (scene, done) = run(tmp.path());
    let live_states = done.probe.as_ref().expect("the probe ran");
    let path = tmp.path().join("run.mcap");
    let a = analyse(&path).expect("analysable");

    // Replay equals live: the same operations on the recorded numbers.
    let c = replay_check(&a);
    assert!(c.love_states >= 3, "{c:?}");
    assert_eq!(c.love, 0.0, "Love stress replayed ≠ live: {c:?}");
    assert_eq!(c.coordination, 0.0, "{c:?}");
    assert_eq!(c.void_ratio, 0.0, "{c:?}");
    assert!(c.gradient_states >= 3 && c.kinetic_states >= 3, "{c:?}");
    assert_eq!(c.gradient, 0.0, "strain since t = 0 replayed ≠ live: {c:?}");
    assert_eq!(c.extents, 0.0, "{c:?}");
    assert_eq!(c.kinetic, 0.0, "{c:?}");
    assert_eq!(
        c.increments,
        2 * 7,
        "6 directions + noise, loaded and unloaded"
    );
    for i in &a.increments {
        assert_eq!(
            i.replayed, i.live,
            "direction {} loaded {}",
            i.direction, i.loaded
        );
    }
    // The envelope read back from the file is the one the run produced in memory.
    let (live_env, _): (Envelope, _) = envelope(live_states).expect("live envelope");
    assert_eq!(a.envelope.as_ref(), Some(&live_env));

    // Internal Love stress equals the applied stress at every relaxed state (equilibrium).
    for s in a.states.iter().filter(|s| s.relaxed) {
        let (l1, l3) = (s.love_live[0], s.love_live[1]);
        assert!(
            (l1 - s.sigma1).abs() < 0.01 * s.sigma1 && (l3 - s.sigma3).abs() < 0.01 * s.sigma3,
            "{}: Love ({l1:e}, {l3:e}) vs applied ({:e}, {:e})",
            s.stage_name,
            s.sigma1,
            s.sigma3
        );
    }

    let p = a.probe.as_ref().expect("probe analysis");
    assert!(p.incomplete.is_empty(), "{:?}", p.incomplete);
    assert!((p.q / p.p - 0.5).abs() < 1e-12);
    // Noise floor: the zero-load probe against the real response at the default settings.
    let noise = p.noise.as_ref().expect("noise probe");
    assert!(
        noise.ratio < 0.01,
        "noise |dε| = {:e} is {:.2} % of the median response {:e}",
        noise.d_eps,
        100.0 * noise.ratio,
        noise.median_d_eps
    );
    // The elastic part: dε^e(θ + π) ≈ −dε^e(θ), a centred ellipse, and both routes to E, ν, α.
    let el = p.elastic.as_ref().expect("elastic fit");
    let anti = el.antisymmetry.expect("even number of directions");
    assert!(anti < 0.02, "|dε^e(θ+π) + dε^e(θ)| / max = {anti}");
    assert!(el.ellipse_residual < 0.02, "{}", el.ellipse_residual);
    let (ls, f) = (el.least_squares, el.fourier.expect("6 directions"));
    assert!(ls.e > 0.0 && ls.nu > 0.0 && ls.nu < 1.0, "{ls:?}");
    assert!((ls.e - f.e).abs() < 0.02 * ls.e, "{ls:?} vs {f:?}");
    assert!((ls.nu - f.nu).abs() < 0.02 && (ls.alpha - f.alpha).abs() < 0.02);
    // E in MPa is of the order of k_n (Sec. II C: k_n = 160 MPa).
    let e_mpa = ls.e * scene.material.k_n_mpa;
    assert!((50.0..500.0).contains(&e_mpa), "E = {e_mpa} MPa");

    // The command writes its tables and figures.
    let out = tmp.path().join("analysis");
    let status = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["--quiet", "analyze"])
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("replay vs live"), "{stdout}");
    for f in [
        "summary.txt",
        "states.csv",
        "envelope.csv",
        "analysis.json",
        "fig6_envelope.svg",
        "fig6_envelope.png",
        "fig7_elastic_plastic.png",
        "fig13_plastic_profiles.png",
        "fig9_coordination.png",
        "fabric_normals.png",
    ] {
        let p = out.join(f);
        assert!(
            p.is_file() && p.metadata().expect("meta").len() > 0,
            "{f} missing"
        );
    }
    let csv = std::fs::read_to_string(out.join("envelope.csv")).expect("csv");
    assert_eq!(
        csv.lines().count(),
        1 + 7,
        "header + 6 directions + noise:\n{csv}"
    );
}
