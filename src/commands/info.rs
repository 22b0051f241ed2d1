//! `polypack info REC.mcap`: what a recording holds (topics, time span, sizes by topic, the
//! events, metadata, attachments) and whether it is whole. A truncated file gets a warning with
//! the bytes lost; a file with nothing readable, or damaged data, a non-zero exit.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::process::ExitCode;

use polypack::record::proto::{Event, EventKind, Gap};
use polypack::record::{Recording, Scan, TIME_SCALE, sim_time, topic};

use crate::cli::InfoArgs;

/// Events listed in full; past this many only a count is printed.
const MAX_EVENTS: usize = 200;

pub fn run(args: &InfoArgs, _quiet: bool) -> anyhow::Result<ExitCode> {
    let recording = Recording::open(&args.path)?;
    let scan = recording.scan()?;
    let mut events = Vec::new();
    let mut event_error = None;
    for item in recording.messages::<Event>(topic::EVENTS) {
        match item {
            Ok(event) => events.push(event),
            // The scan already reports damaged chunks; keep the first error for the exit code.
            Err(err) => {
                event_error.get_or_insert(err);
            }
        }
    }

    let mut gaps = Vec::new();
    for item in recording.messages::<Gap>(topic::GAPS) {
        match item {
            Ok(gap) => gaps.push(gap),
            Err(err) => {
                event_error.get_or_insert(err);
            }
        }
    }

    let text = report(&recording, &scan, &events, &gaps);
    match io::stdout().lock().write_all(text.as_bytes()) {
        Err(err) if err.kind() != io::ErrorKind::BrokenPipe => {
            return Err(anyhow::Error::new(err).context("cannot write the report to stdout"));
        }
        _ => {}
    }

    let path = recording.path().display();
    if let Some(t) = recording.truncation() {
        eprintln!(
            "warning: {path} is {t}. Every complete chunk before byte {} was read.",
            t.valid_bytes
        );
    }
    let dropped: u64 = gaps.iter().map(|(_, g)| g.frames).sum();
    if dropped > 0 {
        eprintln!(
            "warning: {path} lacks {dropped} frames that the recorder dropped while it was behind \
             the engine ({} gaps, listed under \"gaps\")",
            gaps.len()
        );
    }
    if let Some(first) = scan.damage.first() {
        let more = match scan.damage.len() {
            1 => String::new(),
            n => format!(" ({} more damaged records are listed above)", n - 1),
        };
        anyhow::bail!("{path} is corrupt at {first}{more}");
    }
    if let Some(err) = event_error {
        return Err(err.into());
    }
    if scan.statistics.messages == 0 && recording.truncation().is_some() {
        anyhow::bail!(
            "no message of {path} could be read: the file ends before its first complete chunk"
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn report(
    recording: &Recording,
    scan: &Scan,
    events: &[(u64, Event)],
    gaps: &[(u64, Gap)],
) -> String {
    let mut out = String::new();
    let mut row = |name: &str, value: String| {
        let _ = writeln!(out, "{name:<12} {value}");
    };
    row("recording", recording.path().display().to_string());
    let state = match (recording.is_complete(), recording.has_summary()) {
        (true, true) => "finished, with summary and index",
        (true, false) => "finished, summary missing or damaged (scanned)",
        (false, _) => "NOT finished (no footer): scanned, see the warning",
    };
    row(
        "size",
        format!(
            "{} ({} bytes), {state}",
            bytes(recording.file_bytes()),
            recording.file_bytes()
        ),
    );
    let meta = recording.run_metadata();
    let get = |key: &str| meta.and_then(|m| m.get(key)).map(String::as_str);
    row(
        "program",
        format!(
            "{} {}, schema {} (written by {})",
            get("program").unwrap_or("?"),
            get("program_version").unwrap_or("?"),
            get("schema_version").unwrap_or("?"),
            if recording.library().is_empty() {
                "?"
            } else {
                recording.library()
            },
        ),
    );
    if let Some(seed) = get("seed") {
        row("seed", seed.to_owned());
    }
    if let Some(scene) = get("scene_name") {
        row("scene", scene.to_owned());
    }
    let stats = &scan.statistics;
    row(
        "time",
        match stats.time_span {
            Some((a, b)) => format!(
                "{} … {} t0 ({})",
                sim_time(a),
                sim_time(b),
                get("time_scale").unwrap_or(TIME_SCALE)
            ),
            None => "no messages".to_owned(),
        },
    );
    let compression = if scan.compression.is_empty() {
        String::new()
    } else {
        let names: Vec<&str> = scan
            .compression
            .iter()
            .map(|c| {
                if c.is_empty() {
                    "uncompressed"
                } else {
                    c.as_str()
                }
            })
            .collect();
        format!(" ({})", names.join(", "))
    };
    row(
        "messages",
        format!(
            "{} in {} chunks{compression}: {} compressed, {} uncompressed",
            stats.messages,
            stats.chunks,
            bytes(scan.chunk_bytes),
            bytes(scan.uncompressed_bytes)
        ),
    );

    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:<14} {:<26} {:>9} {:>14} {:>14}  time span (t0)",
        "topic", "schema", "messages", "message bytes", "on disk (est)"
    );
    for t in &scan.topics {
        let span = match t.time_span {
            Some((a, b)) => format!("{} … {}", sim_time(a), sim_time(b)),
            None => "-".to_owned(),
        };
        let _ = writeln!(
            out,
            "{:<14} {:<26} {:>9} {:>14} {:>14}  {span}",
            t.topic,
            t.schema_name,
            t.messages,
            bytes(t.message_bytes),
            bytes(t.compressed_bytes)
        );
    }
    let _ = writeln!(
        out,
        "  message bytes: encoded protobuf, before compression. on disk: each chunk's compressed\n  \
         size shared among its topics in proportion to their message bytes in that chunk."
    );

    let _ = writeln!(out);
    if events.is_empty() {
        let _ = writeln!(out, "events       none recorded on {}", topic::EVENTS);
    } else {
        let _ = writeln!(out, "events       {} on {}", events.len(), topic::EVENTS);
        for (log_time, e) in events.iter().take(MAX_EVENTS) {
            let kind = match EventKind::try_from(e.kind) {
                Ok(k) => k
                    .as_str_name()
                    .trim_start_matches("EVENT_KIND_")
                    .to_ascii_lowercase()
                    .replace('_', " "),
                Err(_) => format!("kind {}", e.kind),
            };
            let mut line = format!(
                "  t = {:<12} step {:<9} {kind:<13} stage {}",
                sim_time(*log_time),
                e.step,
                e.stage
            );
            if !e.stage_name.is_empty() {
                let _ = write!(line, " {}", e.stage_name);
            }
            if !e.message.is_empty() {
                let _ = write!(line, ": {}", e.message);
            }
            let _ = writeln!(out, "{}", line.trim_end());
        }
        if events.len() > MAX_EVENTS {
            let _ = writeln!(out, "  … and {} more", events.len() - MAX_EVENTS);
        }
    }

    if !gaps.is_empty() {
        let _ = writeln!(out);
        let dropped: u64 = gaps.iter().map(|(_, g)| g.frames).sum();
        let _ = writeln!(
            out,
            "gaps         {} on {}: {dropped} frames dropped while the recording was behind the \
             engine (recording.drop_when_behind)",
            gaps.len(),
            topic::GAPS
        );
        for (_, g) in gaps.iter().take(MAX_EVENTS) {
            let _ = writeln!(
                out,
                "  {:<12} {:>7} frames  steps {} … {}  t = {} … {} t0",
                g.topic, g.frames, g.first_step, g.last_step, g.first_time, g.last_time
            );
        }
        if gaps.len() > MAX_EVENTS {
            let _ = writeln!(out, "  … and {} more", gaps.len() - MAX_EVENTS);
        }
    }

    let _ = writeln!(out);
    if recording.metadata().is_empty() {
        let _ = writeln!(out, "metadata     none");
    }
    for m in recording.metadata() {
        let _ = writeln!(out, "metadata     {}", m.name);
        let width = m.entries.keys().map(|k| k.len()).max().unwrap_or(0);
        for (key, value) in &m.entries {
            if value.contains('\n') {
                let _ = writeln!(out, "  {key}:");
                for line in value.lines() {
                    let _ = writeln!(out, "    | {line}");
                }
            } else if value.is_empty() {
                let _ = writeln!(out, "  {key:<width$}  \"\"");
            } else {
                let _ = writeln!(out, "  {key:<width$}  {value}");
            }
        }
    }

    let _ = writeln!(out);
    if recording.attachments().is_empty() {
        let _ = writeln!(out, "attachments  none");
    }
    for a in recording.attachments() {
        let _ = writeln!(
            out,
            "attachment   {}  {}  {}",
            a.name,
            if a.media_type.is_empty() {
                "?"
            } else {
                &a.media_type
            },
            bytes(a.data.len() as u64)
        );
    }

    if !scan.damage.is_empty() {
        let _ = writeln!(out);
        for d in &scan.damage {
            let _ = writeln!(out, "DAMAGED      {d}");
        }
        if scan.stopped {
            let _ = writeln!(
                out,
                "             (the records after the last one could not be read)"
            );
        }
    }
    out
}

fn bytes(n: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if n < 1024 {
        return format!("{n} B");
    }
    let mut value = n as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", UNITS[unit])
}
