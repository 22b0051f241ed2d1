//! The cases of the stability matrix: one Table I parameter (or the sample's shape, the stress
//! level or the time step) at an extreme, everything else at the base case.

use crate::math::Real;

/// A stress-controlled biaxial run, written out as a scene (see scenes/README.md for the keys).
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    pub nx: u32,
    pub ny: u32,
    pub seed: u64,
    /// MPa.
    pub k_n: Real,
    pub gamma: Real,
    pub mu: Real,
    pub zeta: Real,
    pub lambda: Real,
    pub theta_th_over_pi: Real,
    pub allow_large_overlap: bool,
    pub integrator: &'static str,
    pub steps_per_period: Real,
    /// Relaxation time limit per stage, t0.
    pub max_time: Real,
    /// Isotropic compression to σ3 (MPa), then axial loading to σ1 ≥ σ3 (skipped when equal).
    pub sigma3: Real,
    pub sigma1: Real,
    /// Ramp of each stage, t0.
    pub ramp_time: Real,
}

impl Spec {
    /// The base of the CI cells: a 5 × 5 sample of seed 1 with Table I's material, compressed
    /// to σ3 = 0.5 MPa and loaded axially to σ1 = 0.75 MPa (q = 0.2 p, well below failure),
    /// ramps of 0.2 t0 and at most 2 t0 of relaxation per stage.
    pub fn ci() -> Spec {
        Spec {
            nx: 5,
            ny: 5,
            seed: 1,
            k_n: 160.0,
            gamma: 0.1,
            mu: 0.25,
            zeta: 0.33,
            lambda: 8e-4,
            theta_th_over_pi: 0.25,
            allow_large_overlap: false,
            integrator: "gear5",
            steps_per_period: 20.0,
            max_time: 2.0,
            sigma3: 0.5,
            sigma1: 0.75,
            ramp_time: 0.2,
        }
    }

    /// The paper's setting: the 10 × 10 sample, ramps of 1 t0 and the default relaxation limit
    /// of 10 t0.
    pub fn paper() -> Spec {
        Spec {
            nx: 10,
            ny: 10,
            ramp_time: 1.0,
            max_time: 10.0,
            ..Spec::ci()
        }
    }

    /// The scene's TOML: every key written out, recording policies sparse (particles and
    /// membrane at relaxed states, the sample state every 1000 steps, no contacts, no
    /// checkpoints), so that a case costs its steps and little else.
    pub fn toml(&self) -> String {
        let mut s = format!(
            "[sample]\nnx = {}\nny = {}\nseed = {}\n\n\
             [material]\nk_n = {:?}\ngamma = {:?}\nmu = {:?}\nzeta = {:?}\nlambda = {:?}\n\
             theta_th_over_pi = {:?}\nallow_large_overlap = {}\n\n\
             [numerics]\nintegrator = \"{}\"\nsteps_per_period = {:?}\n\n\
             [numerics.relaxation]\nmax_time = {:?}\n\n\
             [recording]\nparticles = \"relaxed\"\ncontacts = \"off\"\nmembrane = \"relaxed\"\n\
             state = \"every 1000 steps\"\ncheckpoint = \"off\"\n\n\
             [[stages]]\nname = \"isotropic\"\nkind = \"isotropic\"\npressure = {:?}\n\
             ramp_time = {:?}\n",
            self.nx,
            self.ny,
            self.seed,
            self.k_n,
            self.gamma,
            self.mu,
            self.zeta,
            self.lambda,
            self.theta_th_over_pi,
            self.allow_large_overlap,
            self.integrator,
            self.steps_per_period,
            self.max_time,
            self.sigma3,
            self.ramp_time,
        );
        if self.sigma1 > self.sigma3 {
            s.push_str(&format!(
                "\n[[stages]]\nname = \"axial\"\nkind = \"axial\"\nsigma1 = {:?}\nramp_time = {:?}\n",
                self.sigma1, self.ramp_time
            ));
        }
        s
    }

    /// Time steps of the whole run if every stage used its relaxation time limit: the cost
    /// bound that decides what CI can afford.
    pub fn max_steps(&self) -> Real {
        let stages = if self.sigma1 > self.sigma3 { 2.0 } else { 1.0 };
        stages * (self.ramp_time + self.max_time) * self.steps_per_period / self.lambda
    }
}

/// The outcome physics leads one to expect, where it is clear.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expect {
    Equilibrium,
    /// An engine error, a failed or not-relaxed stage, or a refused scene.
    Stopped,
    /// Either allowed outcome.
    Either,
}

impl Expect {
    pub fn label(&self) -> &'static str {
        match self {
            Expect::Equilibrium => "equilibrium",
            Expect::Stopped => "stopped",
            Expect::Either => "either",
        }
    }
}

/// One cell of the matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Unique, file-name safe: `gamma=0`, `dt=2x-verlet`.
    pub name: String,
    /// What is varied, in the paper's symbols.
    pub parameter: &'static str,
    /// Its value here, as written in the table.
    pub value: String,
    pub spec: Spec,
    /// Small enough for CI (`tests/stability_matrix.rs` runs it; `--quick` runs only these).
    pub ci: bool,
    pub expect: Expect,
    /// Why that outcome is expected, or what the case probes.
    pub why: &'static str,
}

/// Cases whose cost bound ([`Spec::max_steps`] times the particles) stays below this run in CI.
const CI_PARTICLE_STEPS: Real = 1.5e7;

fn case(
    name: &str,
    parameter: &'static str,
    value: &str,
    spec: Spec,
    expect: Expect,
    why: &'static str,
) -> Case {
    let ci = spec.max_steps() * (spec.nx * spec.ny) as Real <= CI_PARTICLE_STEPS;
    Case {
        name: name.to_string(),
        parameter,
        value: value.to_string(),
        spec,
        ci,
        expect,
        why,
    }
}

/// The Table I cells (and stress level, shape and granularity), without the time-step cells
/// (those need the measured limit, see [`dt_cases`]).
pub fn parameter_cases() -> Vec<Case> {
    use Expect::*;
    let b = Spec::ci;
    let k_n = b().k_n;
    // σ/k_n = s: σ1 = s k_n, σ3 = σ1/1.5 (q = 0.2 p as in the base case).
    let stress = |s: Real| Spec {
        sigma1: s * k_n,
        sigma3: s * k_n / 1.5,
        ..b()
    };
    vec![
        case(
            "base",
            "Table I",
            "5×5",
            b(),
            Equilibrium,
            "the base case every cell varies",
        ),
        case(
            "paper-10x10",
            "Table I",
            "10×10, ramps 1 t0",
            Spec::paper(),
            Equilibrium,
            "the paper's sample and loading rate",
        ),
        case(
            "gamma=0",
            "γ",
            "0",
            Spec { gamma: 0.0, ..b() },
            Stopped,
            "no viscous damping: elastic waves never decay (only sliding dissipates), so the \
             kinetic energy never falls to 10⁻⁶ of the elastic",
        ),
        case(
            "gamma=10",
            "γ",
            "10",
            Spec { gamma: 10.0, ..b() },
            Stopped,
            "100 × Table I: the dashpots' rate ∝ γ/λ exceeds what 20 steps per period resolve \
             (explicit integration of a stiff damper)",
        ),
        case(
            "gamma=10-steps=320",
            "γ",
            "10, steps_per_period 320",
            Spec {
                gamma: 10.0,
                steps_per_period: 320.0,
                max_time: 0.5,
                ..b()
            },
            Equilibrium,
            "the same dashpots with 16 × the steps: overdamped, relaxes in ≈ λγm",
        ),
        case(
            "gamma=100",
            "γ",
            "100",
            Spec {
                gamma: 100.0,
                ..b()
            },
            Stopped,
            "1000 × Table I: the dashpots' rate is far beyond 20 steps per period",
        ),
        case(
            "mu=0",
            "μ",
            "0",
            Spec { mu: 0.0, ..b() },
            Either,
            "frictionless polygons: q = 0.2 p is carried by interlocking alone",
        ),
        case(
            "mu=10",
            "μ",
            "10",
            Spec { mu: 10.0, ..b() },
            Equilibrium,
            "contacts practically never slide",
        ),
        case(
            "zeta=0.01",
            "ζ",
            "0.01",
            Spec { zeta: 0.01, ..b() },
            Either,
            "soft tangential springs: the packing is weak in shear",
        ),
        case(
            "zeta=3",
            "ζ",
            "3",
            Spec { zeta: 3.0, ..b() },
            Equilibrium,
            "stiff tangential springs: √(1+ζ) ≈ 2 × the highest frequency of Table I",
        ),
        case(
            "zeta=30",
            "ζ",
            "30",
            Spec { zeta: 30.0, ..b() },
            Stopped,
            "√(1+ζ) ≈ 5.6 × the highest frequency: beyond the limit at 20 steps per period",
        ),
        case(
            "lambda=1",
            "λ",
            "1 (largest allowed)",
            Spec {
                lambda: 1.0,
                max_time: 500.0,
                ..b()
            },
            Either,
            "contact time = loading time: the ramp (4 steps) is a shock; the waves decay at a \
             rate ∝ γ/λ = 0.1 per t0, hence a relaxation limit of 500 t0 (10⁴ steps)",
        ),
        case(
            "lambda=0.05",
            "λ",
            "0.05",
            Spec {
                lambda: 0.05,
                max_time: 50.0,
                ..b()
            },
            Equilibrium,
            "60 × Table I: waves decay at a rate ∝ γ/λ = 2 per t0, hence a relaxation limit of \
             50 t0 (2·10⁴ steps)",
        ),
        case(
            "lambda=2",
            "λ",
            "2 (out of range)",
            Spec { lambda: 2.0, ..b() },
            Stopped,
            "refused by the scene's validation (0 < λ ≤ 1)",
        ),
        case(
            "lambda=1e-4",
            "λ",
            "1e-4",
            Spec {
                lambda: 1e-4,
                max_time: 0.5,
                ..b()
            },
            Equilibrium,
            "8 × more steps per t0 than Table I",
        ),
        case(
            "lambda=1e-5",
            "λ",
            "1e-5",
            Spec {
                lambda: 1e-5,
                max_time: 0.5,
                ..b()
            },
            Equilibrium,
            "80 × more steps per t0 than Table I (report only)",
        ),
        case(
            "sigma=1e-5",
            "σ/k_n",
            "1e-5",
            stress(1e-5),
            Equilibrium,
            "overlaps of 10⁻⁵ ℓ0: far above round-off",
        ),
        case(
            "sigma=1e-2",
            "σ/k_n",
            "1e-2",
            stress(1e-2),
            Equilibrium,
            "the paper's upper bound (Sec. II C)",
        ),
        case(
            "sigma=2e-2",
            "σ/k_n",
            "2e-2 (refused)",
            stress(2e-2),
            Stopped,
            "above 1 % of k_n without allow_large_overlap: refused",
        ),
        case(
            "sigma=5e-2-allowed",
            "σ/k_n",
            "5e-2 (allow_large_overlap)",
            Spec {
                allow_large_overlap: true,
                ..stress(5e-2)
            },
            Either,
            "overlaps of several % of a polygon: outside the model's range",
        ),
        case(
            "theta=pi/16",
            "θ_th",
            "π/16",
            Spec {
                theta_th_over_pi: 1.0 / 16.0,
                ..b()
            },
            Equilibrium,
            "a membrane that follows the boundary closely",
        ),
        case(
            "theta=pi",
            "θ_th",
            "π",
            Spec {
                theta_th_over_pi: 1.0,
                ..b()
            },
            Either,
            "the membrane is the convex hull: a particle in a dent of the hull gets no load, \
             and its neighbours, pushed inward, may leave it behind",
        ),
        case(
            "shape=0.25",
            "W0/H0",
            "0.25 (3×12)",
            Spec {
                nx: 3,
                ny: 12,
                ..b()
            },
            Either,
            "a slender column: may buckle under q = 0.2 p",
        ),
        case(
            "shape=4",
            "W0/H0",
            "4 (12×3)",
            Spec {
                nx: 12,
                ny: 3,
                ..b()
            },
            Equilibrium,
            "a flat layer",
        ),
        case(
            "granularity=1/3",
            "ℓ0/H0",
            "1/3 (3×3)",
            Spec {
                nx: 3,
                ny: 3,
                ..b()
            },
            Either,
            "nine particles: a membrane with few particles to hold",
        ),
        case(
            "granularity=1/20",
            "ℓ0/H0",
            "1/20 (20×20)",
            Spec {
                nx: 20,
                ny: 20,
                ..b()
            },
            Equilibrium,
            "400 particles (report only)",
        ),
        case(
            "granularity=1/50",
            "ℓ0/H0",
            "1/50 (50×50)",
            Spec {
                nx: 50,
                ny: 50,
                ..b()
            },
            Equilibrium,
            "2500 particles (report only)",
        ),
    ]
}

/// The time-step cells: for each integrator, dt at ½, 1 and 2 times the measured limit
/// `steps_min` (steps per period) of the base case: ½ must reach equilibrium, 2 must stop.
pub fn dt_cases(integrator: &'static str, steps_min: Real) -> Vec<Case> {
    [
        ("0.5x", 0.5, Expect::Equilibrium),
        ("1x", 1.0, Expect::Either),
        ("2x", 2.0, Expect::Stopped),
    ]
    .into_iter()
    .map(|(label, factor, expect)| {
        case(
            &format!("dt={label}-{integrator}"),
            "dt",
            &format!(
                "{factor} × limit ({integrator}, {:.3} steps/λ)",
                steps_min / factor
            ),
            Spec {
                integrator,
                steps_per_period: steps_min / factor,
                ..Spec::ci()
            },
            expect,
            match expect {
                Expect::Equilibrium => "half the measured limit",
                Expect::Stopped => "twice the measured limit: the step is unstable",
                Expect::Either => "at the measured limit",
            },
        )
    })
    .collect()
}
