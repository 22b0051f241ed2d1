//! The Rerun side: items as archetypes on the `step` and `sim_time` timelines, the default
//! blueprint, and the two ways out (an `.rrd` file, or a spawned viewer).

use std::path::{Path, PathBuf};

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, Spatial2DView,
    TextLogView, TimePanel, TimeSeriesView,
};
use rerun::{
    Arrows2D, Color, LineStrips2D, Points2D, Radius, RecordingStream, RecordingStreamBuilder,
    Scalars, SeriesLines, TextLog, TimeCell, Transform3D,
};

use super::item::{Item, Level, Plot, Radii, Stamp, Strips, entity};
use super::{Sink, VizError};

/// Application id: the viewer keeps one blueprint per application.
pub const APPLICATION_ID: &str = "polypack";

/// The children of [`entity::WORLD`] that hold every layer: each is flipped so that y points up.
const Y_UP: [&str; 4] = [
    entity::POLYGONS,
    entity::FORCE_CHAINS,
    "world/contacts",
    "world/membrane",
];

/// Draw order in the sample plane, back to front.
const ORDER_POLYGONS: f32 = 10.0;
const ORDER_MEMBRANE: f32 = 20.0;
const ORDER_CHAINS: f32 = 30.0;
const ORDER_CONTACTS: f32 = 40.0;
const ORDER_SLIDING: f32 = 45.0;
const ORDER_LOADS: f32 = 50.0;

/// Where the converted recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// An `.rrd` file.
    Save(PathBuf),
    /// A viewer spawned from `rerun` on PATH (or one already listening on its port).
    Spawn,
}

/// A Rerun recording stream fed with converted items.
pub struct RerunSink {
    rec: RecordingStream,
    spawned: bool,
    /// The first logging error; logging goes on, [`RerunSink::finish`] reports it.
    error: Option<String>,
}

impl RerunSink {
    /// Opens the stream (the blueprint goes first) and logs what never changes: the plots'
    /// series names and colours. `span` is the simulated time the recording covers (t0), for
    /// the playback speed.
    pub fn new(
        target: &Target,
        recording_name: &str,
        span: Option<f64>,
    ) -> Result<RerunSink, VizError> {
        let builder = RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_name(recording_name)
            .with_default_blueprint(blueprint(span));
        let rec = match target {
            Target::Save(path) => builder
                .save(path)
                .map_err(|e| VizError::Viewer(format!("cannot write {}: {e}", path.display())))?,
            Target::Spawn => {
                if viewer_on_path().is_none() {
                    return Err(VizError::Viewer(NO_VIEWER.to_owned()));
                }
                builder
                    .spawn()
                    .map_err(|e| VizError::Viewer(format!("cannot start the viewer: {e}")))?
            }
        };
        // Only the recording's own timelines: not the wall clock of the conversion.
        rec.set_log_time_enabled(false);
        let mut sink = RerunSink {
            rec,
            spawned: *target == Target::Spawn,
            error: None,
        };
        // Rerun's 2D views draw y down (image coordinates); the sample's axis 1 points up.
        for layer in Y_UP {
            let result = sink
                .rec
                .log_static(layer, &Transform3D::from_scale([1.0, -1.0, 1.0]));
            sink.note(result);
        }
        for plot in Plot::ALL {
            let series = plot.series();
            let lines = SeriesLines::new()
                .with_names(series.iter().map(|(name, _)| *name))
                .with_colors(series.iter().map(|(_, c)| Color::from(*c)));
            let result = sink.rec.log_static(plot.entity(), &lines);
            sink.note(result);
        }
        Ok(sink)
    }

    /// Flushes everything and closes the stream (for a file: writes its footer).
    pub fn finish(self) -> Result<(), VizError> {
        let RerunSink {
            rec,
            spawned,
            error,
        } = self;
        if let Some(error) = error {
            return Err(VizError::Viewer(format!("cannot log to Rerun: {error}")));
        }
        rec.flush_blocking().map_err(|e| {
            let hint = if spawned {
                " (did the viewer start? It needs a display; without one, write a file with \
                 `--save OUT.rrd`)"
            } else {
                ""
            };
            VizError::Viewer(format!("cannot write the Rerun stream: {e}{hint}"))
        })?;
        rec.disconnect();
        Ok(())
    }

    fn note<E: std::fmt::Display>(&mut self, result: Result<(), E>) {
        if let Err(e) = result
            && self.error.is_none()
        {
            self.error = Some(e.to_string());
        }
    }
}

impl Sink for RerunSink {
    fn emit(&mut self, stamp: Stamp, item: Item) {
        let rec = &self.rec;
        rec.set_time_sequence("step", stamp.step.min(i64::MAX as u64) as i64);
        rec.set_time(
            "sim_time",
            TimeCell::from_duration_nanos(stamp.log_time.min(i64::MAX as u64) as i64),
        );
        let path = item.entity();
        let result = match item {
            Item::Polygons(s) => rec.log(path, &strips(s, ORDER_POLYGONS)),
            Item::ForceChains(s) => rec.log(path, &strips(s, ORDER_CHAINS)),
            Item::MembraneA(s) | Item::MembraneB(s) => rec.log(path, &strips(s, ORDER_MEMBRANE)),
            Item::ContactPoints(p) | Item::SlidingContacts(p) => {
                let order = if path == entity::SLIDING {
                    ORDER_SLIDING
                } else {
                    ORDER_CONTACTS
                };
                rec.log(
                    path,
                    &Points2D::new(p.positions)
                        .with_colors([Color::from(p.color)])
                        .with_radii([Radius::new_ui_points(p.radius)])
                        .with_draw_order(order),
                )
            }
            Item::MembraneLoads(a) => rec.log(
                path,
                &Arrows2D::from_vectors(a.vectors)
                    .with_origins(a.origins)
                    .with_colors(a.colors.into_iter().map(Color::from))
                    .with_radii([Radius::new_ui_points(1.0)])
                    .with_draw_order(ORDER_LOADS),
            ),
            Item::Series(_, values) => rec.log(path, &Scalars::new(values)),
            Item::Event { text, level } => rec.log(
                path,
                &TextLog::new(text).with_level(match level {
                    Level::Info => rerun::TextLogLevel::INFO,
                    Level::Warn => rerun::TextLogLevel::WARN,
                    Level::Error => rerun::TextLogLevel::ERROR,
                }),
            ),
        };
        self.note(result);
    }
}

fn strips(s: Strips, order: f32) -> LineStrips2D {
    let colors = s.colors.into_iter().map(Color::from);
    let lines = LineStrips2D::new(s.strips)
        .with_colors(colors)
        .with_draw_order(order);
    match s.radii {
        Radii::UiPoints(r) => lines.with_radii([Radius::new_ui_points(r)]),
        Radii::Each(r) => lines.with_radii(r.into_iter().map(Radius::new_scene_units)),
    }
}

/// Playing the whole recording takes about this long (seconds of wall time).
const PLAYBACK_SECONDS: f64 = 20.0;

/// The default layout: the sample plane on the left, the plots in a grid on the right with the
/// events, side panels collapsed; the time panel on `sim_time`, following the newest data (a
/// file opens at its end), at a speed that plays `span` (t0) in about [`PLAYBACK_SECONDS`].
pub fn blueprint(span: Option<f64>) -> Blueprint {
    let plane = Spatial2DView::new("sample").with_origin(entity::WORLD);
    let mut plots: Vec<ContainerLike> = Plot::ALL
        .iter()
        .map(|p| {
            TimeSeriesView::new(p.title())
                .with_origin(p.entity())
                .into()
        })
        .collect();
    plots.push(
        TextLogView::new("events")
            .with_origin(entity::EVENTS)
            .into(),
    );
    let mut time = TimePanel::new()
        .with_state(PanelState::Collapsed)
        .with_timeline("sim_time")
        .with_play_state(PlayState::Following);
    if let Some(span) = span.filter(|s| *s > 0.0 && s.is_finite()) {
        time = time.with_playback_speed(span / PLAYBACK_SECONDS);
    }
    Blueprint::new(
        Horizontal::new([plane.into(), Grid::new(plots).with_grid_columns(2).into()])
            .with_column_shares([1.0, 1.0]),
    )
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(time)
}

const NO_VIEWER: &str = "no `rerun` viewer on PATH: install it with `pip install rerun-sdk==0.36.3` \
     (the viewer's version must match), or write a file with `--save OUT.rrd` and open it later \
     with `rerun OUT.rrd`";

/// The `rerun` executable on PATH, if any.
pub fn viewer_on_path() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("rerun"))
        .find(|candidate| is_executable(candidate))
}

fn is_executable(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        path.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        path.is_file()
    }
}
