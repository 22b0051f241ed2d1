//! `polypack study run|plan|task|merge`: a study as a plan of independent tasks.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use polypack::scene::Scene;
use polypack::study::{self, Plan, StudyError, TaskRun, report, slurm};

use super::heartbeat::Heartbeat;
use crate::cli::{StudyCommand, StudyRunArgs, StudySlurmArgs};

fn study_dir(args: &StudyRunArgs, scene: &Scene) -> PathBuf {
    args.out
        .clone()
        .or_else(|| scene.output.path.clone())
        .unwrap_or_else(|| PathBuf::from("out/study"))
}

/// The plan of `args`, written to its directory; an existing manifest is reused when it is the
/// same study, and refused when it is another.
fn plan(args: &StudyRunArgs) -> anyhow::Result<(PathBuf, Plan)> {
    let scene = Scene::from_path(&args.scene)?;
    let dir = study_dir(args, &scene);
    let plan = Plan::new(&scene)?;
    if dir.join("manifest.json").is_file() {
        let existing = Plan::read(&dir)?;
        if existing.tasks != plan.tasks || existing.scene != plan.scene {
            anyhow::bail!(
                "{} already holds a different study (its manifest.json has another scene or \
                 task list); choose another --out, or remove that directory to start over",
                dir.display()
            );
        }
        return Ok((dir, existing));
    }
    plan.write(&dir)?;
    Ok((dir, plan))
}

fn merge(dir: &Path, plan: &Plan, quiet: bool) -> anyhow::Result<()> {
    let r = report::merge(dir, plan)?;
    let md = dir.join("report.md");
    println!(
        "{} probes ({} skipped), {} failure searches, {} fitted parameters; report {}",
        r.probes.len(),
        r.probes_skipped.len(),
        r.failures.len(),
        r.fits.len(),
        md.display()
    );
    for s in &r.probes_skipped {
        println!("  probe skipped: {}: {}", s.task, s.reason);
    }
    if r.failure_localization.failed > 0 {
        println!(
            "  failure diagnostic: {}",
            r.failure_localization.sentence()
        );
    }
    for f in &r.fits {
        println!(
            "  {:<28} {:<10} = {:>12.5} ± {:.5} (per sample {:.5} ± {:.5}, n = {})",
            f.equation, f.parameter, f.value, f.std_error, f.seed_mean, f.seed_std, f.seeds
        );
    }
    if let Some((m, s, n)) = r.isotropy_limit {
        println!("  isotropy limit q/p = {m:.4} (scatter {s:.4}, {n} samples)");
    }
    for why in &r.not_fitted {
        println!("  not fitted: {why}");
    }
    if !r.pending.is_empty() && !quiet {
        eprintln!("{} tasks are not done yet", r.pending.len());
    }
    Ok(())
}

/// `polypack analyze STUDY_DIR`: the merge of a study directory.
pub fn merge_dir(dir: &Path, quiet: bool) -> anyhow::Result<ExitCode> {
    let plan = Plan::read(dir)?;
    merge(dir, &plan, quiet)?;
    Ok(ExitCode::SUCCESS)
}

pub fn run(cmd: StudyCommand, quiet: bool) -> anyhow::Result<ExitCode> {
    match cmd {
        StudyCommand::Plan(args) => {
            let (dir, plan) = plan(&args)?;
            for t in &plan.tasks {
                let done = if study::is_done(&dir, t) {
                    " (done)"
                } else {
                    ""
                };
                println!("{:>4} {}{done}", t.index, t.name);
            }
            println!(
                "{} tasks, manifest {}",
                plan.tasks.len(),
                dir.join("manifest.json").display()
            );
        }
        StudyCommand::Task(args) => {
            let plan = Plan::read(&args.dir)?;
            let outcome = study::run_task(&args.dir, &plan, args.index)?;
            let t = plan.task(args.index)?;
            println!("task {} {}: {}", t.index, t.name, describe(&outcome));
        }
        StudyCommand::Slurm(args) => slurm_command(&args)?,
        StudyCommand::Merge(args) => {
            let plan = Plan::read(&args.dir)?;
            merge(&args.dir, &plan, quiet)?;
        }
        StudyCommand::Run(args) => {
            let (dir, plan) = plan(&args)?;
            let todo = plan
                .tasks
                .iter()
                .filter(|t| study::needs_run(&dir, t))
                .count();
            if !quiet {
                eprintln!(
                    "study {}: {} tasks, {} to run ({} done before)",
                    dir.display(),
                    plan.tasks.len(),
                    todo,
                    plan.tasks.len() - todo
                );
            }
            let bar = (!quiet).then(|| {
                let bar = ProgressBar::new(plan.tasks.len() as u64);
                bar.set_style(
                    ProgressStyle::with_template(
                        "{spinner} [{elapsed_precise}] tasks {pos}/{len} {msg}",
                    )
                    .expect("a valid template"),
                );
                bar.enable_steady_tick(Duration::from_millis(200));
                bar
            });
            let started = Instant::now();
            let heartbeat = Heartbeat::start(quiet);
            let finished = std::sync::atomic::AtomicUsize::new(plan.tasks.len() - todo);
            heartbeat.set(format!(
                "study: {}/{} tasks done",
                plan.tasks.len() - todo,
                plan.tasks.len()
            ));
            let done = |_: usize, _: usize, t: &study::Task, r: &Result<TaskRun, StudyError>| {
                if !matches!(r, Ok(TaskRun::AlreadyDone)) {
                    let k = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    heartbeat.set(format!(
                        "study: {k}/{} tasks done (last: {}, {:.0} s since the start)",
                        plan.tasks.len(),
                        t.name,
                        started.elapsed().as_secs_f64()
                    ));
                }
                if let Some(bar) = &bar {
                    bar.inc(1);
                    match r {
                        Ok(TaskRun::AlreadyDone) => {}
                        Ok(outcome) => {
                            bar.suspend(|| eprintln!("{}: {}", t.name, describe(outcome)))
                        }
                        Err(e) => bar.suspend(|| eprintln!("{}: failed: {e}", t.name)),
                    }
                }
            };
            let result = study::run_local(&dir, &plan, &done);
            if let Some(bar) = &bar {
                bar.finish_and_clear();
            }
            let ran = result
                .context("some study tasks failed (the others are kept; run again to retry)")?;
            if !quiet {
                eprintln!(
                    "{ran} tasks run in {:.1} s",
                    started.elapsed().as_secs_f64()
                );
            }
            merge(&dir, &plan, quiet)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One line on what `study task` did.
fn describe(outcome: &TaskRun) -> String {
    let kept = |k: &Option<PathBuf>| {
        k.as_ref().map_or(String::new(), |p| {
            format!(
                "; the interrupted attempt's recording is kept as {}",
                p.display()
            )
        })
    };
    let skipped = |s: &Option<String>| {
        s.as_ref()
            .map_or(String::new(), |why| format!(" (probe skipped: {why})"))
    };
    match outcome {
        TaskRun::AlreadyDone => "already done".into(),
        TaskRun::Ran {
            kept: k,
            probe_skipped: s,
        } => format!("done{}{}", skipped(s), kept(k)),
        TaskRun::Resumed {
            kept: k,
            from,
            stage,
            time,
            probe_skipped: s,
        } => {
            let source = if k.as_ref() == Some(from) {
                format!("the interrupted attempt, kept as {}", from.display())
            } else {
                format!("{}{}", from.display(), kept(k))
            };
            format!(
                "done{}, resumed from the checkpoint before stage {stage} (t = {time:.4} t0) of {source}",
                skipped(s)
            )
        }
    }
}

/// `polypack study slurm DIR`: the scripts, and with --submit the two jobs.
fn slurm_command(args: &StudySlurmArgs) -> anyhow::Result<()> {
    let plan = Plan::read(&args.dir)?;
    let resources = slurm::Resources {
        partition: args.partition.clone(),
        time: args.time.clone(),
        cpus_per_task: args.cpus_per_task,
        mem: args.mem.clone(),
    };
    // The jobs run this very binary, wherever Slurm starts them.
    let exe = std::env::current_exe().context("cannot find the path of the running polypack")?;
    let scripts = slurm::write_scripts(&args.dir, &plan, &exe, &resources)?;
    println!(
        "wrote {} (a job array over {} tasks) and {}",
        scripts.array.display(),
        scripts.tasks,
        scripts.merge.display()
    );
    if !args.submit {
        println!(
            "submit both with `polypack study slurm {} --submit`, or by hand: `sbatch {}`, then \
             `sbatch --dependency=afterok:ARRAY_JOB {}`",
            args.dir.display(),
            scripts.array.display(),
            scripts.merge.display()
        );
        return Ok(());
    }
    let jobs = slurm::submit(&scripts)?;
    println!(
        "submitted job array {} (tasks 0-{})",
        jobs.array_job,
        scripts.tasks - 1
    );
    println!(
        "submitted merge job {} (runs after every task of job {} succeeded; report {})",
        jobs.merge_job,
        jobs.array_job,
        scripts.dir.join("report.md").display()
    );
    println!("job output: {}", scripts.logs.display());
    Ok(())
}
