//! `polypack calibrate SCENE.toml --tolerance 0.05`: the fastest λ and steps per period whose
//! halving (and doubling) changes the strain response by less than the tolerance, printed and
//! written as a scene fragment.

use std::process::ExitCode;

use anyhow::Context;

use polypack::math::Real;
use polypack::protocol::Progress;
use polypack::scene::Scene;
use polypack::tradeoff::calibrate::{
    self, Attempt, CalibrateObserver, Calibration, Options, with_settings,
};

use super::heartbeat::Heartbeat;
use crate::cli::CalibrateArgs;

struct Lines {
    quiet: bool,
    heartbeat: Heartbeat,
    /// The running trial's settings, for the progress lines.
    running: String,
}

impl CalibrateObserver for Lines {
    fn start(&mut self, lambda: Real, steps: Real) {
        self.running = format!("calibrate: λ = {lambda:e}, steps_per_period = {steps}");
        self.heartbeat.set(format!("{}: running", self.running));
        if !self.quiet {
            eprintln!("run λ = {lambda:e}, steps_per_period = {steps}");
        }
    }
    fn progress(&mut self, p: &Progress<'_>) {
        self.heartbeat.set(format!(
            "{}: {}",
            self.running,
            super::heartbeat::describe(p)
        ));
    }
    fn done(&mut self, a: &Attempt) {
        if self.quiet {
            return;
        }
        match &a.trial {
            Ok(t) => eprintln!(
                "    {:.1} s, {:.3e} particle-steps{}",
                t.wall.as_secs_f64(),
                t.particle_steps as f64,
                t.incomplete
                    .as_ref()
                    .map_or(String::new(), |w| format!(" (incomplete: {w})"))
            ),
            Err(e) => eprintln!("    stopped: {e}"),
        }
    }
}

fn summary(c: &Calibration) -> String {
    let pct = |x: Option<Real>| x.map_or("failed".into(), |v| format!("{:.2} %", 100.0 * v));
    let mut s = String::from(
        "| λ | steps per period | change from λ/2 | change from 2× steps | |\n|---|---:|---:|---:|---|\n",
    );
    let chosen = c.chosen().map(|r| (r.lambda, r.steps_per_period));
    for r in &c.rounds {
        let mark = if c.met && chosen == Some((r.lambda, r.steps_per_period)) {
            "chosen"
        } else {
            ""
        };
        s.push_str(&format!(
            "| {:e} | {} | {} | {} | {mark} |\n",
            r.lambda,
            r.steps_per_period,
            pct(r.change_lambda),
            pct(r.change_steps)
        ));
    }
    s
}

pub fn run(args: &CalibrateArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let scene = Scene::from_path(&args.scene)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| super::default_out(&scene, "calibrate"));
    let options = Options {
        tolerance: args.tolerance,
        start_factor: args.start_factor,
        max_halvings: args.max_halvings,
    };
    let c = calibrate::calibrate(
        &scene,
        options,
        &mut Lines {
            quiet,
            heartbeat: Heartbeat::start(quiet),
            running: String::new(),
        },
    )?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let origin = args.scene.display().to_string();
    let fragment = out.join("calibrated.toml");
    std::fs::write(&fragment, c.fragment(&origin))
        .with_context(|| format!("writing {}", fragment.display()))?;
    let whole = out.join("scene.toml");
    let calibrated = with_settings(&scene, c.lambda, c.steps_per_period);
    std::fs::write(&whole, calibrated.resolved_toml())
        .with_context(|| format!("writing {}", whole.display()))?;
    let json = out.join("calibration.json");
    std::fs::write(&json, serde_json::to_string_pretty(&c)?)
        .with_context(|| format!("writing {}", json.display()))?;

    println!("{}", summary(&c));
    print!("{}", c.fragment(&origin));
    println!(
        "\nwrote {}\nwrote {}\nwrote {}",
        fragment.display(),
        whole.display(),
        json.display()
    );
    if c.met {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "error: the tolerance {} was not met within {} halvings of λ and doublings of the \
             steps per period; the last settings are written, marked as not meeting it (try \
             --max-halvings, a smaller --start-factor or a larger --tolerance)",
            args.tolerance, args.max_halvings
        );
        Ok(ExitCode::FAILURE)
    }
}
