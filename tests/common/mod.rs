//! Small builders shared by the integration tests.
#![allow(dead_code)]

use polypack::dynamics::{Engine, EngineConfig, IntegratorKind, Particles};
use polypack::geometry::ConvexPolygon;
use polypack::math::{Point, Real};
use polypack::sample::{Sample, SampleSpec};

/// A w × h rectangle centred on its centroid.
pub fn rectangle(w: Real, h: Real) -> ConvexPolygon {
    let pts = [
        Point::new(-w / 2.0, -h / 2.0),
        Point::new(w / 2.0, -h / 2.0),
        Point::new(w / 2.0, h / 2.0),
        Point::new(-w / 2.0, h / 2.0),
    ];
    ConvexPolygon::from_world_vertices(&pts)
        .expect("a rectangle")
        .0
}

/// A regular polygon with `n` vertices and circumradius `r`.
pub fn regular(n: usize, r: Real) -> ConvexPolygon {
    let pts: Vec<Point> = (0..n)
        .map(|k| {
            let t = std::f64::consts::TAU * k as Real / n as Real;
            Point::new(r * t.cos(), r * t.sin())
        })
        .collect();
    ConvexPolygon::from_world_vertices(&pts)
        .expect("a regular polygon")
        .0
}

/// The 10 × 10 Voronoi sample (or another size) scaled about its centre by `scale` < 1 so that
/// neighbours overlap: a dense packing with every contact closed.
pub fn compressed_sample(nx: u32, ny: u32, seed: u64, scale: Real) -> Particles {
    let sample = Sample::generate(&SampleSpec { nx, ny, seed }).expect("a valid sample");
    let mut p = Particles::from_sample(&sample);
    let c = Point::new(nx as Real / 2.0, ny as Real / 2.0);
    for x in &mut p.position {
        *x = c + (*x - c) * scale;
    }
    p
}

/// An engine configuration with the given integrator and steps per period.
pub fn config(integrator: IntegratorKind, steps_per_period: Real) -> EngineConfig {
    EngineConfig {
        integrator,
        steps_per_period,
        ..EngineConfig::default()
    }
}

/// Bit pattern of the whole state, for determinism comparisons.
pub fn state_bits(e: &Engine) -> Vec<u64> {
    let p = &e.particles;
    let mut out = Vec::new();
    for k in 0..p.len() {
        out.extend([
            p.position[k].x.to_bits(),
            p.position[k].y.to_bits(),
            p.angle[k].to_bits(),
            p.velocity[k].x.to_bits(),
            p.velocity[k].y.to_bits(),
            p.omega[k].to_bits(),
        ]);
    }
    for c in e.contacts() {
        out.extend([c.i as u64, c.j as u64, c.history.xi.to_bits()]);
    }
    out
}

/// A body force pulling every particle toward `centre` with strength `g` (times its mass):
/// keeps a compressed packing together without a membrane.
pub struct Confinement {
    pub centre: Point,
    pub g: Real,
}

impl polypack::dynamics::Loading for Confinement {
    fn loads(
        &mut self,
        ctx: &polypack::dynamics::LoadContext<'_>,
        loads: &mut Vec<polypack::dynamics::PointLoad>,
        _damped: &mut Vec<u32>,
    ) -> Result<(), String> {
        let p = ctx.particles;
        for k in 0..p.len() {
            let d = self.centre - p.position[k];
            let n = d.norm().max(1e-12);
            loads.push(polypack::dynamics::PointLoad {
                particle: k as u32,
                point: p.position[k],
                force: d / n * (self.g * p.mass[k]),
            });
        }
        Ok(())
    }
}

/// The small study of the study tests: two 5 × 5 samples, a 4-direction probe at q/p = 0 and
/// 0.3 (p = 0.5 MPa) and failure searches at three pressures (10 tasks, ≈ 20 s on 2 cores).
pub const SMALL_STUDY: &str = r#"
[sample]
nx = 5
ny = 5

[numerics.relaxation]
max_time = 3.0

[probe]
directions = 4

[study]
seeds = [1, 2]
pressures = [0.5]
q_over_p = [0.0, 0.3]
failure_pressures = [0.25, 0.5, 0.75]
failure_tolerance = 0.25

[recording]
particles = "relaxed"
membrane = "relaxed"
state = "relaxed"
"#;

/// Runs the polypack binary with `args` in `dir`.
pub fn polypack(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("runs")
}

/// The stdout of a run that must have succeeded (its output in the panic message if not).
pub fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "polypack failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A merged study report without what names the study directory (the figures' paths): its
/// study.json and the three CSV tables.
pub fn study_report(study: &std::path::Path) -> (serde_json::Value, Vec<String>) {
    let text = std::fs::read_to_string(study.join("report/study.json")).expect("study.json");
    let mut json: serde_json::Value = serde_json::from_str(&text).expect("json");
    json.as_object_mut().expect("object").remove("figures");
    let tables = ["probes.csv", "failures.csv", "fits.csv"]
        .iter()
        .map(|f| std::fs::read_to_string(study.join("report").join(f)).expect("table"))
        .collect();
    (json, tables)
}
