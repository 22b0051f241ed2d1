//! `polypack sample`: generate a Voronoi-lattice sample, print its summary, optionally draw it.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use polypack::sample::{Sample, SampleSpec, SampleSummary, svg};

use crate::cli::SampleArgs;

pub fn run(args: &SampleArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let spec = SampleSpec {
        nx: args.nx,
        ny: args.ny,
        seed: args.seed,
    };
    let started = Instant::now();
    let sample = Sample::generate(&spec)?;
    if !quiet {
        let _ = writeln!(
            io::stderr(),
            "generated {} polygons in {:.3} s",
            sample.len(),
            started.elapsed().as_secs_f64()
        );
    }
    if let Some(path) = &args.svg {
        svg::write_svg(&sample, path)
            .with_context(|| format!("cannot write SVG to {}", path.display()))?;
        if !quiet {
            let _ = writeln!(io::stderr(), "wrote {}", path.display());
        }
    }
    let summary = sample.summary();
    let text = if args.json {
        summary.to_json() + "\n"
    } else {
        table(&summary)
    };
    match io::stdout().lock().write_all(text.as_bytes()) {
        // A closed pipe (`polypack sample | head -1`) is the reader's choice, not an error.
        Err(err) if err.kind() != io::ErrorKind::BrokenPipe => {
            Err(err).context("cannot write the summary to stdout")
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

fn table(s: &SampleSummary) -> String {
    let mut out = String::new();
    let mut row = |name: &str, value: String| {
        let _ = writeln!(out, "  {name:<38} {value}");
    };
    row("lattice cells nx × ny", format!("{} × {}", s.nx, s.ny));
    row("seed", s.seed.to_string());
    row("polygons", s.count.to_string());
    row("total area", format!("{:.12}", s.total_area));
    row(
        "polygon area mean / min / max",
        format!("{:.4} / {:.4} / {:.4}", s.mean_area, s.min_area, s.max_area),
    );
    row(
        "vertices per polygon min / mean / max",
        format!(
            "{} / {:.3} / {}",
            s.min_vertices, s.mean_vertices, s.max_vertices
        ),
    );
    row(
        "mean coordination, all",
        format!("{:.3}", s.mean_coordination),
    );
    row(
        "mean coordination, interior",
        match s.mean_coordination_interior {
            Some(c) => format!("{c:.3} ({} cells off the boundary)", s.interior_count),
            None => "— (no cell is off the boundary)".to_string(),
        },
    );
    row("shape ratio nx / ny", format!("{}", s.shape_ratio));
    row("granularity 1 / ny", format!("{}", s.granularity));
    out
}
