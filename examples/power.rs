//! Experiment: per-particle work balance (membrane loads, boundary damping, and each contact force
//! split into elastic normal, normal dashpot, tangential spring, tangential dashpot), with the
//! force of step n times the displacement (x_{n+1} − x_{n−1})/2 (second order, symmetric).
//! Usage: power SCENE.toml WINDOW_STEPS EXTRA_STEPS [particles...]
use std::path::Path;

use polypack::math::{Real, Vector, cross};
use polypack::protocol::runner::{Observer, Run};
use polypack::scene::Scene;

const CATS: usize = 6;
const NAMES: [&str; CATS] = ["mem", "bd", "eln", "vn", "st", "vt"];

struct Power {
    window: u64,
    watch: Vec<usize>,
    /// Per particle, per category: (fx, fy, torque) of the previous step.
    prev_force: Vec<[(Real, Real, Real); CATS]>,
    prev_pose: Vec<(Real, Real, Real)>,
    prev2_pose: Vec<(Real, Real, Real)>,
    work: Vec<[Real; CATS]>,
    steps: u64,
    ke0: Vec<Real>,
}

fn forces(run: &Run<'_>) -> Vec<[(Real, Real, Real); CATS]> {
    let e = &run.engine;
    let p = &e.particles;
    let lam = e.config.contact.lambda;
    let gamma = e.config.contact.gamma;
    let zeta = e.config.contact.zeta;
    let mut out = vec![[(0.0, 0.0, 0.0); CATS]; p.len()];
    let mut add = |k: usize, c: usize, f: Vector, r: Vector| {
        let s = &mut out[k][c];
        s.0 += f.x;
        s.1 += f.y;
        s.2 += cross(&r, &f);
    };
    for c in e.contacts() {
        let (i, j) = (c.i as usize, c.j as usize);
        let ov = &c.overlap;
        let delta = c.force.fn_elastic;
        let parts = [
            ov.normal * delta,
            ov.normal * (c.force.normal - delta),
            ov.tangent * (zeta * c.history.xi),
            ov.tangent * (c.force.tangential - zeta * c.history.xi),
        ];
        for (q, f) in parts.iter().enumerate() {
            add(j, 2 + q, *f, ov.branch_b);
            add(i, 2 + q, -*f, ov.branch_a);
        }
    }
    for l in e.point_loads() {
        let k = l.particle as usize;
        add(k, 0, l.force, l.point - p.position[k]);
    }
    if let Some(m) = run.loading.membrane() {
        for k in m.touching_particles() {
            let k = k as usize;
            add(
                k,
                1,
                -p.velocity[k] * (lam * gamma * p.mass[k]),
                Vector::zeros(),
            );
        }
    }
    out
}

impl Power {
    fn pose(run: &Run<'_>) -> Vec<(Real, Real, Real)> {
        let p = &run.engine.particles;
        (0..p.len())
            .map(|k| (p.position[k].x, p.position[k].y, p.angle[k]))
            .collect()
    }
    fn ke(run: &Run<'_>) -> Vec<Real> {
        let p = &run.engine.particles;
        let lam = run.engine.config.contact.lambda;
        (0..p.len())
            .map(|k| {
                0.5 * lam
                    * lam
                    * (p.mass[k] * p.velocity[k].norm_squared()
                        + p.inertia[k] * p.omega[k] * p.omega[k])
            })
            .collect()
    }
}

impl Observer for Power {
    fn step(&mut self, run: &Run<'_>) {
        let pose = Self::pose(run);
        let f = forces(run);
        let np = pose.len();
        if self.work.is_empty() {
            self.work = vec![[0.0; CATS]; np];
            self.ke0 = Self::ke(run);
        }
        if !self.prev2_pose.is_empty() {
            // Work of the previous step's forces over the displacement centred on it.
            for k in 0..np {
                let (a, b) = (self.prev2_pose[k], pose[k]);
                let d = (0.5 * (b.0 - a.0), 0.5 * (b.1 - a.1), 0.5 * (b.2 - a.2));
                for c in 0..CATS {
                    let g = self.prev_force[k][c];
                    self.work[k][c] += g.0 * d.0 + g.1 * d.1 + g.2 * d.2;
                }
            }
        }
        self.prev2_pose = std::mem::replace(&mut self.prev_pose, pose);
        self.prev_force = f;
        self.steps += 1;
        if self.steps % self.window == 0 {
            let ke = Self::ke(run);
            let mut line = format!(
                "t={:.4} s1={:.3} KE={:.3e}",
                run.engine.time(),
                run.loading.s1 * 160.0,
                ke.iter().sum::<Real>()
            );
            let mut tot = [0.0; CATS];
            for k in 0..np {
                for c in 0..CATS {
                    tot[c] += self.work[k][c];
                }
            }
            let dke_all: Real = ke.iter().sum::<Real>() - self.ke0.iter().sum::<Real>();
            line += &format!(" ALL dKE={:+.2e}", dke_all);
            for c in 0..CATS {
                line += &format!(" {}={:+.2e}", NAMES[c], tot[c]);
            }
            line += &format!(" sum={:+.2e}", tot.iter().sum::<Real>());
            for &k in &self.watch {
                line += &format!(" | {k}: dKE={:+.2e}", ke[k] - self.ke0[k]);
                for c in 0..CATS {
                    line += &format!(" {}={:+.2e}", NAMES[c], self.work[k][c]);
                }
                line += &format!(" sum={:+.2e}", self.work[k].iter().sum::<Real>());
            }
            println!("{line}");
            self.work = vec![[0.0; CATS]; np];
            self.ke0 = ke;
        }
    }
}

struct Quiet;
impl Observer for Quiet {}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_path(Path::new(&args[1])).expect("scene");
    let window: u64 = args[2].parse().unwrap();
    let extra: u64 = args[3].parse().unwrap();
    let watch: Vec<usize> = args[4..].iter().map(|s| s.parse().unwrap()).collect();
    let mut run = Run::new(&scene).expect("run");
    let mut obs = Power {
        window,
        watch,
        prev_force: vec![],
        prev_pose: vec![],
        prev2_pose: vec![],
        work: vec![],
        steps: 0,
        ke0: vec![],
    };
    let summary = if extra > 0 {
        run.run_all(&mut Quiet)
    } else {
        run.run_all(&mut obs)
    };
    match summary {
        Ok(s) => {
            for st in &s.stages {
                eprintln!("{}: {:?} t={:.3}", st.name, st.outcome, st.end.time);
            }
        }
        Err(e) => eprintln!("error: {e}"),
    }
    if let Ok(v) = std::env::var("PP_EXTRA_INTERVAL") {
        run.loading.interval = v.parse().unwrap();
        eprintln!(
            "membrane interval in the extra steps: {}",
            run.loading.interval
        );
    }
    for _ in 0..extra {
        run.engine.step(&mut run.loading).expect("step");
        obs.step(&run);
    }
}
