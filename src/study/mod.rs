//! A study: the paper's programme over several samples and stress states (Sec. IV), as a plan
//! of independent tasks, each one run with its own recording, then merged into one report.
//!
//! - [`Plan`]: from a scene with `[study]`, one probe task per (seed, p, q) and one failure task
//!   per (seed, failure pressure); written to `manifest.json` in the study directory.
//! - [`run_task`]: runs exactly one task into `tasks/<name>/run.mcap`. A task is done when its
//!   `done.json` exists (written after its recording was closed); running a done task again does
//!   nothing, so an interrupted study resumes where it stopped.
//! - [`run_local`]: every task not yet done, in parallel (rayon), then [`report::merge`].

pub mod report;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::protocol::execute::{ExecuteError, Options, error_chain, execute};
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

/// Runs task `index` of the plan in `dir`, unless it is done. Returns whether it ran.
pub fn run_task(dir: &Path, plan: &Plan, index: usize) -> Result<bool, StudyError> {
    let task = plan.task(index)?;
    if is_done(dir, task) {
        return Ok(false);
    }
    let scene = task_scene(&plan.scene()?, task);
    let tdir = task_dir(dir, task);
    std::fs::create_dir_all(&tdir).map_err(|e| io(&tdir, e))?;
    let path = task_recording(dir, task);
    let result = execute(
        &scene,
        Options {
            recording: Some(path.clone()),
            metadata: [
                ("study_task".to_string(), task.name.clone()),
                ("study_index".to_string(), index.to_string()),
            ]
            .into_iter()
            .collect(),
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
    });
    let marker = tdir.join("done.json");
    std::fs::write(&marker, summary.to_string()).map_err(|e| io(&marker, e))?;
    Ok(true)
}

/// Runs every task not yet done, in parallel; `done(k, total, task)` is called as each ends.
/// Tasks that fail are reported together at the end; the others still run.
pub fn run_local(
    dir: &Path,
    plan: &Plan,
    done: &(dyn Fn(usize, usize, &Task) + Sync),
) -> Result<usize, StudyError> {
    let count = AtomicUsize::new(0);
    let total = plan.tasks.len();
    let results: Vec<Result<bool, StudyError>> = plan
        .tasks
        .par_iter()
        .map(|t| {
            let r = run_task(dir, plan, t.index);
            done(count.fetch_add(1, Ordering::Relaxed) + 1, total, t);
            r
        })
        .collect();
    let mut ran = 0;
    let mut errors = Vec::new();
    for r in results {
        match r {
            Ok(true) => ran += 1,
            Ok(false) => {}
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
