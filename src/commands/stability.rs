//! `polypack stability`.

use std::process::ExitCode;

use crate::cli::StabilityArgs;

pub fn run(_args: &StabilityArgs, _quiet: bool) -> anyhow::Result<ExitCode> {
    anyhow::bail!("polypack stability is not built yet")
}
