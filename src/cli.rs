//! Command-line flags (clap derive). Validation into typed configurations happens in `commands/`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Stress-controlled simulations of random convex polygon packings
/// (Alonso-Marroquin & Herrmann, PRE 66, 021301, 2002).
#[derive(Debug, Parser)]
#[command(name = "polypack", version, about, propagate_version = true)]
pub struct Cli {
    /// Silence progress output on stderr.
    #[arg(long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate a Voronoi-lattice sample (Sec. II), print its summary and optionally draw it.
    Sample(SampleArgs),
    /// Run a scene: drive the sample through its stress stages (Sec. III) and report each stage.
    Run(RunArgs),
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scene file (TOML); see scenes/README.md.
    pub scene: PathBuf,
    /// Directory for the results (overrides the scene's output.path).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct SampleArgs {
    /// Lattice cells along x (sample width W0 = nx).
    #[arg(long, default_value_t = 10)]
    pub nx: u32,
    /// Lattice cells along y (sample height H0 = ny; granularity 1/ny).
    #[arg(long, default_value_t = 10)]
    pub ny: u32,
    /// Seed of the portable random stream (ChaCha8) that places one point per cell.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write an SVG picture of the polygons here.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Print the summary as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
