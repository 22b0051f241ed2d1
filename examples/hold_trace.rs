//! Experiment (issue 15): the creep curve through a stage's relaxation and the probe hold. Every
//! EVERY steps from the start of stage STAGE: time, stage, phase (ramp/relax), ε1, ε3, K/E, the
//! sliding contacts and the contacts within 1e-6, 1e-5, 1e-4, 1e-3 of the Coulomb cap.
//! Usage: hold_trace SCENE.toml STAGE EVERY [T_FROM T_TO]
use std::path::Path;

use polypack::contact::law::friction_margin;
use polypack::protocol::runner::{Observer, Run};
use polypack::scene::Scene;

struct Trace {
    stage: usize,
    every: u64,
    ramp_steps: Vec<u64>,
    window: (f64, f64),
}

impl Observer for Trace {
    fn step(&mut self, run: &Run<'_>) {
        let Some(c) = run.cursor() else { return };
        if c.stage < self.stage || c.n % self.every != 0 {
            return;
        }
        let t = run.engine.time();
        if t < self.window.0 || t > self.window.1 {
            return;
        }
        let m = run.measure();
        let p = run.engine.config.contact;
        let mut bins = [0usize; 4];
        for k in run.engine.contacts() {
            if let Some(mg) = friction_margin(k.overlap.delta, k.history.xi, &p) {
                for (b, t) in bins.iter_mut().zip([1e-6, 1e-5, 1e-4, 1e-3]) {
                    if mg < t {
                        *b += 1;
                    }
                }
            }
        }
        let ramp = self.ramp_steps.get(c.stage).copied().unwrap_or(0);
        println!(
            "{:.5} {} {} {:+.6e} {:+.6e} {:.3e} {} {} {} {} {} {}",
            m.time,
            c.stage,
            if c.n < ramp { "ramp" } else { "relax" },
            m.eps1(),
            m.eps3(),
            m.kinetic_ratio(),
            m.mobilization.sliding,
            bins[0],
            bins[1],
            bins[2],
            bins[3],
            run.loading.rebuilds()
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_path(Path::new(&args[1])).expect("scene");
    let stage: usize = args[2].parse().expect("a stage index");
    let every: u64 = args[3].parse().expect("EVERY steps");
    let s = if scene.probe.is_some() {
        scene.with_probe_hold()
    } else {
        scene.clone()
    };
    let mut run = Run::new(&s).expect("run");
    let dt = run.engine.dt();
    let ramp_steps = s
        .stages
        .iter()
        .map(|st| (st.ramp_time / dt).ceil() as u64)
        .collect();
    let from: f64 = args.get(4).map_or(0.0, |a| a.parse().expect("T_FROM"));
    let to: f64 = args
        .get(5)
        .map_or(f64::INFINITY, |a| a.parse().expect("T_TO"));
    let mut trace = Trace {
        stage,
        every,
        ramp_steps,
        window: (from, to),
    };
    println!("# t stage phase eps1 eps3 K/E sliding m<1e-6 m<1e-5 m<1e-4 m<1e-3 rebuilds");
    run.run_all(&mut trace).expect("stages");
}
