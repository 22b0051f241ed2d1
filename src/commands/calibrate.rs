//! `polypack calibrate`.

use std::process::ExitCode;

use crate::cli::CalibrateArgs;

pub fn run(_args: &CalibrateArgs, _quiet: bool) -> anyhow::Result<ExitCode> {
    anyhow::bail!("polypack calibrate is not built yet")
}
