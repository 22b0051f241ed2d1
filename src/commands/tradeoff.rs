//! `polypack tradeoff SCENE.toml`: the response envelope at the scene's stress state for each
//! setting of the knobs that buy speed; the table, the JSON and the Pareto plot on disk.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;

use polypack::protocol::Progress;
use polypack::scene::Scene;
use polypack::tradeoff::{self, Knob, TradeoffObserver, Trial, TrialError, report};

use super::heartbeat::Heartbeat;
use crate::cli::TradeoffArgs;

/// One line per run on stderr: what runs, then what it cost and whether it completed.
struct Lines {
    quiet: bool,
    started: Instant,
    heartbeat: Heartbeat,
    /// "[i/total] what" of the running trial, for the progress lines.
    running: String,
}

impl TradeoffObserver for Lines {
    fn start(&mut self, index: usize, total: usize, what: &str) {
        self.running = format!("[{}/{total}] {what}", index + 1);
        self.heartbeat.set(format!("{}: running", self.running));
        if !self.quiet {
            eprintln!(
                "[{}/{total}] {what}: running ({:.0} s so far)",
                index + 1,
                self.started.elapsed().as_secs_f64()
            );
        }
    }
    fn progress(&mut self, p: &Progress<'_>) {
        self.heartbeat.set(format!(
            "{}: {}",
            self.running,
            super::heartbeat::describe(p)
        ));
    }
    fn done(&mut self, index: usize, total: usize, what: &str, result: &Result<Trial, TrialError>) {
        if self.quiet {
            return;
        }
        match result {
            Ok(t) => eprintln!(
                "[{}/{total}] {what}: {:.1} s, {:.3e} particle-steps{}",
                index + 1,
                t.wall.as_secs_f64(),
                t.particle_steps as f64,
                t.incomplete
                    .as_ref()
                    .map_or(String::new(), |w| format!(" (incomplete: {w})"))
            ),
            Err(e) => eprintln!("[{}/{total}] {what}: stopped: {e}", index + 1),
        }
    }
}

/// The knobs named on the command line (all when none are).
pub fn parse_knobs(names: &[String]) -> anyhow::Result<Vec<Knob>> {
    if names.is_empty() {
        return Ok(Knob::ALL.to_vec());
    }
    let mut out = Vec::new();
    for n in names {
        let k = Knob::parse(n.trim()).with_context(|| {
            let all: Vec<&str> = Knob::ALL.iter().map(|k| k.name()).collect();
            format!("--knobs: unknown knob {n:?}; allowed: {}", all.join(", "))
        })?;
        if !out.contains(&k) {
            out.push(k);
        }
    }
    Ok(out)
}

pub fn run(args: &TradeoffArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let knobs = parse_knobs(&args.knobs)?;
    let mut scene = Scene::from_path(&args.scene)?;
    if let Some(n) = args.directions {
        scene.probe.get_or_insert_with(Default::default).directions = n;
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| super::default_out(&scene, "tradeoff"));
    let mut lines = Lines {
        quiet,
        started: Instant::now(),
        heartbeat: Heartbeat::start(quiet),
        running: String::new(),
    };
    let table = tradeoff::run(&scene, &knobs, &mut lines)?;
    let written = report::write(&table, scene.material.k_n_mpa, &out)
        .with_context(|| format!("writing the tradeoff into {}", out.display()))?;
    println!("{}", report::markdown(&table));
    println!(
        "errors against the reference run (every numerical knob at its finest); size rows \
         against the largest sample"
    );
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
