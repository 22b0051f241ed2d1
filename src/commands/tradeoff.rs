//! `polypack tradeoff`.

use std::process::ExitCode;

use crate::cli::TradeoffArgs;

pub fn run(_args: &TradeoffArgs, _quiet: bool) -> anyhow::Result<ExitCode> {
    anyhow::bail!("polypack tradeoff is not built yet")
}
