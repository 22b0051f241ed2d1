//! One file per subcommand; `dispatch` is the single place that runs them.

use std::process::ExitCode;

use crate::cli::{Cli, Command};

mod analyze;
mod calibrate;
mod failure;
mod heartbeat;
mod info;
mod probe;
mod run;
mod sample;
mod stability;
mod study;
mod tradeoff;
mod view;

/// Where a command writes when no --out is given: `<scene output.path>/<name>`, else `out/<name>`.
fn default_out(scene: &polypack::scene::Scene, name: &str) -> std::path::PathBuf {
    scene
        .output
        .path
        .as_ref()
        .map_or_else(|| std::path::Path::new("out").join(name), |p| p.join(name))
}

pub fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Sample(args) => sample::run(&args, cli.quiet),
        Command::Run(args) => run::run(&args, cli.quiet),
        Command::Info(args) => info::run(&args, cli.quiet),
        Command::Analyze(args) => analyze::run(&args, cli.quiet),
        Command::Study(cmd) => study::run(cmd, cli.quiet),
        Command::View(args) => view::run(&args, cli.quiet),
        Command::Tradeoff(args) => tradeoff::run(&args, cli.quiet),
        Command::Calibrate(args) => calibrate::run(&args, cli.quiet),
        Command::Stability(args) => stability::run(&args, cli.quiet),
    }
}
