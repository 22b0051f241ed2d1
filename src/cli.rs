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
    /// Describe a recording: topics, time span, sizes, events, metadata, attachments; recovers
    /// what a truncated file still holds.
    Info(InfoArgs),
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The recording (.mcap) written by `polypack run`.
    pub path: PathBuf,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scene file (TOML); see scenes/README.md. With --resume it may be left out: the
    /// recording holds its scene.
    #[arg(required_unless_present = "resume")]
    pub scene: Option<PathBuf>,
    /// Directory for the results and the recording (overrides the scene's output.path).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue from a checkpoint of this recording into a new recording.
    #[arg(long, value_name = "REC.mcap")]
    pub resume: Option<PathBuf>,
    /// With --resume: the checkpoint before this stage (its name or index, e.g. 1), or the
    /// last one at or before this time in t0 (e.g. 1.5). Default: the last checkpoint.
    #[arg(long, value_name = "TIME|STAGE", requires = "resume")]
    pub at: Option<String>,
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
