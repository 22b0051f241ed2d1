//! `polypack analyze REC.mcap...`: everything recomputed from recordings, never from the engine.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use polypack::analysis::recording::{RecordingAnalysis, analyse};
use polypack::analysis::{figures, report, tables};

use crate::cli::AnalyzeArgs;

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// The text summary of one recording's analysis.
pub fn summary(a: &RecordingAnalysis) -> String {
    let mut t = format!(
        "{}: {} particles (seed {}), N0 of the tiling = {:.3}, {} recorded states\n",
        a.path,
        a.particles,
        a.seed,
        a.n0,
        a.states.len()
    );
    if let Some(why) = &a.truncated {
        t.push_str(&format!("warning: {why}\n"));
    }
    for line in polypack::analysis::recording::gap_summary(&a.gaps) {
        t.push_str(&format!("warning: {line}\n"));
    }
    if let Some(s) = a.states.iter().rev().find(|s| s.relaxed) {
        t.push_str(&format!(
            "last relaxed state: σ1 = {:.4} MPa, σ3 = {:.4} MPa, N = {:.3}, d = {:.4}\n",
            s.sigma1 * a.k_n_mpa,
            s.sigma3 * a.k_n_mpa,
            s.coordination,
            s.damage
        ));
        if let Some(f) = &s.fabric {
            t.push_str(&format!(
                "contact normals: N(φ) = a + b cos 2(φ − φ0) with a = {:.4}, b = {:.4}, φ0 = {:.1}° from the vertical; Eq. (14) amplitude {:.4} ± {:.4} (N0 − N = {:.4})\n",
                f.a,
                f.b,
                f.phi0.to_degrees(),
                f.eq14_amplitude.0,
                f.eq14_amplitude.1,
                a.n0 - f.coordination
            ));
        }
    }
    let c = tables::replay_check(a);
    t.push_str(&format!(
        "replay vs live (largest relative difference): Love stress {:.1e} ({} states), strain since t = 0 {:.1e} ({} states), W, H, A {:.1e}, coordination {:.1e} ({} states), void ratio {:.1e}, kinetic energy {:.1e} ({} states), probe strain increments {:.1e} ({})\n",
        c.love, c.love_states, c.gradient, c.gradient_states, c.extents, c.coordination,
        c.coordination_states, c.void_ratio, c.kinetic, c.kinetic_states, c.increment, c.increments
    ));
    if c.friction_states > 0 {
        t.push_str(&format!(
            "sliding and near-cap contacts replayed from /contacts: {} states, {} differ from the live counts\n",
            c.friction_states, c.friction_mismatches
        ));
    }
    t.push_str(&report::friction_summary(a));
    if let Some(p) = &a.probe {
        t.push_str(&report::envelope_summary(p, a.k_n_mpa));
    }
    for s in &a.stage_diagnoses {
        t.push_str(&format!(
            "stage {} {} {} at t = {:.4}: {}\n",
            s.stage,
            s.stage_name,
            s.outcome,
            s.time,
            s.diagnostic.describe()
        ));
    }
    if let Some(c) = &a.failure_localization {
        t.push_str(&format!(
            "failure diagnostic (failure_trials.csv): {}\n",
            c.sentence()
        ));
        for r in a.failure_trials.iter().filter(|r| !r.stable) {
            if let Some(d) = &r.diagnostic {
                t.push_str(&format!(
                    "  p = {:.4} MPa, q/p = {:.4}: {}\n",
                    r.p,
                    r.q / r.p,
                    d.describe()
                ));
            }
        }
    }
    for m in &a.missing {
        t.push_str(&format!("not computed: {m}\n"));
    }
    t
}

pub fn run(args: &AnalyzeArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    // A study directory: its merge (Figs. 8–16 need many stress states and samples).
    if let [dir] = &args.recordings[..]
        && dir.join("manifest.json").is_file()
    {
        return super::study::merge_dir(dir, quiet);
    }
    let out: PathBuf = args.out.clone().unwrap_or_else(|| {
        args.recordings[0]
            .parent()
            .unwrap_or(Path::new("."))
            .join("analysis")
    });
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    for (k, path) in args.recordings.iter().enumerate() {
        if !quiet {
            eprintln!(
                "analysing {} ({}/{})",
                path.display(),
                k + 1,
                args.recordings.len()
            );
        }
        let a = analyse(path).with_context(|| format!("cannot analyse {}", path.display()))?;
        let dir = if args.recordings.len() == 1 {
            out.clone()
        } else {
            let stem = path
                .file_stem()
                .map_or("recording".into(), |s| s.to_string_lossy().into_owned());
            let parent = path
                .parent()
                .and_then(|p| p.file_name())
                .map_or(String::new(), |p| format!("{}-", p.to_string_lossy()));
            out.join(format!("{parent}{stem}"))
        };
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let text = summary(&a);
        print!("{text}");
        write(&dir.join("summary.txt"), &text)?;
        write(&dir.join("states.csv"), &tables::states_csv(&a))?;
        write(&dir.join("increments.csv"), &tables::increments_csv(&a))?;
        if let Some(csv) = tables::envelope_csv(&a) {
            write(&dir.join("envelope.csv"), &csv)?;
        }
        if let Some(csv) = tables::friction_csv(&a) {
            write(&dir.join("friction.csv"), &csv)?;
        }
        if let Some(csv) = tables::failure_csv(&a) {
            write(&dir.join("failure.csv"), &csv)?;
        }
        if let Some(csv) = tables::failure_trials_csv(&a) {
            write(&dir.join("failure_trials.csv"), &csv)?;
        }
        if let Some(csv) = tables::stage_diagnoses_csv(&a) {
            write(&dir.join("stage_diagnoses.csv"), &csv)?;
        }
        write(
            &dir.join("analysis.json"),
            &serde_json::to_string_pretty(&a)?,
        )?;
        if !args.no_figures {
            let files = figures::write_all(&a, &dir)?;
            if !quiet {
                eprintln!("{} figure files in {}", files.len(), dir.display());
            }
        }
    }
    if !quiet {
        eprintln!("results written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
