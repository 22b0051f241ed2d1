//! Steps per second and particle-steps per second for dense packings (the Voronoi tiling
//! compressed by 0.1 %, every neighbour in contact, held by the membrane at σ/k_n = 10⁻³) of
//! 10 × 10, 32 × 32, 100 × 100 and 316 × 316 polygons (10² to 10⁵), with 1 and 2 threads, for
//! each integrator, and where the time of a step goes.
//!
//! The membrane is rebuilt every 200 steps, the scenes' default (`STEP_MEMBRANE_INTERVAL=n` sets
//! another interval). `STEP_ORDER=morton` or `random` stores the particles in Morton order or
//! shuffled instead of the sample's order (its lattice cells, row by row): what the memory order
//! is worth.
//!
//! `STEP_REPEAT=r` measures r segments of each configuration instead of one, alternating the
//! 1-thread and the 2-thread engine segment by segment, and prints the medians and the median
//! of the r paired speed-ups (on a shared host single runs scatter by ± 30–60 %; segments a
//! fraction of a second apart share most of it).
//!
//! The shares are those of `StepTimings`' phases: vertices (prediction, world vertices and the
//! neighbour list's test), neighbours (rebuilds), contacts (with the membrane's loads beside
//! them), accumulation (the overlap check), membrane (the loads' powers and order), integration
//! (force sums and correction with the contacts' energies beside them, then the checks).
//!
//! Run with `cargo bench --bench step`. Prints a table (criterion is not used: one measurement
//! per configuration is a few hundred steps of a state that must not drift far from dense).

use std::time::Instant;

use polypack::dynamics::{Engine, EngineConfig, IntegratorKind, Particles, StepTimings};
use polypack::math::{Point, Real};
use polypack::protocol::MembraneLoading;
use polypack::sample::{Sample, SampleSpec};

fn dense(n: u32) -> Particles {
    let sample = Sample::generate(&SampleSpec {
        nx: n,
        ny: n,
        seed: 1,
    })
    .expect("a sample");
    let sampled = Particles::from_sample(&sample);
    // STEP_ORDER=random|morton stores the particles in another order than the sample's (its
    // lattice cells row by row), to measure what memory order costs.
    let mut order: Vec<usize> = (0..sampled.len()).collect();
    match std::env::var("STEP_ORDER").as_deref() {
        Ok("random") => {
            use rand::{SeedableRng, seq::SliceRandom};
            order.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
        }
        Ok("morton") => order.sort_by_key(|&k| morton(&sampled.position[k])),
        _ => {}
    }
    let mut p = Particles::new();
    for &k in &order {
        p.push(sampled.shape[k].clone(), sampled.position[k], 0.0);
    }
    let c = Point::new(n as Real / 2.0, n as Real / 2.0);
    for x in &mut p.position {
        *x = c + (*x - c) * 0.999;
    }
    p
}

/// The Morton (Z-order) key of a point, on cells of 1/4 ℓ0.
fn morton(x: &Point) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = v as u64;
        v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
        v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        (v | (v << 1)) & 0x5555_5555_5555_5555
    }
    spread((4.0 * x.x).max(0.0) as u32) | (spread((4.0 * x.y).max(0.0) as u32) << 1)
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument selects sizes ("10", "32", "100").
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    // The scenes' default `numerics.membrane_interval`; before 2026-12-17 the bench rebuilt the
    // membrane every 10 steps (`STEP_MEMBRANE_INTERVAL=10` gives that).
    let membrane_interval: u32 = std::env::var("STEP_MEMBRANE_INTERVAL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    // STEP_REPEAT=r measures r segments per configuration, alternating 1 and 2 threads, and
    // prints the medians and the median two-thread speed-up of the paired segments.
    let repeat: usize = std::env::var("STEP_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1)
        .max(1);
    println!(
        "{:>5} {:>7} {:>7} {:>9} {:>12} {:>16} {:>9} | share of step: vertices, neighbours, contacts, accumulation, membrane, integration",
        "n", "integr", "threads", "contacts", "steps/s", "particle-steps/s", "per core"
    );
    for side in [10u32, 32, 100, 316] {
        if !filter.is_empty() && !filter.iter().any(|f| f == &side.to_string()) {
            continue;
        }
        for integrator in IntegratorKind::ALL {
            // One engine per thread count, stepped in alternating segments: both follow the same
            // trajectory (the engine is bit-identical for any thread count), so segment r of
            // one does the same work as segment r of the other, a fraction of a second apart.
            let mut runs: Vec<Measured> = [1usize, 2]
                .into_iter()
                .map(|threads| Measured::new(side, integrator, threads, membrane_interval))
                .collect();
            let steps = (200_000 / (side * side) as u64).clamp(20, 2000);
            for _ in 0..repeat {
                for run in &mut runs {
                    run.segment(steps);
                }
            }
            for run in &runs {
                run.print(side);
            }
            if repeat > 1 {
                let ratios: Vec<f64> = runs[1]
                    .rates
                    .iter()
                    .zip(&runs[0].rates)
                    .map(|(two, one)| two / one)
                    .collect();
                println!(
                    "{:>5} {:>7}  2 threads / 1, median of {} paired segments: {:.3} (range {:.2}–{:.2})",
                    side * side,
                    integrator.name(),
                    repeat,
                    median(&ratios),
                    ratios.iter().cloned().fold(f64::INFINITY, f64::min),
                    ratios.iter().cloned().fold(0.0, f64::max),
                );
            }
        }
    }
}

/// One engine on its own pool and what its measured segments gave.
struct Measured {
    pool: rayon::ThreadPool,
    engine: Engine,
    membrane: MembraneLoading,
    threads: usize,
    integrator: IntegratorKind,
    /// Steps per second of each segment.
    rates: Vec<f64>,
    base: StepTimings,
}

impl Measured {
    fn new(side: u32, integrator: IntegratorKind, threads: usize, membrane_interval: u32) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        let config = EngineConfig {
            integrator,
            ..EngineConfig::default()
        };
        let mut engine = Engine::new(dense(side), config);
        let mut membrane = MembraneLoading::new(0.25 * std::f64::consts::PI, membrane_interval);
        membrane.s1 = 1e-3;
        membrane.s3 = 1e-3;
        pool.install(|| engine.run(5, &mut membrane).expect("warm-up"));
        let base = *engine.timings();
        Measured {
            pool,
            engine,
            membrane,
            threads,
            integrator,
            rates: Vec::new(),
            base,
        }
    }

    fn segment(&mut self, steps: u64) {
        let (engine, membrane) = (&mut self.engine, &mut self.membrane);
        let wall = self.pool.install(|| {
            let start = Instant::now();
            engine.run(steps, membrane).expect("a stable run");
            start.elapsed().as_secs_f64()
        });
        self.rates.push(steps as f64 / wall);
    }

    fn print(&self, side: u32) {
        let t = self.engine.timings();
        let base = &self.base;
        let parts = [
            t.world_vertices - base.world_vertices,
            t.neighbour_search - base.neighbour_search,
            t.contacts - base.contacts,
            t.accumulation - base.accumulation,
            t.external_loads - base.external_loads,
            t.integration - base.integration,
        ];
        let total: f64 = parts.iter().map(|d| d.as_secs_f64()).sum();
        let shares: Vec<String> = parts
            .iter()
            .map(|d| format!("{:.0}%", 100.0 * d.as_secs_f64() / total))
            .collect();
        let sps = median(&self.rates);
        let n = (side * side) as f64;
        println!(
            "{:>5} {:>7} {:>7} {:>9} {:>12.0} {:>16.3e} {:>9.3e} | {}",
            side * side,
            self.integrator.name(),
            self.threads,
            self.engine.contacts().len(),
            sps,
            sps * n,
            sps * n / self.threads as f64,
            shares.join(", ")
        );
    }
}

/// The median of `values` (the mean of the middle two for an even count).
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}
