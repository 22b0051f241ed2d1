//! Experiment (issue 15): what takes a contact off the Coulomb cap after a ramp. At the end of
//! stage STAGE's ramp, every contact at the cap is remembered with its δ and ξ; through the
//! stage's relaxation (and the stages after it) each is followed, and at every stage end the
//! change of its margin 1 − ζ|ξ|/(μδ) is split into the part from δ (dδ/δ, the cap growing under
//! a fixed spring) and the part from ξ (d|ξ|/|ξ|, the spring unloading by reverse slip), and the
//! number of reversals of the sign of v_t is counted.
//! Usage: cap_trace SCENE.toml STAGE
use std::collections::BTreeMap;
use std::path::Path;

use polypack::contact::law::friction_margin;
use polypack::math::Real;
use polypack::protocol::runner::{Observer, Run, StageReport};
use polypack::scene::Scene;

#[derive(Default)]
struct Tracked {
    delta0: Real,
    xi0: Real,
    last_vt: Real,
    reversals: u32,
    min_delta: Real,
    max_delta: Real,
}

struct Trace {
    stage: usize,
    ramp_steps: u64,
    tracked: BTreeMap<(u32, u32), Tracked>,
}

impl Observer for Trace {
    fn step(&mut self, run: &Run<'_>) {
        let Some(c) = run.cursor() else { return };
        if c.stage != self.stage {
            if self.tracked.is_empty() {
                return;
            }
        } else if c.n < self.ramp_steps {
            return;
        }
        let p = run.engine.config.contact;
        if self.tracked.is_empty() && c.stage == self.stage && c.n == self.ramp_steps {
            for k in run.engine.contacts() {
                if friction_margin(k.overlap.delta, k.history.xi, &p).is_some_and(|m| m < 1e-8) {
                    self.tracked.insert(
                        (k.i, k.j),
                        Tracked {
                            delta0: k.overlap.delta,
                            xi0: k.history.xi,
                            last_vt: k.history.vt,
                            min_delta: k.overlap.delta,
                            max_delta: k.overlap.delta,
                            ..Default::default()
                        },
                    );
                }
            }
            eprintln!("ramp end: {} contacts at the cap", self.tracked.len());
            return;
        }
        for k in run.engine.contacts() {
            if let Some(t) = self.tracked.get_mut(&(k.i, k.j)) {
                if k.history.vt * t.last_vt < 0.0 {
                    t.reversals += 1;
                }
                if k.history.vt != 0.0 {
                    t.last_vt = k.history.vt;
                }
                t.min_delta = t.min_delta.min(k.overlap.delta);
                t.max_delta = t.max_delta.max(k.overlap.delta);
            }
        }
    }

    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        if self.tracked.is_empty() {
            return;
        }
        let p = run.engine.config.contact;
        println!(
            "stage {} {} ended (t = {:.3}):",
            r.index, r.name, r.end.time
        );
        println!("   i   j   margin     dδ/δ0      d|ξ|/|ξ0|   δ range/δ0  v_t reversals");
        for k in run.engine.contacts() {
            if let Some(t) = self.tracked.get(&(k.i, k.j)) {
                let m = friction_margin(k.overlap.delta, k.history.xi, &p).unwrap_or(Real::NAN);
                println!(
                    "{:4} {:3}  {:.3e}  {:+.3e}  {:+.3e}  {:.3e}  {}",
                    k.i,
                    k.j,
                    m,
                    k.overlap.delta / t.delta0 - 1.0,
                    k.history.xi.abs() / t.xi0.abs() - 1.0,
                    (t.max_delta - t.min_delta) / t.delta0,
                    t.reversals
                );
            }
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_path(Path::new(&args[1])).expect("scene");
    let stage: usize = args[2].parse().expect("a stage index");
    let s = if scene.probe.is_some() {
        scene.with_probe_hold()
    } else {
        scene.clone()
    };
    let mut run = Run::new(&s).expect("run");
    let ramp_steps = (s.stages[stage].ramp_time / run.engine.dt()).ceil() as u64;
    let mut trace = Trace {
        stage,
        ramp_steps,
        tracked: BTreeMap::new(),
    };
    run.run_all(&mut trace).expect("stages");
}
