//! The stability matrix of issue 8 (src/stability, docs/stability.md): every cell small enough
//! for CI runs here and must either reach an equilibrium whose invariants hold (every number
//! finite, Love stress = applied stress within what the relaxation criterion guarantees, the
//! energy ledger balanced) or stop with a clear message and a cleanly closed recording — and,
//! where physics makes it clear, the expected one of the two. The larger cells run from
//! `polypack stability`.

use std::sync::OnceLock;

use polypack::stability::{self, Case, DtLimit, Expect, Outcome, limit};

fn case(name: &str) -> Case {
    stability::parameter_cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

/// Runs `case` into a temporary directory and asserts an allowed outcome, the expected one.
fn check(case: &Case) -> Outcome {
    assert!(case.ci, "{} is not small enough for CI", case.name);
    let dir = tempfile::tempdir().expect("a temporary directory");
    let r = stability::run_case(case, dir.path());
    eprintln!(
        "{}: {} in {:.2} s, {} steps: {}",
        case.name,
        r.outcome.label(),
        r.wall.as_secs_f64(),
        r.steps,
        stability::report::detail(&r.outcome)
    );
    assert!(
        r.outcome.allowed(),
        "{}: neither a checked equilibrium nor a clean stop: {:?}",
        case.name,
        r.outcome
    );
    assert!(
        r.outcome.matches(case.expect),
        "{}: expected {} ({}), got {:?}",
        case.name,
        case.expect.label(),
        case.why,
        r.outcome
    );
    r.outcome
}

macro_rules! cells {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                check(&case($name));
            }
        )*
        /// The cells above are every CI cell of the list, so a cell added to the list is run.
        const CELLS: &[&str] = &[$($name),*];
    };
}

cells! {
    base => "base",
    gamma_0 => "gamma=0",
    gamma_10 => "gamma=10",
    gamma_10_with_small_steps => "gamma=10-steps=320",
    gamma_100 => "gamma=100",
    mu_0 => "mu=0",
    mu_10 => "mu=10",
    zeta_small => "zeta=0.01",
    zeta_3 => "zeta=3",
    zeta_30 => "zeta=30",
    lambda_1 => "lambda=1",
    lambda_0_05 => "lambda=0.05",
    lambda_out_of_range => "lambda=2",
    lambda_1e_4 => "lambda=1e-4",
    sigma_1e_5 => "sigma=1e-5",
    sigma_1e_2 => "sigma=1e-2",
    sigma_out_of_range => "sigma=2e-2",
    sigma_5e_2_allowed => "sigma=5e-2-allowed",
    theta_pi_16 => "theta=pi/16",
    theta_pi => "theta=pi",
    shape_0_25 => "shape=0.25",
    shape_4 => "shape=4",
    granularity_1_3 => "granularity=1/3",
}

#[test]
fn every_ci_cell_is_a_test_and_the_large_ones_are_not() {
    let ci: Vec<String> = stability::parameter_cases()
        .into_iter()
        .filter(|c| c.ci)
        .map(|c| c.name)
        .collect();
    assert_eq!(ci, CELLS, "the CI cells and the tests differ");
    for big in [
        "paper-10x10",
        "lambda=1e-5",
        "granularity=1/20",
        "granularity=1/50",
    ] {
        assert!(!case(big).ci, "{big} is meant for the report only");
    }
}

#[test]
fn a_stop_says_where_and_why() {
    assert!(stability::run::message_is_clear(
        "stage 0 (isotropic): step 7 (t = 2.8e-4): energy grew by 1e-9 …; likely cause: the time \
         step is too large"
    )
    .is_ok());
    assert!(stability::run::message_is_clear("energy grew").is_err());
    assert!(stability::run::message_is_clear("stage 1 (axial)").is_err());
}

/// The measured limits, once for the whole file (the trials are short: 10 each).
fn limits() -> &'static [DtLimit] {
    static LIMITS: OnceLock<Vec<DtLimit>> = OnceLock::new();
    LIMITS.get_or_init(|| {
        ["gear5", "verlet"]
            .into_iter()
            .map(|i| {
                let l = limit::measure(i, 0.5, 20.0, 0.02, |_, _| {}).expect("a bracket");
                eprintln!(
                    "{i}: stable at {:.3}, stopped at {:.3} steps per period (dt = {:.3e}); \
                     m_min {:.3}; ω dt at the limit for k_eff = 2: {:.2}; k_eff if ω dt = 2: {:.1}",
                    l.stable,
                    l.unstable,
                    l.dt(),
                    l.m_min,
                    l.omega_dt(2.0),
                    l.k_eff_if_verlet()
                );
                l
            })
            .collect()
    })
}

#[test]
fn the_measured_dt_limits_are_below_the_default_and_gear_needs_more_steps() {
    for l in limits() {
        assert!(l.stable / l.unstable <= 1.02 + 1e-12);
        assert!(
            l.stable < 20.0,
            "{}: limit {:.3} steps per period, above the default 20",
            l.integrator,
            l.stable
        );
        // The stiffest mode is stiffer than one particle between two springs: Verlet's limit
        // ω dt = 2 would then be at √(2/m_min)/2 steps per period.
        assert!(l.stable > limit::verlet_estimate(2.0, l.m_min));
    }
    let (gear, verlet) = (&limits()[0], &limits()[1]);
    // Gear's predictor–corrector tolerates a smaller ω dt than Verlet's 2.
    assert!(gear.stable > verlet.stable, "{gear:?} vs {verlet:?}");
}

/// `dynamics::stable_steps_per_period` is what the engine's error messages recommend and what
/// `polypack calibrate` starts from: it must be above both measured limits. (It was 2√(2/m_min)
/// = 4.13 on the 5 × 5 base case, below Gear5's measured 4.73; now (10/3)√(2/m_min) = 6.9.)
#[test]
fn the_engines_recommendation_is_above_the_measured_limits() {
    for l in limits() {
        let recommended = limit::engine_estimate(l.m_min);
        assert!(
            l.stable < recommended,
            "{}: limit {:.3} steps per period, recommendation {recommended:.3}",
            l.integrator,
            l.stable
        );
    }
}

fn dt_cell(integrator: &str, factor: &str) {
    let l = limits()
        .iter()
        .find(|l| l.integrator == integrator)
        .expect("both integrators");
    let cell = stability::dt_cases(l.integrator, l.steps_min())
        .into_iter()
        .find(|c| c.name == format!("dt={factor}-{integrator}"))
        .expect("the cell");
    let outcome = check(&cell);
    if cell.expect == Expect::Stopped {
        let Outcome::Stopped { message } = outcome else {
            unreachable!("checked above")
        };
        assert!(message.contains("steps_per_period"), "no remedy: {message}");
    }
}

#[test]
fn dt_half_the_limit_reaches_equilibrium_gear5() {
    dt_cell("gear5", "0.5x");
}
#[test]
fn dt_at_the_limit_gear5() {
    dt_cell("gear5", "1x");
}
#[test]
fn dt_twice_the_limit_stops_gear5() {
    dt_cell("gear5", "2x");
}
#[test]
fn dt_half_the_limit_reaches_equilibrium_verlet() {
    dt_cell("verlet", "0.5x");
}
#[test]
fn dt_at_the_limit_verlet() {
    dt_cell("verlet", "1x");
}
#[test]
fn dt_twice_the_limit_stops_verlet() {
    dt_cell("verlet", "2x");
}
