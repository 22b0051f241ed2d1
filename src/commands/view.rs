//! `polypack view REC.mcap [--save OUT.rrd]`: the recording in the Rerun viewer (docs/design.md §6,
//! `polypack::viz`). Without `--save` it spawns `rerun` from PATH. Built only with the `viewer`
//! feature; without it the command says how to get it.

use std::process::ExitCode;

use crate::cli::ViewArgs;

#[cfg(not(feature = "viewer"))]
pub fn run(args: &ViewArgs, _quiet: bool) -> anyhow::Result<ExitCode> {
    let _ = args;
    anyhow::bail!("{NOT_BUILT}")
}

/// What a build without the feature says.
#[cfg(not(feature = "viewer"))]
const NOT_BUILT: &str = "this polypack was built without the Rerun viewer. Build it with the \
     `viewer` feature, e.g. `cargo build --release --features viewer` (about 8 minutes: it \
     compiles the Rerun SDK) or `cargo install --path . --features viewer`, then run `polypack \
     view` again. To look at the recording itself: `polypack info REC.mcap`";

#[cfg(feature = "viewer")]
pub fn run(args: &ViewArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    use std::time::Instant;

    use anyhow::Context;
    use indicatif::{ProgressBar, ProgressStyle};

    use polypack::record::{Recording, sim_time, topic};
    use polypack::viz::{self, ColorBy, Options, Progress, RerunSink, Target};

    use crate::cli::ViewColor;

    let recording = Recording::open(&args.path)?;
    let path = recording.path().display().to_string();
    if let Some(t) = recording.truncation() {
        eprintln!(
            "warning: {path} is {t}. Every complete chunk before byte {} is converted.",
            t.valid_bytes
        );
    }
    let options = Options {
        color_by: match args.color {
            ViewColor::Id => ColorBy::Id,
            ViewColor::Speed => ColorBy::Speed,
            ViewColor::Pressure => ColorBy::Pressure,
            ViewColor::Coordination => ColorBy::Coordination,
        },
        every: args.every,
        from: args.from,
        to: args.to,
    };
    options.validate()?;
    let target = match &args.save {
        Some(out) => Target::Save(out.clone()),
        None => Target::Spawn,
    };
    let name = args
        .path
        .file_stem()
        .map_or_else(|| path.clone(), |s| s.to_string_lossy().into_owned());
    let span = recording
        .statistics()
        .and_then(|s| s.time_span)
        .map(|(a, b)| {
            let start = sim_time(a).max(args.from.unwrap_or(f64::NEG_INFINITY));
            let end = sim_time(b).min(args.to.unwrap_or(f64::INFINITY));
            end - start
        });
    let mut sink = RerunSink::new(&target, &name, span)?;

    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::no_length();
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} messages, {msg}",
            )
            .expect("a valid template"),
        );
        bar
    };
    let started = Instant::now();
    let summary = viz::convert(&recording, &options, &mut sink, &mut |p: Progress| {
        if let Some(total) = p.total {
            bar.set_length(total);
        }
        bar.set_position(p.messages);
        bar.set_message(format!("t = {:.4} t0", sim_time(p.log_time)));
    })
    .with_context(|| format!("cannot convert {path}"))?;
    bar.finish_and_clear();
    sink.finish()?;
    let wall = started.elapsed().as_secs_f64();

    if !quiet {
        let span = match (summary.first, summary.last) {
            (Some(a), Some(b)) => format!(
                "steps {} … {}, t = {} … {} t0",
                a.step,
                b.step,
                sim_time(a.log_time),
                sim_time(b.log_time)
            ),
            _ => "no messages in the time range".to_owned(),
        };
        let dest = match &target {
            Target::Save(out) => format!("wrote {}", out.display()),
            Target::Spawn => "sent to the viewer".to_owned(),
        };
        // The whole file was read only without a time range.
        let rate = if args.from.is_none() && args.to.is_none() {
            format!(
                ", {:.1} MB/s",
                summary.file_bytes as f64 / 1e6 / wall.max(1e-9)
            )
        } else {
            String::new()
        };
        eprintln!(
            "{dest}: {} particle, {} contact, {} membrane frames, {} states, {} events ({span}); \
             {} recorded time points in {wall:.1} s ({:.0} per second{rate})",
            summary.count(topic::PARTICLES),
            summary.count(topic::CONTACTS),
            summary.count(topic::MEMBRANE),
            summary.count(topic::STATE),
            summary.count(topic::EVENTS),
            summary.steps,
            summary.steps as f64 / wall.max(1e-9),
        );
    }
    if let Some(t) = &summary.truncation {
        let last = summary.last.map_or_else(
            || "nothing".to_owned(),
            |s| format!("up to t = {} t0 (step {})", sim_time(s.log_time), s.step),
        );
        eprintln!(
            "warning: {path} is truncated: converted {last}, the last complete chunk before byte \
             {} of {}; the {} bytes after it are lost",
            t.valid_bytes, t.total_bytes, t.lost_bytes
        );
    }
    if let Some(first) = summary.corrupt.first() {
        anyhow::bail!(
            "{path} is damaged: {first} ({} damaged part(s) in all); everything else was converted",
            summary.corrupt.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}
