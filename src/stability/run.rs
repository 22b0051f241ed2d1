//! Runs one case of the matrix into a recording and classifies what happened: equilibrium with
//! its invariants met, a clear stop with a cleanly closed recording, or a violation.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::math::Real;
use crate::protocol::execute::{Options, error_chain, execute};
use crate::protocol::{Observer, Run, StageOutcome, StageReport};
use crate::record::proto::{Event, EventKind};
use crate::record::{Recording, topic};
use crate::scene::{Relaxation, Scene, SceneError};

use super::cases::Case;

/// At a relaxed end the ledger's residual must be within this fraction of its scale. The
/// engine stops a run above +½ (energy from nowhere); at a relaxed state the first-order
/// integrals have run for thousands of steps and the non-potential overlap law's share is what
/// is left: about 1 % on Table I (`tests/energy_check_first_steps.rs` prints it), so 10 % leaves
/// the extremes room without hiding books that do not balance.
pub const LEDGER_BOUND: Real = 0.1;

/// The invariants measured at the end of one relaxed stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageCheck {
    pub stage: String,
    /// Applied σ1 (MPa).
    pub sigma1: Real,
    /// max(|Love σ1 − σ1|, |Love σ3 − σ3|, |Love σ13|) / σ1.
    pub love_error: Real,
    /// The bound the relaxation criterion implies for it (see [`love_bound`]), / σ1.
    pub love_bound: Real,
    /// Ledger residual / scale.
    pub ledger: Real,
    /// Largest net force / mean contact force.
    pub unbalanced: Real,
}

/// How a case ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Every stage relaxed and every invariant held.
    Equilibrium { checks: Vec<StageCheck> },
    /// The run stopped (an engine error, a failed or not-relaxed stage) with a clear message,
    /// and the recording is complete with that message as its last event before the run end.
    Stopped { message: String },
    /// The scene was refused before anything ran (a value out of its allowed range).
    Refused { message: String },
    /// Neither: the test fails, the report marks it.
    Violation { problem: String },
}

impl Outcome {
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Equilibrium { .. } => "equilibrium",
            Outcome::Stopped { .. } => "stopped",
            Outcome::Refused { .. } => "refused",
            Outcome::Violation { .. } => "VIOLATION",
        }
    }

    /// One of the two allowed outcomes (a refusal is a stop before the start).
    pub fn allowed(&self) -> bool {
        !matches!(self, Outcome::Violation { .. })
    }

    /// Whether it is what `expect` asks for.
    pub fn matches(&self, expect: super::cases::Expect) -> bool {
        use super::cases::Expect;
        match (self, expect) {
            (Outcome::Violation { .. }, _) => false,
            (_, Expect::Either) => true,
            (Outcome::Equilibrium { .. }, Expect::Equilibrium) => true,
            (Outcome::Stopped { .. } | Outcome::Refused { .. }, Expect::Stopped) => true,
            _ => false,
        }
    }
}

/// A case's result.
#[derive(Clone, Debug)]
pub struct CaseResult {
    pub outcome: Outcome,
    pub wall: Duration,
    /// Engine steps taken (at the last recorded event).
    pub steps: u64,
    /// Simulated time at the end, t0.
    pub time: Real,
    pub recording: Option<PathBuf>,
}

/// What the observer saw at each stage end: the quantities the invariants need that the
/// stage report does not carry.
#[derive(Default)]
struct Ends {
    stages: Vec<End>,
}

/// What the invariants need at a stage end.
struct End {
    /// Mean contact force ⟨f⟩.
    mean_force: Real,
    /// Σ_p |x_p − x̄|.
    levers: Real,
    /// Σ_p m_p |x_p − x̄|².
    second_moment: Real,
    /// Every particle value finite.
    finite: bool,
}

impl Observer for Ends {
    fn stage_end(&mut self, run: &Run<'_>, _r: &StageReport) {
        let e = &run.engine;
        let p = &e.particles;
        let contacts = e.contacts();
        let mean = if contacts.is_empty() {
            0.0
        } else {
            contacts.iter().map(|c| c.force.force.norm()).sum::<Real>() / contacts.len() as Real
        };
        let n = p.len().max(1) as Real;
        let centre = p
            .position
            .iter()
            .map(|x| x.coords)
            .sum::<crate::math::Vector>()
            / n;
        let levers = p.position.iter().map(|x| (x.coords - centre).norm()).sum();
        let second_moment = (0..p.len())
            .map(|k| p.mass[k] * (p.position[k].coords - centre).norm_squared())
            .sum();
        let finite = (0..p.len()).all(|k| {
            p.position[k].coords.iter().all(|v| v.is_finite())
                && p.velocity[k].iter().all(|v| v.is_finite())
                && p.angle[k].is_finite()
                && p.omega[k].is_finite()
        });
        self.stages.push(End {
            mean_force: mean,
            levers,
            second_moment,
            finite,
        });
    }
}

/// The bound on |Love − applied| that a relaxed state guarantees (the stress of
/// `protocol::measure::love_stress`, the mean of the particle stresses). Summing ℓ ⊗ f over the
/// forces on each particle gives exactly
/// Love − applied = −(1/A) Σ_p (x_p − x̄) ⊗ (F_p − d_p),
/// F_p the net force on p and d_p = −λγ m_p v_p the boundary damping of Eq. (4) on the
/// membrane's particles, which acts on p but is not a contact or membrane force (Σ_p (F_p − d_p)
/// = 0 for a closed membrane, so any origin x̄ will do). The two tolerances of the relaxation
/// criterion bound both terms:
/// - |F_p| ≤ force_tolerance ⟨f⟩ (⟨f⟩ the mean contact force), so the first is at most
///   force_tolerance ⟨f⟩ Σ_p |x_p − x̄| / A;
/// - ½λ² Σ m v² ≤ kinetic_tolerance E_el, so by Cauchy–Schwarz the second is at most
///   γ √(2 kinetic_tolerance E_el Σ_p m_p |x_p − x̄|²) / A.
///
/// For the 5 × 5 base case the first is about 1.3 % of σ1 and the second 0.02 %; the second
/// matters for large γ (at γ = 10 the boundary dashpots of a creeping, overdamped packing carry
/// 1 % of the load while every net force is 10⁻⁴ of the mean). Both grow with the sample's size
/// (a criterion on the largest force says less about a sum over more particles).
pub fn love_bound(relaxation: &Relaxation, gamma: Real, elastic: Real, end: &EndMoments) -> Real {
    (relaxation.force_tolerance * end.mean_force * end.levers
        + gamma * (2.0 * relaxation.kinetic_tolerance * elastic * end.second_moment).sqrt())
        / end.area
}

/// The moments of a stage end that [`love_bound`] needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndMoments {
    pub mean_force: Real,
    pub levers: Real,
    pub second_moment: Real,
    pub area: Real,
}

/// Runs `case` into `dir/NAME.mcap` and classifies it. Never panics: a panic in the run is a
/// violation.
pub fn run_case(case: &Case, dir: &Path) -> CaseResult {
    let started = Instant::now();
    let scene = match Scene::from_toml_str(&case.spec.toml(), &format!("<stability {}>", case.name))
    {
        Ok(s) => s,
        Err(e) => {
            let message = e.to_string();
            let outcome = if names_key_and_range(&e) {
                Outcome::Refused { message }
            } else {
                Outcome::Violation {
                    problem: format!("the refusal does not name the key and range: {message}"),
                }
            };
            return CaseResult {
                outcome,
                wall: started.elapsed(),
                steps: 0,
                time: 0.0,
                recording: None,
            };
        }
    };
    let path = dir.join(format!("{}.mcap", file_name(&case.name)));
    let mut ends = Ends::default();
    let result = catch_unwind(AssertUnwindSafe(|| {
        execute(
            &scene,
            Options {
                recording: Some(path.clone()),
                observer: Some(&mut ends),
                ..Options::default()
            },
        )
    }));
    let wall = started.elapsed();
    let mut out = CaseResult {
        outcome: Outcome::Violation {
            problem: String::new(),
        },
        wall,
        steps: 0,
        time: 0.0,
        recording: Some(path.clone()),
    };
    let events = match read_events(&path) {
        Ok(events) => events,
        Err(problem) => {
            out.outcome = Outcome::Violation {
                problem: match result {
                    Err(_) => format!("the run panicked, and {problem}"),
                    Ok(_) => problem,
                },
            };
            return out;
        }
    };
    if let Some(last) = events.last() {
        out.steps = last.step;
        out.time = last.time;
    }
    out.outcome = match result {
        Err(panic) => Outcome::Violation {
            problem: format!("the run panicked: {}", panic_text(&panic)),
        },
        Ok(Err(err)) => {
            let message = error_chain(&err);
            classify_stop(&message, &events, EventKind::Error)
        }
        Ok(Ok(done)) => match done.summary {
            None => Outcome::Violation {
                problem: "the run returned no stage summary".into(),
            },
            Some(summary) => {
                let stopped = summary
                    .stages
                    .iter()
                    .find(|s| s.outcome != StageOutcome::Relaxed);
                match stopped {
                    Some(s) => {
                        // The run goes on after a stage that did not relax and stops after one
                        // that failed: the recording's last stage event is the last stage's.
                        let kind = match summary.stages.last().map(|l| &l.outcome) {
                            Some(StageOutcome::Failed { .. }) => EventKind::Failed,
                            Some(StageOutcome::NotRelaxed) => EventKind::NotRelaxed,
                            _ => EventKind::Relaxed,
                        };
                        let message = match &s.outcome {
                            StageOutcome::Failed { reason } => {
                                format!("stage {} ({}): failed: {reason}", s.index, s.name)
                            }
                            _ => format!(
                                "stage {} ({}): not relaxed within max_time = {} t0 \
                                     (unbalanced force {:.3e} of the mean contact force, \
                                     kinetic/elastic {:.3e}; tolerances {} and {})",
                                s.index,
                                s.name,
                                scene.numerics.relaxation.max_time,
                                s.end.unbalanced,
                                s.end.kinetic_ratio(),
                                scene.numerics.relaxation.force_tolerance,
                                scene.numerics.relaxation.kinetic_tolerance
                            ),
                        };
                        classify_stop(&message, &events, kind)
                    }
                    None => check_equilibrium(&scene, &summary.stages, &ends, &events),
                }
            }
        },
    };
    out
}

/// A stop is clear when its message says where (a step and time, or a stage) and why, and the
/// recording (complete, see [`read_events`]) ends with that event and then the run end.
fn classify_stop(message: &str, events: &[Event], kind: EventKind) -> Outcome {
    if let Err(problem) = message_is_clear(message) {
        return Outcome::Violation { problem };
    }
    let n = events.len();
    let tail = |k: usize| events.get(n.wrapping_sub(k)).map(|e| e.kind());
    if tail(1) != Some(EventKind::RunEnd) {
        return Outcome::Violation {
            problem: format!(
                "the recording's last event is {:?}, not the run end",
                tail(1)
            ),
        };
    }
    // A not-relaxed or failed stage is the last stage event; an error is the event just before
    // the run end, with the error chain as its text.
    let before = &events[n.saturating_sub(2)];
    let ok = match kind {
        EventKind::Error => before.kind() == EventKind::Error && before.message == message,
        _ => before.kind() == kind,
    };
    if !ok {
        return Outcome::Violation {
            problem: format!(
                "the event before the run end is {:?} \"{}\", expected {kind:?}",
                before.kind(),
                before.message
            ),
        };
    }
    Outcome::Stopped {
        message: message.to_string(),
    }
}

/// Says where (`step N`, or `stage N`) and why (one of the causes the engine and the stage
/// loop give).
pub fn message_is_clear(message: &str) -> Result<(), String> {
    let has_step = message.contains("step ") && message.contains("t = ");
    let has_stage = message.contains("stage ");
    if !(has_step || has_stage) {
        return Err(format!("the message names no step or stage: {message}"));
    }
    const CAUSES: [&str; 8] = [
        "likely cause",
        "exceeds the cap",
        "left the packing",
        "no equilibrium",
        "not relaxed within",
        "external loading failed",
        "stopped:",
        "failed:",
    ];
    if !CAUSES.iter().any(|c| message.contains(c)) {
        return Err(format!("the message gives no cause: {message}"));
    }
    Ok(())
}

/// A refusal is clear when it lists the offending keys with their values and allowed ranges.
fn names_key_and_range(e: &SceneError) -> bool {
    match e {
        SceneError::Invalid { problems, .. } => {
            !problems.is_empty()
                && problems
                    .iter()
                    .all(|p| !p.key.is_empty() && !p.value.is_empty() && !p.allowed.is_empty())
        }
        _ => false,
    }
}

fn check_equilibrium(
    scene: &Scene,
    stages: &[StageReport],
    ends: &Ends,
    events: &[Event],
) -> Outcome {
    let relaxation = &scene.numerics.relaxation;
    let k_n = scene.material.k_n_mpa;
    let mut checks = Vec::new();
    if ends.stages.len() != stages.len() {
        return Outcome::Violation {
            problem: format!(
                "{} stage ends observed for {} stages",
                ends.stages.len(),
                stages.len()
            ),
        };
    }
    for (s, end) in stages.iter().zip(&ends.stages) {
        let finite = end.finite;
        let m = &s.end;
        let l = &m.ledger;
        let numbers = [
            m.applied.0,
            m.applied.1,
            m.love[(0, 0)],
            m.love[(0, 1)],
            m.love[(1, 0)],
            m.love[(1, 1)],
            m.gradient[(0, 0)],
            m.gradient[(0, 1)],
            m.gradient[(1, 0)],
            m.gradient[(1, 1)],
            m.extents.0,
            m.extents.1,
            m.area,
            m.coordination,
            m.void_ratio,
            m.unbalanced,
            l.kinetic_translation,
            l.kinetic_rotation,
            l.elastic_normal,
            l.elastic_tangential,
            l.dissipated_viscous,
            l.dissipated_sliding,
            l.external_work,
            l.initial,
        ];
        if !finite || numbers.iter().any(|v| !v.is_finite()) {
            return Outcome::Violation {
                problem: format!(
                    "{}: a number is not finite at the relaxed end (particles finite: {finite}; \
                     measurement {numbers:?})",
                    s.name
                ),
            };
        }
        let (s1, s3) = m.applied;
        let error = (m.love[(1, 1)] - s1)
            .abs()
            .max((m.love[(0, 0)] - s3).abs())
            .max(m.love[(0, 1)].abs());
        // The membrane's own balance is exact up to round-off.
        let moments = EndMoments {
            mean_force: end.mean_force,
            levers: end.levers,
            second_moment: end.second_moment,
            area: m.area,
        };
        let bound =
            love_bound(relaxation, scene.material.gamma, l.elastic(), &moments) + 1e-12 * s1.abs();
        let check = StageCheck {
            stage: s.name.clone(),
            sigma1: s1 * k_n,
            love_error: error / s1,
            love_bound: bound / s1,
            ledger: l.relative_residual(),
            unbalanced: m.unbalanced,
        };
        if !(error <= bound) {
            return Outcome::Violation {
                problem: format!(
                    "{}: |Love − applied| = {:.3e} σ1 exceeds the bound {:.3e} σ1 the relaxation \
                     criterion implies (Love σ1 {:.6e}, σ3 {:.6e}, σ13 {:.3e}; applied {:.6e}, \
                     {:.6e})",
                    s.name,
                    check.love_error,
                    check.love_bound,
                    m.love[(1, 1)],
                    m.love[(0, 0)],
                    m.love[(0, 1)],
                    s1,
                    s3
                ),
            };
        }
        if !(check.ledger.abs() <= LEDGER_BOUND) {
            return Outcome::Violation {
                problem: format!(
                    "{}: ledger residual {:.3e} of its scale {:.3e} (bound {LEDGER_BOUND})",
                    s.name,
                    check.ledger,
                    l.scale()
                ),
            };
        }
        checks.push(check);
    }
    let n = events.len();
    let last_two: Vec<EventKind> = events[n.saturating_sub(2)..]
        .iter()
        .map(|e| e.kind())
        .collect();
    if last_two != [EventKind::Relaxed, EventKind::RunEnd] {
        return Outcome::Violation {
            problem: format!("the recording ends with {last_two:?}, not Relaxed, RunEnd"),
        };
    }
    Outcome::Equilibrium { checks }
}

/// The recording's events, if it reads as complete (footer and summary, nothing truncated).
fn read_events(path: &Path) -> Result<Vec<Event>, String> {
    let rec = Recording::open(path).map_err(|e| format!("the recording cannot be opened: {e}"))?;
    if !rec.is_complete() || !rec.has_summary() || rec.truncation().is_some() {
        return Err(format!(
            "the recording {} was not closed cleanly (complete {}, summary {}, truncation {:?})",
            path.display(),
            rec.is_complete(),
            rec.has_summary(),
            rec.truncation()
        ));
    }
    rec.messages::<Event>(topic::EVENTS)
        .map(|item| item.map(|(_, e)| e))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("the recording's events cannot be read: {e}"))
}

fn panic_text(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "(no message)".into())
}

/// `name` with what a file name should not hold replaced.
pub fn file_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.=".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}
