//! A whole scene run into its recording, whatever its protocol: the stages (with an optional
//! resume from a checkpoint), the probe of `[probe]` after them, or the failure search of
//! `[failure]`. The command line and the study runner both come through here; they differ only
//! in the observer they pass for progress.
//!
//! Nothing is lost when something fails: the recording is closed cleanly with the error as its
//! last event, and the error is returned.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::record::{Frame, RecordError, RecordingStats, proto, topic};
use crate::scene::Scene;

use super::capture::{self, RecordingObserver, RestoreError};
use super::failure::{self, Bisection};
use super::probe::{self, Base, Direction, ProbeError};
use super::runner::{Observer, Progress, Run, RunError, RunSummary, StageReport};

/// What to run and where to write it.
pub struct Options<'a> {
    /// The recording's path; None runs without one.
    pub recording: Option<PathBuf>,
    /// Extra metadata for the recording.
    pub metadata: BTreeMap<String, String>,
    /// Continue from this checkpoint (stage protocols only).
    pub resume: Option<&'a proto::Checkpoint>,
    /// Told about stages, steps and progress (the recording observer is added by the runner).
    pub observer: Option<&'a mut dyn Observer>,
    /// Called as each probe direction or failure trial ends (from any thread).
    pub on_probe_direction: Option<&'a (dyn Fn(&Direction) + Sync)>,
    pub on_failure_trial: Option<&'a (dyn Fn(&proto::FailureTrial) + Sync)>,
    /// For a scene with a probe: a numerical blow-up in the stages before it (the drive) is an
    /// outcome, "probe skipped: the drive failed: …", not an error — as a failure trial counts
    /// a blow-up as not stable. The study's probe tasks ask for it; `polypack run` does not, so
    /// that a blow-up there stops with its error and remedy.
    pub drive_failure_skips_probe: bool,
}

impl Default for Options<'_> {
    fn default() -> Self {
        Options {
            recording: None,
            metadata: BTreeMap::new(),
            resume: None,
            observer: None,
            on_probe_direction: None,
            on_failure_trial: None,
            drive_failure_skips_probe: false,
        }
    }
}

/// What a run produced.
#[derive(Debug, Default)]
pub struct Executed {
    /// The stages (None for a failure search).
    pub summary: Option<RunSummary>,
    /// The probe's recorded states (BASE first), when the scene has a probe and its stages
    /// relaxed.
    pub probe: Option<Vec<proto::ProbeState>>,
    /// Why the probe was skipped (also recorded as a PROBE_SKIPPED event).
    pub probe_skipped: Option<String>,
    /// The failure search, per pressure.
    pub failure: Option<Vec<Bisection>>,
    pub recording: Option<(PathBuf, RecordingStats)>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum ExecuteError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Probe(#[from] ProbeError),
    /// The message includes the restore's reason: it is not also a `source`, so that
    /// [`error_chain`] does not say it twice.
    #[error("cannot resume: {0}")]
    Resume(RestoreError),
    #[error("recording {}: {source}", path.display())]
    Record {
        path: PathBuf,
        #[source]
        source: RecordError,
    },
}

/// Forwards every observer call to the recording (if any) and to the caller's observer.
struct Tee<'a, 'b> {
    recording: Option<&'a mut RecordingObserver>,
    other: Option<&'a mut (dyn Observer + 'b)>,
}

impl Observer for Tee<'_, '_> {
    fn stage_start(&mut self, run: &Run<'_>, stage: usize) {
        if let Some(r) = self.recording.as_deref_mut() {
            r.stage_start(run, stage);
        }
        if let Some(o) = self.other.as_deref_mut() {
            o.stage_start(run, stage);
        }
    }
    fn step(&mut self, run: &Run<'_>) {
        if let Some(r) = self.recording.as_deref_mut() {
            r.step(run);
        }
        if let Some(o) = self.other.as_deref_mut() {
            o.step(run);
        }
    }
    fn progress(&mut self, p: &Progress<'_>) {
        if let Some(o) = self.other.as_deref_mut() {
            o.progress(p);
        }
    }
    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        if let Some(rec) = self.recording.as_deref_mut() {
            rec.stage_end(run, r);
        }
        if let Some(o) = self.other.as_deref_mut() {
            o.stage_end(run, r);
        }
    }
    fn halt(&self) -> Option<String> {
        self.recording
            .as_deref()
            .and_then(|r| r.halt())
            .or_else(|| self.other.as_deref().and_then(|o| o.halt()))
    }
}

/// Runs `scene` (as given: call [`Scene::with_probe_hold`] first for a probe scene) with
/// `options`.
pub fn execute(scene: &Scene, mut options: Options<'_>) -> Result<Executed, ExecuteError> {
    let mut run = Run::new(scene)?;
    let mut recording = match &options.recording {
        Some(path) => {
            let mut rec = RecordingObserver::create(path, scene, options.metadata.clone())
                .map_err(|source| ExecuteError::Record {
                    path: path.clone(),
                    source,
                })?;
            rec.start(&run);
            Some((rec, path.clone()))
        }
        None => None,
    };
    let result = body(scene, &mut run, &mut recording, &mut options);
    let (mut rec, path) = match recording {
        Some(r) => r,
        None => return result,
    };
    match result {
        Ok(mut done) => {
            let mut message = match (&done.summary, &done.failure) {
                (Some(s), _) => format!(
                    "run ended: last stage {}",
                    s.stages.last().map_or("no stage", |r| r.outcome.label())
                ),
                (None, Some(_)) => "failure search ended".into(),
                _ => "run ended".into(),
            };
            if let Some(why) = &done.probe_skipped {
                message.push_str(&format!("; probe skipped: {why}"));
            }
            let stats = rec
                .finish(&run, message)
                .map_err(|source| ExecuteError::Record {
                    path: path.clone(),
                    source,
                })?;
            done.recording = Some((path, stats));
            Ok(done)
        }
        Err(err) => {
            let stage = run.cursor().map_or(0, |c| c.stage);
            rec.error_event(&run, stage, error_chain(&err));
            // The error that stopped the run is the one to report; a second one from closing
            // the file is secondary.
            let _ = rec.finish(&run, "stopped by an error".into());
            Err(err)
        }
    }
}

fn body(
    scene: &Scene,
    run: &mut Run<'_>,
    recording: &mut Option<(RecordingObserver, PathBuf)>,
    options: &mut Options<'_>,
) -> Result<Executed, ExecuteError> {
    if let Some(search) = &scene.failure {
        let none = |_: &proto::FailureTrial| {};
        let done = options.on_failure_trial.unwrap_or(&none);
        let bisections = failure::search(scene, search, done)?;
        if let Some((rec, _)) = recording.as_mut() {
            // Every trial is its own run from t = 0: all are logged at t = 0, in pressure order.
            for t in bisections.iter().flat_map(|b| &b.trials) {
                rec.log(topic::FAILURE, 0.0, Frame::Trial(Box::new(t.clone())));
            }
        }
        return Ok(Executed {
            failure: Some(bisections),
            ..Executed::default()
        });
    }
    let first = match options.resume {
        Some(cp) => capture::restore_checkpoint(run, cp).map_err(ExecuteError::Resume)?,
        None => 0,
    };
    let result = {
        let mut tee = Tee {
            recording: recording.as_mut().map(|(r, _)| r),
            other: options.observer.as_deref_mut(),
        };
        match options.resume {
            Some(_) => run.run_from(first, &mut tee),
            None => run.run_all(&mut tee),
        }
    };
    let summary = match result {
        Ok(summary) => summary,
        Err(err @ RunError::Dynamics { .. })
            if scene.probe.is_some() && options.drive_failure_skips_probe =>
        {
            let why = format!("the drive failed: numerical blow-up: {}", error_chain(&err));
            if let Some((rec, _)) = recording.as_mut() {
                let stage = run.cursor().map_or(0, |c| c.stage);
                rec.error_event(run, stage, error_chain(&err));
                skipped_event(rec, run, stage, &why);
            }
            return Ok(Executed {
                probe_skipped: Some(why),
                ..Executed::default()
            });
        }
        Err(err) => return Err(err.into()),
    };
    let mut done = Executed::default();
    if let Some(p) = &scene.probe {
        match summary.stages.last() {
            Some(last) if summary.relaxed() => {
                let none = |_: &Direction| {};
                let on_done = options.on_probe_direction.unwrap_or(&none);
                let (base, states) = probe::run_probe(run, last, p, on_done)?;
                let all = probe_messages(base, states);
                if let Some((rec, _)) = recording.as_mut() {
                    // The directions are parallel branches from the base time, so their own
                    // times overlap; every /probe message is logged at the base time, which
                    // keeps the recording in time order. Each message's state.time is its
                    // branch's own time.
                    let t_base = run.engine.time();
                    for s in &all {
                        rec.log(topic::PROBE, t_base, Frame::Probe(Box::new(s.clone())));
                    }
                }
                done.probe = Some(all);
            }
            _ => {
                let why = "the stages did not all relax, so the probe has no base state";
                if let Some((rec, _)) = recording.as_mut() {
                    let stage = summary.stages.last().map_or(0, |r| r.index);
                    skipped_event(rec, run, stage, why);
                }
                done.probe_skipped = Some(why.into());
            }
        }
    }
    done.summary = Some(summary);
    Ok(done)
}

/// Records that the probe was skipped, and why.
fn skipped_event(rec: &mut RecordingObserver, run: &Run<'_>, stage: usize, why: &str) {
    let e = capture::event(run, proto::EventKind::ProbeSkipped, stage, why.to_string());
    rec.log(topic::EVENTS, run.engine.time(), Frame::Event(e));
}

fn probe_messages(base: Base, states: Vec<Vec<proto::ProbeState>>) -> Vec<proto::ProbeState> {
    let mut all = vec![base.state];
    all.extend(states.into_iter().flatten());
    all
}

/// An error with its sources, `outer: inner: …` (what the recording's error event says).
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// `dir/name`, for callers that build recording paths.
pub fn recording_path(dir: &Path, scene: &Scene) -> PathBuf {
    dir.join(&scene.recording.file)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{IntegratorKind, SnapshotMismatch};
    use crate::protocol::loading::LoadingError;

    #[test]
    fn a_refused_resume_gives_its_reason_once() {
        let cases = [
            (
                RestoreError::NoParticles,
                "cannot resume: the checkpoint has no particle states",
            ),
            (
                "rk4".parse::<IntegratorKind>().unwrap_err().into(),
                "cannot resume: unknown integrator \"rk4\"; allowed: \"gear5\", \"verlet\"",
            ),
            (
                SnapshotMismatch::Integrator {
                    snapshot: IntegratorKind::Verlet,
                    scene: IntegratorKind::Gear5,
                }
                .into(),
                "cannot resume: the checkpoint was taken with integrator verlet, the scene uses \
                 gear5",
            ),
            (
                LoadingError::StateReference {
                    nodes: 3,
                    membrane: 4,
                }
                .into(),
                "cannot resume: the membrane state has 3 reference nodes for a membrane of 4",
            ),
            (
                LoadingError::Membrane(crate::membrane::MembraneError::NoParticles).into(),
                "cannot resume: membrane: no particles: the membrane needs at least one polygon",
            ),
        ];
        for (reason, text) in cases {
            let err = ExecuteError::Resume(reason);
            assert_eq!(err.to_string(), text);
            assert_eq!(error_chain(&err), text);
        }
    }
}
