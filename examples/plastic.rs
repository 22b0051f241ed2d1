//! Experiment (issue 15): drive a probe scene to its base state and probe it, printing the
//! contacts at the Coulomb cap at each stage end and each probe state, and dε, dε^p per
//! direction. Usage: plastic SCENE.toml HOLD_TIME RAMP_TIME MAGNITUDE [linear|smooth]
use std::path::Path;

use polypack::math::Real;
use polypack::protocol::probe::{Base, directions, run_directions};
use polypack::protocol::runner::{Observer, Run, StageReport};
use polypack::record::proto;
use polypack::scene::Scene;

fn at_cap(run: &Run<'_>) -> (usize, usize, usize) {
    let p = run.engine.config.contact;
    let mut cap = 0;
    let mut sliding = 0;
    for c in run.engine.contacts() {
        if c.force.sliding {
            sliding += 1;
        }
        if c.overlap.delta > 0.0
            && p.zeta * c.history.xi.abs() >= p.mu * c.overlap.delta * (1.0 - 1e-9)
        {
            cap += 1;
        }
    }
    (run.engine.contacts().len(), sliding, cap)
}

struct Report;
impl Observer for Report {
    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        let (n, s, c) = at_cap(run);
        let p = run.engine.config.contact;
        let xi: Vec<Real> = run.engine.contacts().iter().map(|c| c.history.xi).collect();
        let de: Vec<Real> = run
            .engine
            .contacts()
            .iter()
            .map(|c| c.overlap.delta)
            .collect();
        eprintln!("  margins{}", margins(&xi, &de, p.zeta, p.mu));
        let l = &r.end.ledger;
        eprintln!(
            "stage {} {}: {} t={:.3} contacts {n} sliding {s} at cap {c}; sliding loss {:.4e} of work {:.4e}",
            r.index,
            r.name,
            r.outcome.label(),
            r.end.time,
            l.dissipated_sliding,
            l.external_work
        );
    }
}

fn cap_of(state: &proto::ProbeState, zeta: Real, mu: Real) -> (usize, usize) {
    let c = state.contacts.as_ref().unwrap();
    let n = c.i.len();
    let cap = (0..n)
        .filter(|&k| c.delta[k] > 0.0 && zeta * c.xi[k].abs() >= mu * c.delta[k] * (1.0 - 1e-9))
        .count();
    (n, cap)
}

/// Cumulative counts of contacts whose friction margin 1 − ζ|ξ|/(μδ) is below 1e-8 … 1e-1.
fn margins(xi: &[Real], delta: &[Real], zeta: Real, mu: Real) -> String {
    let m: Vec<Real> = xi
        .iter()
        .zip(delta)
        .filter(|(_, d)| **d > 0.0)
        .map(|(x, d)| 1.0 - zeta * x.abs() / (mu * d))
        .collect();
    let mut s = String::new();
    for e in [-8, -6, -5, -4, -3, -2, -1] {
        let t = 10f64.powi(e);
        s += &format!(" <1e{e}:{}", m.iter().filter(|&&x| x < t).count());
    }
    s
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut scene = Scene::from_path(Path::new(&args[1])).expect("scene");
    let hold: Real = args[2].parse().unwrap();
    let ramp: Real = args[3].parse().unwrap();
    let magnitude: Real = args[4].parse().unwrap();
    {
        let probe = scene.probe.as_mut().expect("a probe scene");
        probe.hold_time = hold.max(1e-9);
        probe.ramp_time = ramp;
        probe.magnitude = magnitude;
    }
    if args.get(5).map(String::as_str) == Some("smooth") {
        scene.numerics.ramp = polypack::protocol::ramp::RampProfile::Smooth;
    }
    let s = if hold > 0.0 {
        scene.with_probe_hold()
    } else {
        scene.clone()
    };
    let mut run = Run::new(&s).expect("run");
    let summary = run.run_all(&mut Report).expect("stages");
    let last = summary.stages.last().unwrap();
    let probe = s.probe.clone().unwrap();
    let base = Base::capture(&run, last, probe.directions).expect("base");
    let (p, _) = base.pq();
    let dirs = directions(&probe, p);
    let states = run_directions(&s, &base, &dirs, ramp, &|_| {}).expect("probes");
    let (zeta, mu) = (s.material.zeta, s.material.mu);
    let (n0, c0) = cap_of(&base.state, zeta, mu);
    println!("base: contacts {n0} at cap {c0}");
    let bc = base.state.contacts.as_ref().unwrap();
    println!("base margins{}", margins(&bc.xi, &bc.delta, zeta, mu));
    let noise = states
        .last()
        .and_then(|s| s.get(1))
        .map(|u| (u.d_eps1, u.d_eps3))
        .unwrap_or((0.0, 0.0));
    println!("noise dep1 {:+.4e} dep3 {:+.4e}", noise.0, noise.1);
    let nd = dirs.len() - 1;
    for k in 0..nd / 2 {
        let a = states[k]
            .get(1)
            .map(|u| (u.d_eps1 - noise.0, u.d_eps3 - noise.1))
            .unwrap();
        let b = states[k + nd / 2]
            .get(1)
            .map(|u| (u.d_eps1 - noise.0, u.d_eps3 - noise.1))
            .unwrap();
        let even = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
        let odd = ((a.0 - b.0) / 2.0, (a.1 - b.1) / 2.0);
        println!(
            "pair {k:2}/{:2}: minus-noise a ({:+.4e},{:+.4e}) b ({:+.4e},{:+.4e}) even |{:.3e}| odd |{:.3e}|",
            k + nd / 2,
            a.0,
            a.1,
            b.0,
            b.1,
            even.0.hypot(even.1),
            odd.0.hypot(odd.1)
        );
    }
    for (d, st) in dirs.iter().zip(&states) {
        let c = st[0].contacts.as_ref().unwrap();
        let cu = st.get(1).and_then(|u| u.contacts.as_ref());
        println!(
            "dir {:2} loaded margins{} | unloaded margins{}",
            d.index,
            margins(&c.xi, &c.delta, zeta, mu),
            cu.map(|c| margins(&c.xi, &c.delta, zeta, mu))
                .unwrap_or_default()
        );
    }
    println!(
        "dir theta_deg  |de|       |dep|      dep1       dep3      cap_loaded cap_unloaded  outcomes"
    );
    for (d, st) in dirs.iter().zip(&states) {
        let loaded = &st[0];
        let unloaded = st.get(1);
        let de = (
            loaded.d_eps1.hypot(loaded.d_eps3),
            loaded.d_eps1,
            loaded.d_eps3,
        );
        let (dp1, dp3) = unloaded
            .map(|u| (u.d_eps1, u.d_eps3))
            .unwrap_or((Real::NAN, Real::NAN));
        // the (v, γ) plastic vector: dε_v = dε1 + dε3, dε_γ = dε1 − dε3
        let dep = (dp1 + dp3).hypot(dp1 - dp3);
        let dev = (de.1 + de.2).hypot(de.1 - de.2);
        let cl = cap_of(loaded, zeta, mu).1;
        let cu = unloaded.map(|u| cap_of(u, zeta, mu).1).unwrap_or(0);
        println!(
            "{:3} {:7.1}  {:.3e}  {:.3e}  {:+.3e} {:+.3e}  {:4} {:4}  {} / {}",
            d.index,
            d.theta.to_degrees(),
            dev,
            dep,
            dp1,
            dp3,
            cl,
            cu,
            loaded.outcome,
            unloaded.map(|u| u.outcome.as_str()).unwrap_or("-")
        );
    }
}
