//! `polypack run SCENE.toml`: progress on stderr, a summary table on stdout, results on disk.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use polypack::protocol::{Observer, Progress, Run, RunSummary, StageOutcome, StageReport};
use polypack::scene::Scene;

use crate::cli::RunArgs;

struct Display {
    bar: Option<ProgressBar>,
}

impl Observer for Display {
    fn progress(&mut self, p: &Progress<'_>) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!(
                "stage {}/{} {} ({}): t = {:.4} t0, {:.0} steps/s, E_kin = {:.3e}, σ1/k_n = {:.3e}, σ3/k_n = {:.3e}",
                p.index + 1,
                p.stages,
                p.stage.name,
                p.phase,
                p.time,
                p.steps_per_second,
                p.kinetic,
                p.applied.0,
                p.applied.1
            ));
        }
    }

    fn stage_end(&mut self, _run: &Run<'_>, r: &StageReport) {
        let line = format!(
            "stage {} {}: {} after {} steps ({:.1} s)",
            r.index + 1,
            r.name,
            r.outcome.label(),
            r.steps,
            r.wall.as_secs_f64()
        );
        match &self.bar {
            Some(bar) => bar.println(line),
            None => {}
        }
    }
}

pub fn run(args: &RunArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let scene = Scene::from_path(&args.scene)?;
    let out_dir: Option<PathBuf> = args.out.clone().or_else(|| scene.output.path.clone());
    if let Some(dir) = &out_dir {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    }
    let bar = (!quiet).then(|| {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                .expect("a valid template"),
        );
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    });
    let mut display = Display { bar };
    let mut run = Run::new(&scene)?;
    let result = run.run_all(&mut display);
    if let Some(bar) = &display.bar {
        bar.finish_and_clear();
    }
    let summary = result?;
    let table = summary_table(&scene, &summary);
    print!("{table}");
    if let Some(dir) = &out_dir {
        let path = dir.join("summary.txt");
        write_file(&path, &table)?;
        let csv = stages_csv(&scene, &summary);
        write_file(&dir.join("stages.csv"), &csv)?;
        if !quiet {
            eprintln!("results written to {}", dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn write_file(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// The per-stage summary table.
pub fn summary_table(scene: &Scene, s: &RunSummary) -> String {
    let k_n = scene.material.k_n_mpa;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "scene {} — {} × {} sample, seed {}, {} particles",
        scene.origin,
        scene.sample.nx,
        scene.sample.ny,
        scene.sample.seed,
        scene.sample.nx * scene.sample.ny,
    );
    if let Some(tiling) = &s.tiling {
        let _ = writeln!(
            t,
            "initial coordination from shared edges N0 = {:.3} (all cells), {} (interior cells); paper: 6.0",
            tiling.mean_coordination,
            tiling
                .mean_coordination_interior
                .map_or("n/a".to_string(), |n| format!("{n:.3}"))
        );
    }
    let _ = writeln!(
        t,
        "{:<28} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>6} {:>9} {:>8} {:>11}",
        "stage",
        "σ1 [MPa]",
        "σ3 [MPa]",
        "Love σ1",
        "Love σ3",
        "ε1",
        "ε3",
        "N",
        "steps",
        "wall [s]",
        "outcome"
    );
    for r in &s.stages {
        let m = &r.end;
        let _ = writeln!(
            t,
            "{:<28} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>10.3e} {:>10.3e} {:>6.3} {:>9} {:>8.1} {:>11}",
            truncate(&r.name, 28),
            m.applied.0 * k_n,
            m.applied.1 * k_n,
            m.love[(1, 1)] * k_n,
            m.love[(0, 0)] * k_n,
            m.eps1(),
            m.eps3(),
            m.coordination,
            r.steps,
            r.wall.as_secs_f64(),
            r.outcome.label()
        );
        if let StageOutcome::Failed { reason } = &r.outcome {
            let _ = writeln!(t, "    failed: {reason}");
        }
    }
    if let Some(last) = s.stages.last() {
        let l = &last.end.ledger;
        let _ = writeln!(
            t,
            "energy ledger (units k_n ℓ0²): external work {:.4e}, elastic {:.4e}, kinetic {:.2e}, \
             dissipated {:.4e} (viscous {:.4e}, sliding {:.4e}); residual {:.3e} = {:.2} % of the work",
            l.external_work,
            l.elastic(),
            l.kinetic(),
            l.dissipated(),
            l.dissipated_viscous,
            l.dissipated_sliding,
            l.residual(),
            100.0 * l.residual() / l.external_work.abs().max(1e-300)
        );
    }
    let _ = writeln!(
        t,
        "{} steps in {:.1} s ({:.0} steps/s); membrane rebuilt {} times, {:.1} % of the wall time",
        s.steps,
        s.wall.as_secs_f64(),
        s.steps as f64 / s.wall.as_secs_f64().max(1e-9),
        s.membrane_rebuilds,
        100.0 * s.time_in_membrane.as_secs_f64() / s.wall.as_secs_f64().max(1e-9)
    );
    t
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n - 1).chain(std::iter::once('…')).collect()
    }
}

/// One CSV row per stage, stresses in MPa.
fn stages_csv(scene: &Scene, s: &RunSummary) -> String {
    let k_n = scene.material.k_n_mpa;
    let mut t = String::from(
        "stage,name,outcome,sigma1_mpa,sigma3_mpa,love_sigma1_mpa,love_sigma3_mpa,eps1,eps3,width,height,coordination,void_ratio,unbalanced,kinetic,elastic,dissipated,external_work,steps,sim_time,wall_s\n",
    );
    for r in &s.stages {
        let m = &r.end;
        let _ = writeln!(
            t,
            "{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.index,
            r.name.replace('"', "'"),
            r.outcome.label(),
            m.applied.0 * k_n,
            m.applied.1 * k_n,
            m.love[(1, 1)] * k_n,
            m.love[(0, 0)] * k_n,
            m.eps1(),
            m.eps3(),
            m.extents.0,
            m.extents.1,
            m.coordination,
            m.void_ratio,
            m.unbalanced,
            m.ledger.kinetic(),
            m.ledger.elastic(),
            m.ledger.dissipated(),
            m.ledger.external_work,
            r.steps,
            r.duration,
            r.wall.as_secs_f64()
        );
    }
    t
}
