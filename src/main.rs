//! The `polypack` command line: parse, dispatch, turn the outcome into an exit code.

mod cli;
mod commands;

use clap::Parser;

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    let cli = cli::Cli::parse();
    // Simulations run on a thread of rayon's pool, so that the engine's parallel loops do not
    // hand every step's work to the pool and back (`dynamics::threads`). The viewer keeps the
    // main thread.
    let outcome = match cli.command {
        cli::Command::View(_) => commands::dispatch(cli),
        _ => polypack::dynamics::threads::on_pool(|| commands::dispatch(cli)),
    };
    match outcome {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
