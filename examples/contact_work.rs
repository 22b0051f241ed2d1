//! Experiment: after running a scene, step on and accumulate the work of each contact's elastic
//! normal force over the relative motion at its point, ∮ δ n̂·(v_j − v_i) dt, to find which
//! contacts feed a vibration. Usage: contact_work SCENE.toml STEPS
use std::collections::BTreeMap;
use std::path::Path;

use polypack::math::{Real, spin_cross};
use polypack::protocol::runner::{Observer, Run};
use polypack::scene::Scene;

struct Quiet;
impl Observer for Quiet {}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_path(Path::new(&args[1])).expect("scene");
    let steps: u64 = args[2].parse().unwrap();
    let mut run = Run::new(&scene).expect("run");
    let s = run.run_all(&mut Quiet).expect("runs");
    eprintln!(
        "{:?}",
        s.stages
            .iter()
            .map(|x| x.outcome.label())
            .collect::<Vec<_>>()
    );
    // (work, steps seen, min crossings, max crossings, min chord, max delta, max area)
    let mut acc: BTreeMap<(u32, u32), (Real, u64, u8, u8, Real, Real, Real)> = BTreeMap::new();
    for _ in 0..steps {
        run.engine.step(&mut run.loading).expect("step");
        let e = &run.engine;
        let p = &e.particles;
        let dt = e.dt();
        for c in e.contacts() {
            let (i, j) = (c.i as usize, c.j as usize);
            let o = &c.overlap;
            let vi = p.velocity[i] + spin_cross(p.omega[i], &o.branch_a);
            let vj = p.velocity[j] + spin_cross(p.omega[j], &o.branch_b);
            // Power of the elastic normal force on the pair: on j +δn̂, on i −δn̂.
            let power = o.normal.dot(&(vj - vi)) * c.force.fn_elastic;
            let cr = o.crossings as u8;
            let entry = acc
                .entry((c.i, c.j))
                .or_insert((0.0, 0, cr, cr, Real::INFINITY, 0.0, 0.0));
            entry.0 += power * dt;
            entry.1 += 1;
            entry.2 = entry.2.min(cr);
            entry.3 = entry.3.max(cr);
            entry.4 = entry.4.min(o.chord);
            entry.5 = entry.5.max(o.delta);
            entry.6 = entry.6.max(o.area);
        }
    }
    let mut v: Vec<_> = acc.into_iter().collect();
    v.sort_by(|a, b| b.1.0.total_cmp(&a.1.0));
    let total: Real = v.iter().map(|x| x.1.0).sum();
    println!("total elastic work on particles {total:+.3e} over {steps} steps");
    for ((i, j), (w, n, cmin, cmax, chord, delta, area)) in v.iter().take(8) {
        println!(
            "{i}-{j}: work {w:+.3e} steps {n} crossings {cmin}..{cmax} min chord {chord:.3e} max δ {delta:.3e} max area {area:.3e} (δ/chord {:.3})",
            delta / chord
        );
    }
}
