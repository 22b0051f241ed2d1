//! A study: the paper's programme over several samples and stress states (Sec. IV), as a plan
//! of independent tasks, each one run with its own recording, then merged into one report.
//!
//! - [`Plan`]: from a scene with `[study]`, one probe task per (seed, p, q) and one failure task
//!   per (seed, failure pressure); written to `manifest.json` in the study directory.
//! - [`run_task`]: runs exactly one task into `tasks/<name>/run.mcap`. A task is done when its
//!   `done.json` exists (written after its recording was closed) and its recording is complete;
//!   running a done task again does nothing, so an interrupted study resumes where it stopped.
//!   A task interrupted midway (killed, out of time) is resumed: its recording is kept as
//!   `run.partial-N.mcap`, and a probe task continues from the last checkpoint of its earlier
//!   attempts into a fresh `run.mcap` (bit-identical to an uninterrupted run from there on). A
//!   failure search records no checkpoints and is run again whole. A lock file
//!   (`tasks/<name>/task.lock`, [`lock`]) keeps a second copy of a running task (a Slurm requeue)
//!   from touching its files; a stale one, left by a killed copy on this host, is taken over.
//! - [`run_local`]: every task not yet done, in parallel (rayon), then [`report::merge`].
//! - [`slurm`]: the same tasks as a Slurm job array, with the merge as a dependent job.

pub mod lock;
pub mod report;
pub mod slurm;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::protocol::execute::{ExecuteError, Options, error_chain, execute};
use crate::record::{Recording, proto, topic};
use crate::scene::{FailureSearch, Scene, SceneError, drive_stages};

/// The manifest format; a manifest of another version is refused.
pub const MANIFEST_VERSION: u32 = 1;

/// What one task does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TaskKind {
    /// Drive sample `seed` to (p, q) and probe it. Stresses over k_n.
    Probe { seed: u64, p: f64, q: f64 },
    /// The failure search of sample `seed` at pressure p.
    Failure { seed: u64, p: f64 },
}

/// One task of the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub index: usize,
    /// Directory name under `tasks/`, unique.
    pub name: String,
    #[serde(flatten)]
    pub kind: TaskKind,
}

/// The whole plan, as `manifest.json` holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub version: u32,
    pub program: String,
    /// The study scene, resolved (every default filled in).
    pub scene: String,
    pub tasks: Vec<Task>,
}

/// Why a study step failed.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("the scene has no [study] table (see scenes/README.md)")]
    NotAStudy,
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    #[error(
        "{}: manifest version {found}, this program reads version {MANIFEST_VERSION}; plan the \
         study again with this version",
        path.display()
    )]
    Version { path: PathBuf, found: u32 },
    #[error("task index {index} is out of range: the plan has {tasks} tasks (0..{tasks})")]
    OutOfRange { index: usize, tasks: usize },
    #[error("the study's scene: {0}")]
    Scene(#[from] SceneError),
    #[error("task {name}: {message}")]
    Task { name: String, message: String },
    #[error("{}", missing_recordings(dir, missing))]
    MissingRecording {
        dir: PathBuf,
        /// (index, recording) of every task marked done whose recording is gone.
        missing: Vec<(usize, PathBuf)>,
    },
    #[error("{0}")]
    Slurm(String),
    #[error(
        "task {name} is already running: its lock {} is held by {holder}. Two copies of one task \
         (e.g. a Slurm job requeued while the first still runs) would overwrite each other's \
         recording, so this one stops. If that process is gone (killed, its node lost: check \
         with `squeue` or `ps`), remove {} and run the task again",
        lock.display(),
        lock.display()
    )]
    Locked {
        name: String,
        lock: PathBuf,
        holder: String,
    },
}

fn missing_recordings(dir: &Path, missing: &[(usize, PathBuf)]) -> String {
    let list: Vec<String> = missing
        .iter()
        .map(|(index, path)| format!("task {index} ({})", path.display()))
        .collect();
    let first = missing.first().map_or(0, |(index, _)| *index);
    format!(
        "{} marked done (done.json) but the recording is missing: {}. The merge needs every \
         recording; run the task again with `polypack study task {} --index {first}` (a done task \
         whose recording is gone is redone), or run `polypack study run` on the study",
        if missing.len() == 1 {
            "a task is".to_string()
        } else {
            format!("{} tasks are", missing.len())
        },
        list.join(", "),
        dir.display(),
    )
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl Plan {
    /// The tasks of `scene`'s `[study]`.
    pub fn new(scene: &Scene) -> Result<Plan, StudyError> {
        let study = scene.study.as_ref().ok_or(StudyError::NotAStudy)?;
        let k_n = scene.material.k_n_mpa;
        let mut tasks = Vec::new();
        for &seed in &study.seeds {
            for &p in &study.pressures {
                for &r in &study.q_over_p {
                    tasks.push(TaskKind::Probe { seed, p, q: r * p });
                }
            }
            for &p in &study.failure_pressures {
                tasks.push(TaskKind::Failure { seed, p });
            }
        }
        let tasks = tasks
            .into_iter()
            .enumerate()
            .map(|(index, kind)| Task {
                index,
                name: match &kind {
                    TaskKind::Probe { seed, p, q } => {
                        format!("{index:04}-probe-seed{seed}-p{:.4}-qp{:.4}", p * k_n, q / p)
                    }
                    TaskKind::Failure { seed, p } => {
                        format!("{index:04}-failure-seed{seed}-p{:.4}", p * k_n)
                    }
                },
                kind,
            })
            .collect();
        Ok(Plan {
            version: MANIFEST_VERSION,
            program: env!("CARGO_PKG_VERSION").into(),
            scene: scene.resolved_toml(),
            tasks,
        })
    }

    /// Writes `dir/manifest.json`.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, StudyError> {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let path = dir.join("manifest.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| io(&path, e))?;
        std::fs::write(&path, text).map_err(|e| io(&path, e))?;
        Ok(path)
    }

    /// Reads `dir/manifest.json`.
    pub fn read(dir: &Path) -> Result<Plan, StudyError> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|e| io(&path, e))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| io(&path, e))?;
        let found = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0) as u32;
        if found != MANIFEST_VERSION {
            return Err(StudyError::Version { path, found });
        }
        serde_json::from_value(value).map_err(|e| io(&path, e))
    }

    /// The study scene of the manifest.
    pub fn scene(&self) -> Result<Scene, StudyError> {
        Ok(Scene::from_toml_str(
            &self.scene,
            "manifest.json (study scene)",
        )?)
    }

    /// Task `index`, or a clear error.
    pub fn task(&self, index: usize) -> Result<&Task, StudyError> {
        self.tasks.get(index).ok_or(StudyError::OutOfRange {
            index,
            tasks: self.tasks.len(),
        })
    }
}

/// The directory of a task's results.
pub fn task_dir(dir: &Path, task: &Task) -> PathBuf {
    dir.join("tasks").join(&task.name)
}

/// The recording of a task.
pub fn task_recording(dir: &Path, task: &Task) -> PathBuf {
    task_dir(dir, task).join("run.mcap")
}

/// Whether a task has finished (its `done.json` exists).
pub fn is_done(dir: &Path, task: &Task) -> bool {
    task_dir(dir, task).join("done.json").is_file()
}

/// The scene one task runs: the study scene with the task's seed and protocol.
pub fn task_scene(study_scene: &Scene, task: &Task) -> Scene {
    let study = study_scene.study.as_ref().expect("a study scene");
    let mut s = study_scene.clone();
    s.study = None;
    s.origin = format!("{} ({})", study_scene.origin, task.name);
    match task.kind {
        TaskKind::Probe { seed, p, q } => {
            s.sample.seed = seed;
            s.stages = drive_stages(p, q, study.ramp_time);
            s.probe = Some(study_scene.probe.unwrap_or_default());
            s.failure = None;
        }
        TaskKind::Failure { seed, p } => {
            s.sample.seed = seed;
            s.stages = Vec::new();
            s.probe = None;
            s.failure = Some(FailureSearch {
                pressures: vec![p],
                tolerance: study.failure_tolerance,
                q_over_p_max: 1.0,
                ramp_time: study.ramp_time,
            });
        }
    }
    // The task's own scene is what its recording stores.
    s.source = s.resolved_toml();
    s.with_probe_hold()
}

/// Whether the recording at `path` exists and was closed cleanly.
fn recording_complete(path: &Path) -> bool {
    Recording::open(path).is_ok_and(|r| r.is_complete())
}

/// Whether [`run_task`] would run the task: it is not done, or its recording is gone or damaged.
pub fn needs_run(dir: &Path, task: &Task) -> bool {
    !(is_done(dir, task) && recording_complete(&task_recording(dir, task)))
}

/// Every task marked done has its recording, which the merge reads.
pub fn check_recordings(dir: &Path, plan: &Plan) -> Result<(), StudyError> {
    let missing: Vec<(usize, PathBuf)> = plan
        .tasks
        .iter()
        .filter(|t| is_done(dir, t))
        .map(|t| (t.index, task_recording(dir, t)))
        .filter(|(_, path)| !path.is_file())
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(StudyError::MissingRecording {
            dir: dir.to_path_buf(),
            missing,
        })
    }
}

/// The recordings of a task's earlier, unfinished attempts, `run.partial-N.mcap`, by N.
pub fn partial_recordings(task_dir: &Path) -> Vec<(u32, PathBuf)> {
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir(task_dir)
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .filter_map(|entry| {
            let name = entry.file_name();
            let n = name
                .to_str()?
                .strip_prefix("run.partial-")?
                .strip_suffix(".mcap")?
                .parse()
                .ok()?;
            Some((n, entry.path()))
        })
        .collect();
    found.sort();
    found
}

/// The checkpoint to continue `scene` from: over every earlier attempt's recording of this same
/// scene, the one before the latest stage that still has to run. A checkpoint after the last
/// stage is not used: the probe's base state needs the membrane as it was at the end of that
/// stage, which a checkpoint does not store (the runner rebuilds the membrane at the first step
/// of every stage instead), so the last stage (the probe hold) is run again before the probe.
fn resume_point(task_dir: &Path, scene: &Scene) -> Option<(proto::Checkpoint, PathBuf)> {
    let mut best: Option<(proto::Checkpoint, PathBuf)> = None;
    for (_, path) in partial_recordings(task_dir) {
        // A truncated file is recovered up to its last whole chunk; one that cannot be read at
        // all holds nothing to resume from.
        let Ok(rec) = Recording::open(&path) else {
            continue;
        };
        let same_scene = rec
            .attachments()
            .iter()
            .any(|a| a.name.ends_with(".toml") && a.data == scene.source.as_bytes());
        if !same_scene {
            continue;
        }
        let checkpoints = rec
            .messages::<proto::Checkpoint>(topic::CHECKPOINT)
            .filter_map(Result::ok)
            .map(|(_, cp)| cp)
            .filter(|cp| (cp.stage as usize) < scene.stages.len());
        for cp in checkpoints {
            let later = best.as_ref().is_none_or(|(b, _)| {
                cp.stage > b.stage || (cp.stage == b.stage && cp.time > b.time)
            });
            if later {
                best = Some((cp, path.clone()));
            }
        }
    }
    best
}

/// What [`run_task`] did.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskRun {
    /// The task was done (its `done.json` and a complete recording exist): nothing ran.
    AlreadyDone,
    /// Ran from t = 0; `kept` names an earlier attempt's recording, kept under that name;
    /// `probe_skipped` says why a probe task has no probe (its drive did not relax, or failed).
    Ran {
        kept: Option<PathBuf>,
        probe_skipped: Option<String>,
    },
    /// Continued from the checkpoint before stage `stage` (at simulated time `time`) of the
    /// earlier attempt recorded in `from`; `kept` and `probe_skipped` as for `Ran`.
    Resumed {
        kept: Option<PathBuf>,
        from: PathBuf,
        stage: usize,
        time: f64,
        probe_skipped: Option<String>,
    },
}

impl TaskRun {
    /// Whether anything ran.
    pub fn ran(&self) -> bool {
        *self != TaskRun::AlreadyDone
    }
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    )
}

/// Runs task `index` of the plan in `dir`, unless it is done.
///
/// A task with a recording but no `done.json` was interrupted (killed, out of time, or stopped
/// by an error): its recording is renamed `run.partial-N.mcap` (N = 1, 2, … for successive
/// attempts) and the task runs again into a fresh `run.mcap` — a probe task from the latest
/// usable checkpoint of its earlier attempts (see [`resume_point`]), a failure search, which
/// records no checkpoints, from the start. The engine is deterministic and a resume
/// bit-identical, so the result is that of an uninterrupted run. A task marked done whose
/// recording is missing or damaged is run again too.
pub fn run_task(dir: &Path, plan: &Plan, index: usize) -> Result<TaskRun, StudyError> {
    let task = plan.task(index)?;
    let tdir = task_dir(dir, task);
    let path = task_recording(dir, task);
    let marker = tdir.join("done.json");
    if marker.is_file() && recording_complete(&path) {
        return Ok(TaskRun::AlreadyDone);
    }
    let scene = task_scene(&plan.scene()?, task);
    std::fs::create_dir_all(&tdir).map_err(|e| io(&tdir, e))?;
    // From here on this copy owns the task's files (see `lock`); the lock goes when it returns.
    let task_lock = lock::TaskLock::acquire(&tdir, &task.name)?;
    // Another copy may have finished between the check above and the lock: check again.
    if marker.is_file() {
        if recording_complete(&path) {
            return Ok(TaskRun::AlreadyDone);
        }
        std::fs::remove_file(&marker).map_err(|e| io(&marker, e))?;
    }
    let kept = if path.exists() {
        let n = partial_recordings(&tdir).last().map_or(1, |(n, _)| n + 1);
        let partial = tdir.join(format!("run.partial-{n}.mcap"));
        std::fs::rename(&path, &partial).map_err(|e| io(&path, e))?;
        Some(partial)
    } else {
        None
    };
    let resume = match task.kind {
        TaskKind::Probe { .. } => resume_point(&tdir, &scene),
        TaskKind::Failure { .. } => None,
    };
    let mut metadata: std::collections::BTreeMap<String, String> = [
        ("study_task".to_string(), task.name.clone()),
        ("study_index".to_string(), index.to_string()),
    ]
    .into_iter()
    .collect();
    if let Some((cp, from)) = &resume {
        metadata.insert("resumed_from".into(), file_name(from));
        metadata.insert("resumed_at_time".into(), format!("{}", cp.time));
        metadata.insert("resumed_before_stage".into(), cp.stage.to_string());
    }
    let result = execute(
        &scene,
        Options {
            recording: Some(path.clone()),
            metadata,
            resume: resume.as_ref().map(|(cp, _)| cp),
            // A drive that blows up is this task's outcome (the state is unstable, as a failure
            // trial counts it), recorded and reported as a skipped probe, not an error to retry.
            drive_failure_skips_probe: true,
            ..Options::default()
        },
    );
    let done = result.map_err(|e: ExecuteError| StudyError::Task {
        name: task.name.clone(),
        message: error_chain(&e),
    })?;
    let summary = serde_json::json!({
        "task": task,
        "recording": path.file_name().map(|f| f.to_string_lossy().into_owned()),
        "messages": done.recording.as_ref().map(|(_, s)| s.messages),
        "probe_skipped": done.probe_skipped,
        "resumed_from": resume.as_ref().map(|(_, from)| file_name(from)),
        "resumed_before_stage": resume.as_ref().map(|(cp, _)| cp.stage),
        "lock_taken_over": &task_lock.took_over,
    });
    std::fs::write(&marker, summary.to_string()).map_err(|e| io(&marker, e))?;
    let probe_skipped = done.probe_skipped;
    Ok(match resume {
        Some((cp, from)) => TaskRun::Resumed {
            kept,
            from,
            stage: cp.stage as usize,
            time: cp.time,
            probe_skipped,
        },
        None => TaskRun::Ran {
            kept,
            probe_skipped,
        },
    })
}

/// Told `(k, total, task, outcome)` as the k-th task of `total` ends.
pub type OnTaskDone<'a> = dyn Fn(usize, usize, &Task, &Result<TaskRun, StudyError>) + Sync + 'a;

/// Runs every task not yet done, in parallel; `done(k, total, task, outcome)` is called as each
/// ends. Tasks that fail are reported together at the end; the others still run.
pub fn run_local(dir: &Path, plan: &Plan, done: &OnTaskDone<'_>) -> Result<usize, StudyError> {
    let count = AtomicUsize::new(0);
    let total = plan.tasks.len();
    let results: Vec<Result<TaskRun, StudyError>> = plan
        .tasks
        .par_iter()
        .map(|t| {
            let r = run_task(dir, plan, t.index);
            done(count.fetch_add(1, Ordering::Relaxed) + 1, total, t, &r);
            r
        })
        .collect();
    let mut ran = 0;
    let mut errors = Vec::new();
    for r in results {
        match r {
            Ok(r) if r.ran() => ran += 1,
            Ok(_) => {}
            Err(e) => errors.push(e.to_string()),
        }
    }
    if !errors.is_empty() {
        return Err(StudyError::Task {
            name: format!("{} of {total}", errors.len()),
            message: errors.join("; "),
        });
    }
    Ok(ran)
}
