//! Speed against accuracy, measured (issue 8).
//!
//! The paper chose λ "such that a reduction of it by half makes a change of the strain
//! response less than 5 %" (Sec. II C). This module measures that trade for every knob that
//! buys speed:
//! - [`knobs`]: the knobs and the settings of each around the user's scene;
//! - [`trial`]: one run measured (cost, envelope, E, ν, α, φ, ψ, h, Love residual) and the
//!   errors of one run against another;
//! - [`pareto`]: the settings no other setting beats in both time and error, and the plot;
//! - [`report`]: the table (CSV, Markdown, JSON);
//! - [`calibrate`]: the paper's criterion automated.

pub mod calibrate;
pub mod knobs;
pub mod pareto;
pub mod report;
pub mod trial;

use serde::Serialize;

use crate::protocol::{OnProgress, Progress};
use crate::scene::Scene;

pub use knobs::{Knob, Setting};
pub use trial::{Errors, Trial, TrialError};

/// What a row's errors are measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Against {
    /// The reference run: every numerical knob at its finest.
    Reference,
    /// The largest sample (the size knob: another packing, not a numerical error).
    LargestSample,
    /// Nothing: this row is the reference.
    Itself,
}

/// One setting's run and its errors.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// None for the reference row.
    pub knob: Option<Knob>,
    pub label: String,
    /// The knob's value in this run.
    pub value: String,
    pub is_base: bool,
    pub against: Against,
    pub trial: Result<Trial, TrialError>,
    pub errors: Errors,
}

impl Row {
    pub fn wall_seconds(&self) -> Option<f64> {
        self.trial.as_ref().ok().map(|t| t.wall.as_secs_f64())
    }
}

/// The whole table.
#[derive(Clone, Debug, Serialize)]
pub struct Tradeoff {
    /// The base scene, resolved (every default filled in).
    pub base: String,
    /// The reference scene, resolved.
    pub reference: String,
    pub rows: Vec<Row>,
}

/// Why the table could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TradeoffError {
    #[error(
        "the reference run (every numerical knob at its finest) gave no complete result, so \
         there is nothing to measure errors against: {0}"
    )]
    Reference(String),
    #[error("the scene has [failure] or [study]; the tradeoff needs a scene with [[stages]]")]
    NotStages,
}

/// Told before and after each run (index from 0, of `total` distinct runs).
pub trait TradeoffObserver {
    fn start(&mut self, _index: usize, _total: usize, _what: &str) {}
    /// The running trial's progress, about five times a second.
    fn progress(&mut self, _p: &Progress<'_>) {}
    fn done(
        &mut self,
        _index: usize,
        _total: usize,
        _what: &str,
        _result: &Result<Trial, TrialError>,
    ) {
    }
}

impl TradeoffObserver for () {}

/// Runs the reference, then every setting of `knobs` around `base` (each distinct scene once,
/// one after another so that the wall times do not share the cores), and measures the errors.
pub fn run(
    base: &Scene,
    knobs: &[Knob],
    observer: &mut dyn TradeoffObserver,
) -> Result<Tradeoff, TradeoffError> {
    if base.failure.is_some() || base.study.is_some() {
        return Err(TradeoffError::NotStages);
    }
    let base = knobs::with_probe(base);
    let reference = knobs::reference(&base);
    let per_knob: Vec<Vec<Setting>> = knobs.iter().map(|&k| knobs::settings(&base, k)).collect();

    // Every distinct scene, in the order they are run: the reference first.
    let mut scenes: Vec<(Scene, String)> = vec![(reference.clone(), "reference".into())];
    for s in per_knob.iter().flatten() {
        if !scenes.iter().any(|(x, _)| *x == s.scene) {
            scenes.push((s.scene.clone(), format!("{} {}", s.knob.name(), s.label)));
        }
    }
    let total = scenes.len();
    let mut results: Vec<Result<Trial, TrialError>> = Vec::with_capacity(total);
    for (k, (scene, what)) in scenes.iter().enumerate() {
        observer.start(k, total, what);
        let mut progress = OnProgress(|p: &Progress<'_>| observer.progress(p));
        let r = trial::run(scene, Some(&mut progress));
        observer.done(k, total, what, &r);
        if k == 0 {
            match &r {
                Ok(t) if t.incomplete.is_none() => {}
                Ok(t) => {
                    return Err(TradeoffError::Reference(
                        t.incomplete.clone().unwrap_or_default(),
                    ));
                }
                Err(e) => return Err(TradeoffError::Reference(e.to_string())),
            }
        }
        results.push(r);
    }
    let result_of = |scene: &Scene| {
        let k = scenes
            .iter()
            .position(|(x, _)| x == scene)
            .expect("every scene was run");
        &results[k]
    };
    let reference_trial = results[0].as_ref().expect("checked above").clone();

    let mut rows = vec![Row {
        knob: None,
        label: "reference".into(),
        value: "all finest".into(),
        is_base: false,
        against: Against::Itself,
        trial: Ok(reference_trial.clone()),
        errors: trial::compare(&reference_trial, &reference_trial),
    }];
    for settings in &per_knob {
        // The size knob compares with its largest sample; every other with the reference.
        let (against, versus) = match settings.first().map(|s| s.knob) {
            Some(Knob::Size) => {
                let largest = settings.last().expect("at least two settings");
                (
                    Against::LargestSample,
                    result_of(&largest.scene).as_ref().ok(),
                )
            }
            _ => (Against::Reference, Some(&reference_trial)),
        };
        for s in settings {
            let trial = result_of(&s.scene).clone();
            let errors = match (&trial, versus) {
                (Ok(t), Some(v)) => trial::compare(t, v),
                _ => Errors::default(),
            };
            rows.push(Row {
                knob: Some(s.knob),
                label: s.label.clone(),
                value: s.knob.value(&s.scene),
                is_base: s.is_base,
                against,
                trial,
                errors,
            });
        }
    }
    Ok(Tradeoff {
        base: base.resolved_toml(),
        reference: reference.resolved_toml(),
        rows,
    })
}
