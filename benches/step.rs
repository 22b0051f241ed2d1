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
//! Run with `cargo bench --bench step`. Prints a table (criterion is not used: one measurement
//! per configuration is a few hundred steps of a state that must not drift far from dense).

use std::time::Instant;

use polypack::dynamics::{Engine, EngineConfig, IntegratorKind, Particles};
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
    println!(
        "{:>5} {:>7} {:>7} {:>9} {:>12} {:>16} {:>9} | share of step: vertices, neighbours, contacts, accumulation, membrane, integration",
        "n", "integr", "threads", "contacts", "steps/s", "particle-steps/s", "per core"
    );
    for side in [10u32, 32, 100, 316] {
        if !filter.is_empty() && !filter.iter().any(|f| f == &side.to_string()) {
            continue;
        }
        for integrator in IntegratorKind::ALL {
            for threads in [1usize, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("a pool");
                pool.install(|| {
                    let config = EngineConfig {
                        integrator,
                        ..EngineConfig::default()
                    };
                    let mut e = Engine::new(dense(side), config);
                    let mut membrane =
                        MembraneLoading::new(0.25 * std::f64::consts::PI, membrane_interval);
                    membrane.s1 = 1e-3;
                    membrane.s3 = 1e-3;
                    e.run(5, &mut membrane).expect("warm-up");
                    let base = *e.timings();
                    let steps = (200_000 / (side * side) as u64).clamp(20, 2000);
                    let start = Instant::now();
                    e.run(steps, &mut membrane).expect("a stable run");
                    let wall = start.elapsed().as_secs_f64();
                    let t = e.timings();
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
                    let sps = steps as f64 / wall;
                    let n = (side * side) as f64;
                    println!(
                        "{:>5} {:>7} {:>7} {:>9} {:>12.0} {:>16.3e} {:>9.3e} | {}",
                        side * side,
                        integrator.name(),
                        threads,
                        e.contacts().len(),
                        sps,
                        sps * n,
                        sps * n / threads as f64,
                        shares.join(", ")
                    );
                });
            }
        }
    }
}
