//! The scene file as a user writes it: the bundled example, the defaults (Table I), the stress
//! path it describes, and a clear error for every kind of bad input, naming the key.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use polypack::contact::law::ContactParameters;
use polypack::dynamics::{DEFAULT_STEPS_PER_PERIOD, EngineConfig, IntegratorKind};
use polypack::sample::SampleSpec;
use polypack::scene::{
    Material, Numerics, Problem, Relaxation, Scene, SceneError, Stage, StageKind,
};
use proptest::prelude::*;

fn bundled_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/biaxial.toml")
}

/// The smallest valid scene: one stage, everything else defaulted.
const MINIMAL: &str = "[[stages]]\nkind = \"relax\"\n";

fn parse(text: &str) -> Result<Scene, SceneError> {
    Scene::from_toml_str(text, "<string>")
}

fn problems(text: &str) -> Vec<Problem> {
    match parse(text) {
        Err(SceneError::Invalid { origin, problems }) => {
            assert_eq!(origin, "<string>");
            problems
        }
        other => panic!("expected SceneError::Invalid for\n{text}\ngot {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// The bundled example

#[test]
fn bundled_biaxial_scene_parses_and_validates() {
    let path = bundled_path();
    let scene = Scene::from_path(&path).unwrap_or_else(|err| panic!("{err}"));

    assert_eq!(
        scene.sample,
        SampleSpec {
            nx: 10,
            ny: 10,
            seed: 3
        }
    );
    // Table I written out explicitly; every stress within 1 % of k_n.
    assert_eq!(scene.material, Material::default());
    assert_eq!(scene.numerics, Numerics::default());
    assert_eq!(scene.output.path.as_deref(), Some(Path::new("out/biaxial")));
    assert_eq!(scene.origin, path.display().to_string());
    assert_eq!(
        scene.source,
        std::fs::read_to_string(&path).expect("readable")
    );

    let k_n = 160.0;
    assert_eq!(
        scene.stages,
        vec![
            Stage {
                name: "isotropic compression".into(),
                kind: StageKind::Isotropic {
                    pressure: 0.5 / k_n
                },
                ramp_time: 1.0,
                relax: true,
            },
            Stage {
                name: "axial loading".into(),
                kind: StageKind::Axial { sigma1: 1.5 / k_n },
                ramp_time: 1.0,
                relax: true,
            },
        ]
    );
}

#[test]
fn bundled_scene_ends_at_q_half_p() {
    let scene = Scene::from_path(&bundled_path()).expect("valid");
    let k_n = scene.material.k_n_mpa;
    let targets = scene.stage_targets();
    assert_eq!(
        targets,
        vec![(0.5 / k_n, 0.5 / k_n), (1.5 / k_n, 0.5 / k_n)]
    );

    let (sigma1, sigma3) = targets[1];
    let p = 0.5 * (sigma1 + sigma3) * k_n;
    let q = 0.5 * (sigma1 - sigma3) * k_n;
    assert!(
        (p - 1.0).abs() < 1e-12 && (q - 0.5).abs() < 1e-12,
        "p = {p}, q = {q}"
    );
    assert!((q / p - 0.5).abs() < 1e-12);
}

#[test]
fn resolved_toml_reads_back_to_the_same_scene() {
    let scene = Scene::from_path(&bundled_path()).expect("valid");
    let resolved = scene.resolved_toml();
    let again = Scene::from_toml_str(&resolved, "<resolved>").unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(again.sample, scene.sample);
    assert_eq!(again.material, scene.material);
    assert_eq!(again.numerics, scene.numerics);
    assert_eq!(again.stages, scene.stages);
    assert_eq!(again.output, scene.output);
    // Every key is written out, so the resolved text documents the defaults too.
    for key in [
        "membrane_interval",
        "[numerics.relaxation]",
        "strain_cap",
        "ramp_time",
    ] {
        assert!(resolved.contains(key), "{key} missing from\n{resolved}");
    }
}

#[test]
fn the_optional_stress_tolerance_reads_back_when_set_and_stays_absent_when_not() {
    let set =
        parse("[numerics.relaxation]\nstress_tolerance = 1e-3\n[[stages]]\nkind = \"relax\"\n")
            .expect("valid");
    assert_eq!(set.numerics.relaxation.stress_tolerance, Some(1e-3));
    let again = parse(&set.resolved_toml()).expect("valid");
    assert_eq!(again.numerics, set.numerics);
    let unset = Scene::from_path(&bundled_path()).expect("valid");
    assert_eq!(unset.numerics.relaxation.stress_tolerance, None);
    assert!(!unset.resolved_toml().contains("stress_tolerance"));
}

/// The ```toml blocks of a Markdown text (or of `//!` doc comments with the prefix removed).
fn toml_blocks(markdown: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in markdown.lines() {
        let line = line
            .strip_prefix("//! ")
            .or(line.strip_prefix("//!"))
            .unwrap_or(line);
        match (&mut current, line.trim()) {
            (None, "```toml") => current = Some(String::new()),
            (Some(block), "```") => {
                blocks.push(std::mem::take(block));
                current = None;
            }
            (Some(block), _) => {
                block.push_str(line);
                block.push('\n');
            }
            (None, _) => {}
        }
    }
    blocks
}

#[test]
fn documented_examples_are_valid_scenes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for file in ["scenes/README.md", "src/scene.rs"] {
        let text = std::fs::read_to_string(root.join(file)).expect("readable");
        let blocks = toml_blocks(&text);
        assert!(!blocks.is_empty(), "no ```toml block in {file}");
        for block in blocks {
            if let Err(err) = Scene::from_toml_str(&block, file) {
                panic!("the example in {file} is not a valid scene: {err}\n{block}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Defaults

#[test]
fn defaults_are_table_one() {
    let scene = parse(MINIMAL).unwrap_or_else(|err| panic!("{err}"));

    let m = scene.material;
    assert_eq!(m.k_n_mpa, 160.0);
    assert_eq!(m.gamma, 0.1);
    assert_eq!(m.mu, 0.25);
    assert_eq!(m.zeta, 0.33);
    assert_eq!(m.lambda, 8e-4);
    assert_eq!(m.theta_th, 0.25 * PI);
    assert!(!m.allow_large_overlap);
    assert_eq!(m, Material::default());
    assert_eq!(scene.contact_parameters(), ContactParameters::default());

    let n = scene.numerics;
    assert_eq!(n.integrator, IntegratorKind::Gear5);
    assert_eq!(n.steps_per_period, DEFAULT_STEPS_PER_PERIOD);
    assert_eq!(n.skin, 0.05);
    assert_eq!(n.max_overlap_fraction, 0.1);
    // 10 contact periods at the default steps per period: see src/protocol/loading.rs.
    assert_eq!(n.membrane_interval, 200);
    assert_eq!(
        n.relaxation,
        Relaxation {
            force_tolerance: 1e-2,
            kinetic_tolerance: 1e-6,
            stress_tolerance: None,
            check_interval: 100,
            max_time: 10.0,
            strain_cap: 0.1,
        }
    );
    assert_eq!(scene.engine_config(), EngineConfig::default());

    // Granularity 0.1 and shape ratio 1 of Table I.
    assert_eq!(scene.sample, SampleSpec::default());
    assert_eq!(
        (scene.sample.nx, scene.sample.ny, scene.sample.seed),
        (10, 10, 1)
    );
    assert_eq!(scene.output.path, None);
    assert_eq!(scene.origin, "<string>");
    assert_eq!(scene.source, MINIMAL);
}

#[test]
fn stage_defaults_and_names() {
    let scene = parse(
        "[[stages]]\nkind = \"isotropic\"\npressure = 1\n\
         [[stages]]\nkind = \"axial\"\nsigma1 = 1.5\nramp_time = 2.5\nrelax = false\n\
         [[stages]]\nkind = \"relax\"\n",
    )
    .unwrap_or_else(|err| panic!("{err}"));
    let s = &scene.stages;
    assert_eq!(s[0].name, "stage 0: isotropic");
    assert_eq!((s[0].ramp_time, s[0].relax), (1.0, true));
    assert_eq!(s[1].name, "stage 1: axial");
    assert_eq!((s[1].ramp_time, s[1].relax), (2.5, false));
    assert_eq!(s[2].name, "stage 2: relax");
    assert_eq!(
        (s[2].kind, s[2].ramp_time, s[2].relax),
        (StageKind::Relax, 0.0, true)
    );
    // An integer is accepted where a real number is expected.
    assert_eq!(
        s[0].kind,
        StageKind::Isotropic {
            pressure: 1.0 / 160.0
        }
    );
}

#[test]
fn numerics_and_material_overrides_reach_the_engine_config() {
    let scene = parse(
        "[material]\nk_n = 200\ngamma = 0\nmu = 0\nzeta = 0.5\nlambda = 1e-3\ntheta_th_over_pi = 1\n\
         [numerics]\nintegrator = \"verlet\"\nsteps_per_period = 40\nskin = 0.1\n\
         max_overlap_fraction = 1.0\nmembrane_interval = 1\n\
         [numerics.relaxation]\ncheck_interval = 1\nmax_time = 3\n\
         [output]\npath = \"/tmp/x\"\n\
         [[stages]]\nkind = \"stress\"\nsigma1 = 2\nsigma3 = 1\n",
    )
    .unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(scene.material.theta_th, PI);
    assert_eq!(scene.numerics.membrane_interval, 1);
    assert_eq!(scene.numerics.relaxation.max_time, 3.0);
    assert_eq!(scene.output.path.as_deref(), Some(Path::new("/tmp/x")));
    assert_eq!(
        scene.stages[0].kind,
        StageKind::Stress {
            sigma1: 2.0 / 200.0,
            sigma3: 1.0 / 200.0
        }
    );
    let config = scene.engine_config();
    assert_eq!(
        config,
        EngineConfig {
            contact: ContactParameters {
                gamma: 0.0,
                mu: 0.0,
                zeta: 0.5,
                lambda: 1e-3
            },
            integrator: IntegratorKind::Verlet,
            steps_per_period: 40.0,
            skin: 0.1,
            max_overlap_fraction: 1.0,
            max_energy_residual: EngineConfig::default().max_energy_residual,
        }
    );
}

// ---------------------------------------------------------------------------------------------
// The stress path

#[test]
fn stage_targets_follow_the_path() {
    let scene = parse(
        "[material]\nk_n = 100\n\
         [[stages]]\nkind = \"axial\"\nsigma1 = 0.5\n\
         [[stages]]\nkind = \"isotropic\"\npressure = 0.4\n\
         [[stages]]\nkind = \"axial\"\nsigma1 = 0.2\n\
         [[stages]]\nkind = \"lateral\"\nsigma3 = 0.6\n\
         [[stages]]\nkind = \"relax\"\n\
         [[stages]]\nkind = \"stress\"\nsigma1 = 0.9\nsigma3 = 0.3\n",
    )
    .unwrap_or_else(|err| panic!("{err}"));
    let k = 100.0;
    assert_eq!(
        scene.stage_targets(),
        vec![
            (0.5 / k, 0.0),
            (0.4 / k, 0.4 / k),
            // Axial unloading below the current σ3 is allowed: no constraint between stages.
            (0.2 / k, 0.4 / k),
            (0.2 / k, 0.6 / k),
            (0.2 / k, 0.6 / k),
            (0.9 / k, 0.3 / k),
        ]
    );
}

#[test]
fn stress_of_one_percent_of_k_n_is_accepted_and_above_needs_the_flag() {
    let at_limit =
        parse("[[stages]]\nkind = \"isotropic\"\npressure = 1.6\n").expect("1 % is allowed");
    assert_eq!(at_limit.stage_targets(), vec![(0.01, 0.01)]);

    let above = "[[stages]]\nkind = \"isotropic\"\npressure = 1.0\n\
                 [[stages]]\nkind = \"axial\"\nsigma1 = 3.2\n";
    let found = problems(above);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(
        found[0].to_string(),
        "stages[1].sigma1 = 3.2 MPa is 2.0 % of k_n = 160 MPa: allowed ≤ 1 % of k_n (Sec. II C), \
         or set material.allow_large_overlap = true"
    );

    let allowed = parse(&format!("[material]\nallow_large_overlap = true\n{above}"))
        .unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(allowed.stage_targets()[1], (3.2 / 160.0, 1.0 / 160.0));
}

#[test]
fn stresses_too_small_against_k_n_are_refused_with_the_allowed_range() {
    // k_n = 1e308 MPa: 0.5 MPa is 5e-309 of it, a subnormal number; the run used to crawl on
    // for hours without a word.
    let found =
        problems("[material]\nk_n = 1e308\n[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n");
    assert_eq!(found.len(), 1, "{found:?}");
    let text = found[0].to_string();
    assert!(
        text.starts_with("stages[0].pressure = 0.5 MPa is 5.0e-309 of k_n = 1e308 MPa: allowed 0, or σ ≥ 1e-7 k_n"),
        "{text}"
    );
    // The bound itself is accepted, just below it is not, and a zero stress always is.
    let at = parse("[material]\nk_n = 5e6\n[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(at.stage_targets(), vec![(1e-7, 1e-7)]);
    let below =
        problems("[material]\nk_n = 5.1e6\n[[stages]]\nkind = \"isotropic\"\npressure = 0.5\n");
    assert_eq!(below.len(), 1, "{below:?}");
    assert!(
        below[0].to_string().contains("σ ≥ 1e-7 k_n = 0.51 MPa"),
        "{}",
        below[0]
    );
    parse("[material]\nk_n = 1e308\n[[stages]]\nkind = \"stress\"\nsigma1 = 0.0\nsigma3 = 0.0\n")
        .unwrap_or_else(|e| panic!("{e}"));
}

// ---------------------------------------------------------------------------------------------
// Bad scenes

/// Which error a bad scene must give.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// A serde/toml error (unknown key, wrong type, missing field, unknown variant).
    Parse,
    /// A validation problem with this dotted key.
    Problem(&'static str),
}

struct Bad {
    what: &'static str,
    toml: &'static str,
    expect: Expect,
    /// Every one of these must appear in the error's message.
    mentions: &'static [&'static str],
}

const BAD: &[Bad] = &[
    Bad {
        what: "unknown key at top level",
        toml: "stage = 1\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["unknown field `stage`", "line 1", "stages"],
    },
    Bad {
        what: "unknown section",
        toml: "[sampel]\nnx = 3\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["unknown field `sampel`", "line 1"],
    },
    Bad {
        what: "unknown key in [material]",
        toml: "[material]\nfriction = 0.3\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["unknown field `friction`", "line 2", "`mu`"],
    },
    Bad {
        what: "theta_th without the unit suffix",
        toml: "[material]\ntheta_th = 0.25\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["unknown field `theta_th`", "theta_th_over_pi"],
    },
    Bad {
        what: "unknown key in [numerics.relaxation]",
        toml: "[numerics.relaxation]\ntolerance = 1\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["unknown field `tolerance`", "force_tolerance"],
    },
    Bad {
        what: "unknown key inside a stage",
        toml: "[[stages]]\nkind = \"isotropic\"\npressure = 1.0\nspeed = 2.0\n",
        expect: Expect::Parse,
        mentions: &["stages[0]", "unknown field `speed`", "pressure"],
    },
    Bad {
        what: "a key of another kind inside a stage",
        toml: "[[stages]]\nkind = \"axial\"\nsigma1 = 1.0\nsigma3 = 1.0\n",
        expect: Expect::Parse,
        mentions: &["unknown field `sigma3`"],
    },
    Bad {
        what: "a ramp on a relax stage",
        toml: "[[stages]]\nkind = \"relax\"\nramp_time = 1.0\n",
        expect: Expect::Parse,
        mentions: &["unknown field `ramp_time`"],
    },
    Bad {
        what: "wrong type in [material]",
        toml: "[material]\nmu = \"a lot\"\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["mu = \"a lot\"", "line 2", "invalid type"],
    },
    Bad {
        what: "wrong type inside a stage",
        toml: "[[stages]]\nkind = \"axial\"\nsigma1 = \"high\"\n",
        expect: Expect::Parse,
        mentions: &["`sigma1`", "invalid type", "\"high\""],
    },
    Bad {
        what: "wrong type of a stage's relax flag",
        toml: "[[stages]]\nkind = \"axial\"\nsigma1 = 1.0\nrelax = \"yes\"\n",
        expect: Expect::Parse,
        mentions: &["`relax`", "invalid type"],
    },
    Bad {
        what: "wrong type of a count",
        toml: "[sample]\nnx = 10.5\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["nx = 10.5", "invalid type"],
    },
    Bad {
        what: "missing stage field",
        toml: "[[stages]]\nkind = \"axial\"\n",
        expect: Expect::Parse,
        mentions: &["stages[0]", "missing field `sigma1`", "line 1"],
    },
    Bad {
        what: "stress stage missing sigma3",
        toml: "[[stages]]\nkind = \"stress\"\nsigma1 = 1.0\n",
        expect: Expect::Parse,
        mentions: &["missing field `sigma3`"],
    },
    Bad {
        what: "missing stage kind",
        toml: "[[stages]]\npressure = 1.0\n",
        expect: Expect::Parse,
        mentions: &["missing field `kind`"],
    },
    Bad {
        what: "unknown stage kind",
        toml: "[[stages]]\nkind = \"shear\"\n",
        expect: Expect::Parse,
        mentions: &[
            "stages[0]",
            "unknown variant `shear`",
            "isotropic",
            "relax",
            "line 1",
        ],
    },
    Bad {
        what: "unknown integrator",
        toml: "[numerics]\nintegrator = \"rk4\"\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Parse,
        mentions: &["unknown variant `rk4`", "gear5", "verlet"],
    },
    Bad {
        what: "stages not an array of tables",
        toml: "stages = \"isotropic\"\n",
        expect: Expect::Parse,
        mentions: &["invalid type", "line 1"],
    },
    Bad {
        what: "not TOML at all",
        toml: "[[stages]\nkind = relax\n",
        expect: Expect::Parse,
        mentions: &["line 1"],
    },
    Bad {
        what: "no stages",
        toml: "[sample]\nnx = 4\n",
        expect: Expect::Problem("stages"),
        mentions: &["stages = []", "at least one [[stages]]"],
    },
    Bad {
        what: "empty stage list",
        toml: "stages = []\n",
        expect: Expect::Problem("stages"),
        mentions: &["stages = []", "at least one [[stages]]"],
    },
    Bad {
        what: "zero stiffness",
        toml: "[material]\nk_n = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.k_n"),
        mentions: &["material.k_n = 0: allowed k_n > 0"],
    },
    Bad {
        what: "negative stiffness",
        toml: "[material]\nk_n = -5\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.k_n"),
        mentions: &["material.k_n = -5: allowed k_n > 0"],
    },
    Bad {
        what: "infinite stiffness",
        toml: "[material]\nk_n = inf\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.k_n"),
        mentions: &["material.k_n = inf", "finite"],
    },
    Bad {
        what: "negative friction",
        toml: "[material]\nmu = -0.1\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.mu"),
        mentions: &["material.mu = -0.1: allowed μ ≥ 0"],
    },
    Bad {
        what: "negative viscosity",
        toml: "[material]\ngamma = -1\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.gamma"),
        mentions: &["material.gamma = -1: allowed γ ≥ 0"],
    },
    Bad {
        what: "zero stiffness ratio",
        toml: "[material]\nzeta = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.zeta"),
        mentions: &["material.zeta = 0", "> 0"],
    },
    Bad {
        what: "time ratio above 1",
        toml: "[material]\nlambda = 2\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.lambda"),
        mentions: &["material.lambda = 2", "0 < λ ≤ 1"],
    },
    Bad {
        what: "NaN time ratio",
        toml: "[material]\nlambda = nan\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.lambda"),
        mentions: &["material.lambda = NaN", "finite"],
    },
    Bad {
        what: "bending angle zero",
        toml: "[material]\ntheta_th_over_pi = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.theta_th_over_pi"),
        mentions: &[
            "material.theta_th_over_pi = 0",
            "0 < θ_th/π ≤ 1",
            "units of π",
        ],
    },
    Bad {
        what: "bending angle above π",
        toml: "[material]\ntheta_th_over_pi = 1.5\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("material.theta_th_over_pi"),
        mentions: &["material.theta_th_over_pi = 1.5", "0 < θ_th/π ≤ 1"],
    },
    Bad {
        what: "zero steps per period",
        toml: "[numerics]\nsteps_per_period = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.steps_per_period"),
        mentions: &["numerics.steps_per_period = 0", "> 0"],
    },
    Bad {
        what: "infinite steps per period",
        toml: "[numerics]\nsteps_per_period = inf\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.steps_per_period"),
        mentions: &["numerics.steps_per_period = inf", "finite"],
    },
    Bad {
        what: "negative skin",
        toml: "[numerics]\nskin = -0.1\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.skin"),
        mentions: &["numerics.skin = -0.1", "skin > 0"],
    },
    Bad {
        what: "overlap fraction above 1",
        toml: "[numerics]\nmax_overlap_fraction = 1.5\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.max_overlap_fraction"),
        mentions: &["numerics.max_overlap_fraction = 1.5", "≤ 1"],
    },
    Bad {
        what: "membrane interval zero",
        toml: "[numerics]\nmembrane_interval = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.membrane_interval"),
        mentions: &["numerics.membrane_interval = 0", "1 ≤ membrane_interval"],
    },
    Bad {
        what: "membrane interval beyond u32",
        toml: "[numerics]\nmembrane_interval = 5000000000\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.membrane_interval"),
        mentions: &["numerics.membrane_interval = 5000000000"],
    },
    Bad {
        what: "zero force tolerance",
        toml: "[numerics.relaxation]\nforce_tolerance = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.force_tolerance"),
        mentions: &["numerics.relaxation.force_tolerance = 0"],
    },
    Bad {
        what: "negative kinetic tolerance",
        toml: "[numerics.relaxation]\nkinetic_tolerance = -1e-6\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.kinetic_tolerance"),
        mentions: &["numerics.relaxation.kinetic_tolerance = -0.000001"],
    },
    Bad {
        what: "zero stress tolerance",
        toml: "[numerics.relaxation]\nstress_tolerance = 0.0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.stress_tolerance"),
        mentions: &[
            "numerics.relaxation.stress_tolerance = 0",
            "stress_tolerance > 0",
        ],
    },
    Bad {
        what: "infinite stress tolerance",
        toml: "[numerics.relaxation]\nstress_tolerance = inf\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.stress_tolerance"),
        mentions: &["numerics.relaxation.stress_tolerance = inf", "or no key"],
    },
    Bad {
        what: "negative check interval",
        toml: "[numerics.relaxation]\ncheck_interval = -3\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.check_interval"),
        mentions: &["numerics.relaxation.check_interval = -3"],
    },
    Bad {
        what: "zero max time",
        toml: "[numerics.relaxation]\nmax_time = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.max_time"),
        mentions: &["numerics.relaxation.max_time = 0", "t0"],
    },
    Bad {
        what: "NaN strain cap",
        toml: "[numerics.relaxation]\nstrain_cap = nan\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("numerics.relaxation.strain_cap"),
        mentions: &["numerics.relaxation.strain_cap = NaN"],
    },
    Bad {
        what: "zero ramp time",
        toml: "[[stages]]\nkind = \"isotropic\"\npressure = 1\nramp_time = 0\n",
        expect: Expect::Problem("stages[0].ramp_time"),
        mentions: &["stages[0].ramp_time = 0", "ramp_time > 0"],
    },
    Bad {
        what: "stress above 1 % of k_n",
        toml: "[[stages]]\nkind = \"isotropic\"\npressure = 1.0\n[[stages]]\nkind = \"axial\"\nsigma1 = 3.2\n",
        expect: Expect::Problem("stages[1].sigma1"),
        mentions: &[
            "stages[1].sigma1 = 3.2 MPa is 2.0 % of k_n = 160 MPa",
            "allow_large_overlap",
            "Sec. II C",
        ],
    },
    Bad {
        what: "lateral stress above 1 % of a custom k_n",
        toml: "[material]\nk_n = 10\n[[stages]]\nkind = \"lateral\"\nsigma3 = 0.2\n",
        expect: Expect::Problem("stages[0].sigma3"),
        mentions: &["stages[0].sigma3 = 0.2 MPa is 2.0 % of k_n = 10 MPa"],
    },
    Bad {
        what: "negative stress",
        toml: "[[stages]]\nkind = \"isotropic\"\npressure = -1\n",
        expect: Expect::Problem("stages[0].pressure"),
        mentions: &["stages[0].pressure = -1 MPa", "tension is not supported"],
    },
    Bad {
        what: "negative lateral stress in a stress stage",
        toml: "[[stages]]\nkind = \"stress\"\nsigma1 = 1\nsigma3 = -0.5\n",
        expect: Expect::Problem("stages[0].sigma3"),
        mentions: &["stages[0].sigma3 = -0.5 MPa", "tension"],
    },
    Bad {
        what: "NaN stress",
        toml: "[[stages]]\nkind = \"axial\"\nsigma1 = nan\n",
        expect: Expect::Problem("stages[0].sigma1"),
        mentions: &["stages[0].sigma1 = NaN MPa", "finite"],
    },
    Bad {
        what: "empty stage name",
        toml: "[[stages]]\nkind = \"relax\"\nname = \" \"\n",
        expect: Expect::Problem("stages[0].name"),
        mentions: &["stages[0].name = \" \"", "non-empty"],
    },
    Bad {
        what: "duplicate stage names",
        toml: "[[stages]]\nkind = \"relax\"\nname = \"hold\"\n[[stages]]\nkind = \"relax\"\nname = \"hold\"\n",
        expect: Expect::Problem("stages[1].name"),
        mentions: &["stages[1].name = \"hold\"", "no other stage"],
    },
    Bad {
        what: "no cells along x",
        toml: "[sample]\nnx = 0\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("sample.nx"),
        mentions: &["sample.nx = 0: allowed nx ≥ 1"],
    },
    Bad {
        what: "negative cells along y",
        toml: "[sample]\nny = -2\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("sample.ny"),
        mentions: &["sample.ny = -2: allowed ny ≥ 1"],
    },
    Bad {
        what: "too many cells",
        toml: "[sample]\nnx = 3000\nny = 3000\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("sample.nx · sample.ny"),
        mentions: &["9000000 cells", "4000000"],
    },
    Bad {
        what: "negative seed",
        toml: "[sample]\nseed = -1\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("sample.seed"),
        mentions: &["sample.seed = -1"],
    },
    Bad {
        what: "empty output path",
        toml: "[output]\npath = \"\"\n[[stages]]\nkind = \"relax\"\n",
        expect: Expect::Problem("output.path"),
        mentions: &["output.path = \"\""],
    },
];

#[test]
fn every_bad_scene_is_refused_with_a_message_naming_the_key() {
    parse(MINIMAL).expect("the base every case departs from is valid");
    let mut failures = Vec::new();
    for bad in BAD {
        let result = parse(bad.toml);
        let message = match (&result, bad.expect) {
            (Err(err @ SceneError::Parse { origin, message }), Expect::Parse) => {
                assert_eq!(origin, "<string>");
                assert!(err.to_string().contains(message.as_str()));
                err.to_string()
            }
            (Err(err @ SceneError::Invalid { problems, .. }), Expect::Problem(key)) => {
                if problems.len() != 1 || problems[0].key != key {
                    failures.push(format!(
                        "{}: expected one problem with key {key}, got {problems:?}",
                        bad.what
                    ));
                }
                err.to_string()
            }
            (other, expect) => {
                failures.push(format!("{}: expected {expect:?}, got {other:?}", bad.what));
                continue;
            }
        };
        for needle in bad.mentions {
            if !message.contains(needle) {
                failures.push(format!(
                    "{}: message lacks {needle:?}:\n{message}",
                    bad.what
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn every_problem_of_a_file_is_reported() {
    let text = "[sample]\nnx = 0\nseed = -4\n\
                [material]\nk_n = -5\nmu = -0.1\ntheta_th_over_pi = 1.5\n\
                [numerics]\nskin = 0\nmembrane_interval = 0\n\
                [numerics.relaxation]\nmax_time = -1\n\
                [[stages]]\nkind = \"isotropic\"\npressure = -1\nramp_time = 0\n\
                [[stages]]\nkind = \"axial\"\nsigma1 = nan\n";
    let found = problems(text);
    let keys: Vec<&str> = found.iter().map(|p| p.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "sample.nx",
            "sample.seed",
            "material.k_n",
            "material.mu",
            "material.theta_th_over_pi",
            "numerics.skin",
            "numerics.membrane_interval",
            "numerics.relaxation.max_time",
            "stages[0].pressure",
            "stages[0].ramp_time",
            "stages[1].sigma1",
        ]
    );
    let message = parse(text).expect_err("invalid").to_string();
    assert!(
        message.starts_with("scene <string> is invalid:"),
        "{message}"
    );
    for problem in &found {
        assert!(message.contains(&format!("\n  - {problem}")), "{message}");
    }
}

#[test]
fn stage_errors_name_the_stage_and_where_its_table_starts() {
    let text = "[[stages]]\nkind = \"isotropic\"\npressure = 1\n\n\
                [[stages]]\nkind = \"axial\"\nsigma1 = true\n\n\
                [[stages]]\nkind = \"relax\"\n\n\
                [[stages]]\nkind = \"lateral\"\nsigma1 = 2\n";
    let message = parse(text).expect_err("bad stages").to_string();
    // Every bad stage is reported, one line each, and the good ones are not.
    assert!(
        message.contains(
            "stages[1] (the table at line 5, column 1): `sigma1`: invalid type: boolean `true`, expected f64"
        ),
        "{message}"
    );
    assert!(
        message.contains("stages[3] (the table at line 12, column 1): unknown field `sigma1`"),
        "{message}"
    );
    assert!(
        !message.contains("stages[0]") && !message.contains("stages[2]"),
        "{message}"
    );

    // Inline tables are located too.
    let inline = "stages = [{ kind = \"relax\" }, { kind = \"axial\", sigma1 = \"x\" }]\n";
    let message = parse(inline).expect_err("bad stage").to_string();
    assert!(
        message.contains("stages[1] (the table at line 1, column 31)"),
        "{message}"
    );
}

// ---------------------------------------------------------------------------------------------
// Files

#[test]
fn missing_file_names_the_path() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("no-such-scene.toml");
    let err = Scene::from_path(&path).expect_err("missing");
    assert!(matches!(err, SceneError::Io { .. }), "{err:?}");
    let message = err.to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
    assert!(message.contains("cannot read scene file"), "{message}");
    // The reason is the source, shown once by a chain printer such as anyhow's `{:#}`.
    let source = std::error::Error::source(&err).expect("the I/O error is the source");
    let io = source
        .downcast_ref::<std::io::Error>()
        .expect("an io::Error");
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert!(!message.contains(&source.to_string()), "{message}");
}

#[test]
fn a_directory_is_not_a_scene() {
    let dir = tempfile::tempdir().expect("temp dir");
    let err = Scene::from_path(dir.path()).expect_err("a directory");
    assert!(matches!(err, SceneError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains(&dir.path().display().to_string()));
}

#[test]
fn empty_files_name_the_path() {
    let dir = tempfile::tempdir().expect("temp dir");
    for (name, content) in [("zero.toml", ""), ("blank.toml", "  \n\t\n\r\n")] {
        let path = dir.path().join(name);
        std::fs::write(&path, content).expect("write");
        let err = Scene::from_path(&path).expect_err("empty");
        match &err {
            SceneError::Empty { path: reported } => assert_eq!(reported, &path),
            other => panic!("{name}: expected Empty, got {other:?}"),
        }
        let message = err.to_string();
        assert!(message.contains(&path.display().to_string()), "{message}");
        assert!(message.contains("empty"), "{message}");
    }
    assert!(matches!(parse(""), Err(SceneError::Empty { .. })));
}

#[test]
fn invalid_utf8_is_an_io_error_naming_the_path() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("latin1.toml");
    std::fs::write(
        &path,
        b"[[stages]]\nkind = \"relax\"\nname = \"\xe9t\xe9\"\n",
    )
    .expect("write");
    let err = Scene::from_path(&path).expect_err("not UTF-8");
    assert!(matches!(err, SceneError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains(&path.display().to_string()));
}

// ---------------------------------------------------------------------------------------------
// No input makes the reader panic, and whatever it accepts keeps the invariants.

fn assert_invariants(scene: &Scene) {
    let m = &scene.material;
    assert!(m.k_n_mpa.is_finite() && m.k_n_mpa > 0.0);
    assert!(m.gamma.is_finite() && m.gamma >= 0.0);
    assert!(m.mu.is_finite() && m.mu >= 0.0);
    assert!(m.zeta.is_finite() && m.zeta > 0.0);
    assert!(m.lambda > 0.0 && m.lambda <= 1.0);
    assert!(m.theta_th > 0.0 && m.theta_th <= PI);
    let n = &scene.numerics;
    assert!(n.steps_per_period.is_finite() && n.steps_per_period > 0.0);
    assert!(n.skin.is_finite() && n.skin > 0.0);
    assert!(n.max_overlap_fraction > 0.0 && n.max_overlap_fraction <= 1.0);
    assert!(n.membrane_interval >= 1 && n.relaxation.check_interval >= 1);
    assert!(!scene.stages.is_empty());
    for (sigma1, sigma3) in scene.stage_targets() {
        for s in [sigma1, sigma3] {
            assert!(s.is_finite() && s >= 0.0);
            assert!(m.allow_large_overlap || s <= 0.01);
            assert!(
                s == 0.0 || s >= polypack::scene::MIN_STRESS_OVER_K_N,
                "σ/k_n = {s}"
            );
        }
    }
    for stage in &scene.stages {
        match stage.kind {
            StageKind::Relax => assert_eq!(stage.ramp_time, 0.0),
            _ => assert!(stage.ramp_time.is_finite() && stage.ramp_time > 0.0),
        }
    }
}

fn any_real() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        -10.0..10.0f64,
        any::<f64>(),
    ]
}

/// Writes a float the way TOML spells it.
fn toml_real(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{x:?}")
    }
}

proptest! {
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC*") {
        let _ = parse(&text);
    }

    #[test]
    fn arbitrary_numbers_never_panic_and_accepted_scenes_keep_the_invariants(
        k_n in any_real(), mu in any_real(), lambda in any_real(), theta in any_real(),
        skin in any_real(), fraction in any_real(), pressure in any_real(), sigma1 in any_real(),
        ramp in any_real(), nx in any::<i64>(), interval in any::<i64>(), large in any::<bool>(),
    ) {
        let text = format!(
            "[sample]\nnx = {nx}\n[material]\nk_n = {}\nmu = {}\nlambda = {}\n\
             theta_th_over_pi = {}\nallow_large_overlap = {large}\n\
             [numerics]\nskin = {}\nmax_overlap_fraction = {}\nmembrane_interval = {interval}\n\
             [[stages]]\nkind = \"isotropic\"\npressure = {}\nramp_time = {}\n\
             [[stages]]\nkind = \"axial\"\nsigma1 = {}\n",
            toml_real(k_n), toml_real(mu), toml_real(lambda), toml_real(theta),
            toml_real(skin), toml_real(fraction), toml_real(pressure), toml_real(ramp),
            toml_real(sigma1),
        );
        match parse(&text) {
            Ok(scene) => assert_invariants(&scene),
            Err(SceneError::Invalid { problems, .. }) => prop_assert!(!problems.is_empty()),
            Err(other) => prop_assert!(false, "numbers gave a non-validation error: {other}\n{text}"),
        }
    }
}

#[test]
fn recording_policies_are_parsed_and_checked() {
    use polypack::scene::TopicPolicy;
    let ok = Scene::from_toml_str(
        "[recording]\nparticles = \"every step\"\ncontacts = \"every 20 steps\"\nmembrane = \"off\"\nstate = \"every 5\"\n[[stages]]\nkind = \"relax\"\n",
        "<test>",
    )
    .unwrap();
    assert_eq!(ok.recording.particles, TopicPolicy::Every(1));
    assert_eq!(ok.recording.contacts, TopicPolicy::Every(20));
    assert_eq!(ok.recording.membrane, TopicPolicy::Off);
    assert_eq!(ok.recording.state, TopicPolicy::Every(5));
    assert_eq!(ok.recording.checkpoint, TopicPolicy::Relaxed);
    let bad = Scene::from_toml_str(
        "[recording]\nparticles = \"sometimes\"\ncheckpoint = \"every 10 steps\"\n[[stages]]\nkind = \"relax\"\n",
        "<test>",
    )
    .unwrap_err()
    .to_string();
    assert!(
        bad.contains("recording.particles") && bad.contains("sometimes"),
        "{bad}"
    );
    assert!(bad.contains("recording.checkpoint"), "{bad}");
}

#[test]
fn recording_compression_chunks_buffer_and_drops_are_parsed_and_checked() {
    use polypack::record::Compression;
    let default = parse(MINIMAL).expect("valid").recording;
    assert_eq!(default.compression, Compression::DEFAULT);
    assert_eq!((default.chunk_kib, default.buffer_mib), (1024, 256));
    assert!(default.drop_when_behind.is_empty(), "lossless by default");
    assert!(default.direct_io, "past the page cache by default");

    let ok = parse(
        "[recording]\ncompression = \"zstd -3\"\nchunk_kib = 256\nbuffer_mib = 1\n\
         drop_when_behind = [\"contacts\", \"/particles\", \"contacts\"]\ndirect_io = false\n\
         [[stages]]\nkind = \"relax\"\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ok.recording.compression, Compression::Zstd { level: -3 });
    assert_eq!((ok.recording.chunk_kib, ok.recording.buffer_mib), (256, 1));
    assert_eq!(ok.recording.drop_when_behind, ["contacts", "particles"]);
    assert!(!ok.recording.direct_io);
    assert!(!polypack::protocol::capture::writer_options(&ok.recording).direct_io);
    // The resolved configuration keeps every recording key and reads back the same.
    let again = parse(&ok.resolved_toml()).expect("the resolved scene");
    assert_eq!(again.recording, ok.recording);
    for (text, want) in [
        ("zstd", Compression::Zstd { level: 3 }),
        ("zstd 22", Compression::Zstd { level: 22 }),
        ("lz4", Compression::Lz4),
        ("none", Compression::None),
    ] {
        let scene = parse(&format!(
            "[recording]\ncompression = \"{text}\"\n[[stages]]\nkind = \"relax\"\n"
        ))
        .unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(scene.recording.compression, want, "{text}");
    }

    let bad = |body: &str| -> Vec<String> {
        problems(&format!(
            "[recording]\n{body}\n[[stages]]\nkind = \"relax\"\n"
        ))
        .iter()
        .map(|p| p.to_string())
        .collect()
    };
    for level in ["zstd 0", "zstd 23", "zstd -8", "gzip", "zstd fast"] {
        let p = bad(&format!("compression = \"{level}\""));
        assert!(
            p.len() == 1
                && p[0].starts_with("recording.compression")
                && p[0].contains(level)
                && p[0].contains("-7 ≤ N ≤ 22")
                && p[0].contains("\"lz4\""),
            "{level}: {p:?}"
        );
    }
    for (body, key, range) in [
        (
            "chunk_kib = 8",
            "recording.chunk_kib = 8",
            "16 ≤ chunk_kib ≤ 65536",
        ),
        (
            "chunk_kib = -1",
            "recording.chunk_kib = -1",
            "16 ≤ chunk_kib ≤ 65536",
        ),
        (
            "buffer_mib = 0",
            "recording.buffer_mib = 0",
            "1 ≤ buffer_mib ≤ 65536",
        ),
        (
            "buffer_mib = 100000",
            "recording.buffer_mib = 100000",
            "(MiB)",
        ),
        (
            "chunk_kib = 4096\nbuffer_mib = 8",
            "recording.buffer_mib = 8",
            "at least 4 chunks of recording.chunk_kib = 4096",
        ),
        (
            "drop_when_behind = [\"events\"]",
            "recording.drop_when_behind = \"events\"",
            "\"particles\", \"contacts\", \"membrane\", \"state\"",
        ),
    ] {
        let p = bad(body);
        assert!(
            p.len() == 1 && p[0].starts_with(key) && p[0].contains(range),
            "{body}: {p:?}"
        );
    }
    // A list is required: a bare string is a parse error that names the key.
    let err = parse("[recording]\ndrop_when_behind = \"contacts\"\n[[stages]]\nkind = \"relax\"\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("drop_when_behind"), "{err}");
    let err = parse("[recording]\ndirect_io = \"yes\"\n[[stages]]\nkind = \"relax\"\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("direct_io") && err.contains("bool"), "{err}");
}
