//! `polypack run SCENE.toml`: progress on stderr, a summary table on stdout, results on disk.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use polypack::analysis::failure::Diagnosis;
use polypack::protocol::execute::{Options, execute};
use polypack::protocol::probe::Direction;
use polypack::protocol::report;
use polypack::protocol::{Observer, Progress, Run, RunSummary, StageOutcome, StageReport};
use polypack::record::{Recording, proto, topic};
use polypack::scene::Scene;

use super::heartbeat::Heartbeat;
use crate::cli::RunArgs;

/// The command line's observer: progress on stderr (a spinner on a terminal, plain lines at a
/// steady interval in a log).
struct Display<'h> {
    bar: Option<ProgressBar>,
    heartbeat: &'h Heartbeat,
}

impl Observer for Display<'_> {
    fn progress(&mut self, p: &Progress<'_>) {
        self.heartbeat.set(super::heartbeat::describe(p));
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
        if let Some(bar) = &self.bar {
            bar.suspend(|| {
                eprintln!(
                    "stage {} {}: {} after {} steps ({:.1} s)",
                    r.index + 1,
                    r.name,
                    r.outcome.label(),
                    r.steps,
                    r.wall.as_secs_f64()
                )
            });
        }
    }
}

fn spinner(quiet: bool, template: &str) -> Option<ProgressBar> {
    (!quiet).then(|| {
        let bar = ProgressBar::new_spinner();
        bar.set_style(ProgressStyle::with_template(template).expect("a valid template"));
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    })
}

pub fn run(args: &RunArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let resume = match &args.resume {
        Some(rec) => Some(load_checkpoint(rec, args.at.as_deref())?),
        None => None,
    };
    let scene = match (&args.scene, &resume) {
        (Some(path), _) => Scene::from_path(path)?,
        (None, Some(r)) => r.scene.clone(),
        (None, None) => {
            anyhow::bail!("give a scene file, or --resume REC.mcap to continue a recording")
        }
    };
    if scene.study.is_some() {
        anyhow::bail!(
            "{} is a study (it has a [study] table): run it with `polypack study run {}`",
            scene.origin,
            scene.origin
        );
    }
    if scene.failure.is_some() && resume.is_some() {
        anyhow::bail!("--resume is not supported for a failure search: run the scene again");
    }
    let scene = scene.with_probe_hold();
    let out_dir: Option<PathBuf> = args.out.clone().or_else(|| {
        let base = scene.output.path.clone()?;
        Some(match &resume {
            Some(r) => base.join(format!("resumed-at-stage-{}", r.next_stage)),
            None => base,
        })
    });
    if let Some(dir) = &out_dir {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    }
    let mut metadata = std::collections::BTreeMap::new();
    if let Some(r) = &resume {
        metadata.insert("resumed_from".into(), r.source.clone());
        metadata.insert("resumed_at_time".into(), format!("{}", r.checkpoint.time));
    }
    let bar = spinner(quiet, "{spinner} [{elapsed_precise}] {msg}");
    let heartbeat = Heartbeat::start(quiet);
    let mut display = Display {
        bar: bar.clone(),
        heartbeat: &heartbeat,
    };
    let directions_done = AtomicUsize::new(0);
    let directions = scene
        .probe
        .map_or(0, |p| p.directions as usize + usize::from(p.noise));
    let on_direction = |_: &Direction| {
        let k = directions_done.fetch_add(1, Ordering::Relaxed) + 1;
        heartbeat.set(format!("probe: {k}/{directions} directions done"));
        if let Some(bar) = &bar {
            bar.set_message(format!("probe: {k}/{directions} directions done"));
        }
    };
    let k_n = scene.material.k_n_mpa;
    let on_trial = |t: &proto::FailureTrial| {
        if let Some(bar) = &bar {
            bar.suspend(|| {
                eprintln!(
                    "p = {:.4} MPa, q = {:.4} MPa (q/p = {:.4}): {}",
                    t.p * k_n,
                    t.q * k_n,
                    t.q / t.p,
                    if t.stable { "stable" } else { &t.outcome }
                );
                if let (false, Some(d)) = (t.stable, &t.diagnostic) {
                    eprintln!("    diagnostic: {}", Diagnosis::from(d).describe());
                }
            });
        }
    };
    let started = Instant::now();
    let result = execute(
        &scene,
        Options {
            recording: out_dir.as_ref().map(|d| d.join(&scene.recording.file)),
            metadata,
            resume: resume.as_ref().map(|r| &r.checkpoint),
            observer: Some(&mut display),
            on_probe_direction: Some(&on_direction),
            on_failure_trial: Some(&on_trial),
            // A blow-up in a probe scene's stages stops `run` with its error and remedy.
            drive_failure_skips_probe: false,
        },
    );
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let done = match result {
        Ok(done) => done,
        Err(err) => {
            if let Some(dir) = &out_dir {
                eprintln!(
                    "recording closed: {}",
                    dir.join(&scene.recording.file).display()
                );
            }
            return Err(err.into());
        }
    };
    let wall = started.elapsed();
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        match &out_dir {
            Some(dir) => write_file(&dir.join(name), text),
            None => Ok(()),
        }
    };
    if let Some(summary) = &done.summary {
        let table = summary_table(&scene, summary);
        print!("{table}");
        write("summary.txt", &table)?;
        write("stages.csv", &report::stages_csv(&scene, summary))?;
    }
    if let Some(states) = &done.probe {
        let text = super::probe::summary(states, &scene, wall)?;
        print!("{text}");
        write("probe.txt", &text)?;
    }
    if let Some(why) = &done.probe_skipped {
        eprintln!("probe skipped: {why} (see the table)");
    }
    if let (Some(bisections), Some(search)) = (&done.failure, &scene.failure) {
        let text = super::failure::summary(bisections, search, k_n, wall);
        print!("{text}");
        write("failure.txt", &text)?;
    }
    if let Some((path, stats)) = &done.recording {
        if !quiet {
            eprintln!(
                "recording {}: {} messages, {:.1} MB{}",
                path.display(),
                stats.messages,
                stats.file_bytes as f64 / 1e6,
                if stats.direct_io {
                    ", written past the page cache"
                } else {
                    ""
                }
            );
        }
        // Worth saying even when quiet: the recording cost the run time, or frames.
        if stats.blocked.as_secs_f64() >= 0.1 * wall.as_secs_f64().max(1.0) {
            eprintln!(
                "recording: the run waited {:.1} s of its {:.1} s for the recording (see \
                 docs/recording.md: a faster [recording] compression, or drop_when_behind)",
                stats.blocked.as_secs_f64(),
                wall.as_secs_f64()
            );
        }
        if stats.dropped > 0 {
            eprintln!(
                "recording: {} frames dropped while the recording was behind, in {} gaps \
                 (listed by `polypack info {}`)",
                stats.dropped,
                stats.gaps,
                path.display()
            );
        }
    }
    if let (Some(dir), false) = (&out_dir, quiet) {
        eprintln!("results written to {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// A checkpoint chosen from a recording, with the scene it belongs to.
struct Resume {
    scene: Scene,
    checkpoint: proto::Checkpoint,
    next_stage: usize,
    source: String,
}

/// The checkpoint to resume from: the last one, the one before the stage `--at STAGE` (its name
/// or index, an integer), or the last at or before `--at TIME` (a number with a decimal point).
fn load_checkpoint(path: &Path, at: Option<&str>) -> anyhow::Result<Resume> {
    let rec = Recording::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    if let Some(t) = rec.truncation() {
        eprintln!("warning: {}", t);
    }
    let scene_text = rec
        .attachments()
        .iter()
        .find(|a| a.name.ends_with(".toml"))
        .map(|a| String::from_utf8_lossy(&a.data).into_owned())
        .with_context(|| format!("{} holds no scene attachment", path.display()))?;
    let origin = format!("{} (attached scene)", path.display());
    let scene = Scene::from_toml_str(&scene_text, &origin)?;
    let mut checkpoints = Vec::new();
    for item in rec.messages::<proto::Checkpoint>(topic::CHECKPOINT) {
        let (_, cp) =
            item.with_context(|| format!("reading the checkpoints of {}", path.display()))?;
        checkpoints.push(cp);
    }
    if checkpoints.is_empty() {
        anyhow::bail!(
            "{} holds no checkpoint (the scene's recording.checkpoint policy was \"off\", or no stage ended)",
            path.display()
        );
    }
    let chosen = match at {
        None => checkpoints.pop(),
        Some(text) => {
            let stage = scene
                .stages
                .iter()
                .position(|s| s.name == text)
                .or_else(|| text.parse::<usize>().ok());
            match (stage, text.parse::<f64>()) {
                (Some(k), _) => checkpoints.into_iter().find(|c| c.stage as usize == k),
                (None, Ok(t)) => checkpoints
                    .into_iter()
                    .filter(|c| c.time <= t + 1e-12)
                    .last(),
                (None, Err(_)) => anyhow::bail!(
                    "--at {text:?} is neither a stage (name or index) nor a time; stages: {}",
                    scene
                        .stages
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
        }
    };
    let checkpoint = chosen.with_context(|| {
        format!(
            "no checkpoint of {} matches --at {}",
            path.display(),
            at.unwrap_or("")
        )
    })?;
    Ok(Resume {
        next_stage: checkpoint.stage as usize,
        scene,
        checkpoint,
        source: path.display().to_string(),
    })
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
        // A relaxed stage whose stress is further off than the criterion, had it been set at
        // √kinetic_tolerance, would allow (docs/relaxation.md).
        let relax = &scene.numerics.relaxation;
        let paired = relax.kinetic_tolerance.sqrt();
        let deviation = m.stress_deviation();
        if r.outcome == StageOutcome::Relaxed
            && relax.stress_tolerance.is_none_or(|tol| tol > paired)
            && deviation > paired
        {
            let _ = writeln!(
                t,
                "    note: relaxed with the Love stress {deviation:.1e} of the applied stress off \
                 it (more than √kinetic_tolerance = {paired:.0e}): the check may have caught an \
                 oscillation at its turning point; numerics.relaxation.stress_tolerance = \
                 {paired:.0e} waits for it to decay (docs/relaxation.md)"
            );
        }
        if r.outcome != StageOutcome::Relaxed {
            let d = Diagnosis::from(&r.diagnostic);
            let _ = writeln!(t, "    diagnostic: {}", d.describe());
        }
    }
    if let Some(last) = s.stages.last() {
        let l = &last.end.ledger;
        let _ = writeln!(
            t,
            "energy ledger (units k_n ℓ0²): external work {:.4e}, elastic {:.4e}, kinetic {:.2e}, \
             dissipated {:.4e} (viscous {:.4e}, sliding {:.4e}); residual {:.3e} = {:.2} % of the work; \
             with the work done against the normal springs ({:.4e}) instead of their ½δ² \
             ({:.4e}): {:.2} %",
            l.external_work,
            l.elastic(),
            l.kinetic(),
            l.dissipated(),
            l.dissipated_viscous,
            l.dissipated_sliding,
            l.residual(),
            100.0 * l.residual() / l.external_work.abs().max(1e-300),
            l.elastic_normal_work,
            l.elastic_normal,
            100.0 * l.work_residual() / l.external_work.abs().max(1e-300)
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
