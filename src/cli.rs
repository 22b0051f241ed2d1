//! Command-line flags (clap derive). Validation into typed configurations happens in `commands/`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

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
    /// Recompute everything from recordings (Secs. III, IV): N, N(φ), d, Love stress, strain
    /// increments, response envelopes, E, ν, α, φ, ψ, h, the failure surface; writes CSV, JSON
    /// and figures (SVG, PNG).
    Analyze(AnalyzeArgs),
    /// The paper's programme over several samples and stress states (a scene with [study]):
    /// plan its tasks, run them (resuming where a previous run stopped), merge the report.
    #[command(subcommand)]
    Study(StudyCommand),
    /// Show a recording in the Rerun viewer: polygons, force chains, membrane and loads, plots
    /// of stress, strain, energies, coordination and damage. Needs the `viewer` build feature.
    View(ViewArgs),
    /// Speed against accuracy: the response envelope at one stress state for each setting of
    /// the knobs that buy speed (λ, steps per period, integrator, relaxation tolerance, membrane
    /// interval, probe ramp, hold and magnitude, sample size); a table, a Pareto plot.
    Tradeoff(TradeoffArgs),
    /// The paper's criterion for λ automated (Sec. II C): halve λ and refine the steps per
    /// period until the strain response changes by less than the tolerance; print the fastest
    /// settings that meet it and write them as a scene fragment.
    Calibrate(CalibrateArgs),
    /// The stability matrix: every Table I parameter at its extremes and time steps around
    /// the stability limit; each case runs to equilibrium or stops with a clear message.
    Stability(StabilityArgs),
}

#[derive(Debug, Args)]
pub struct TradeoffArgs {
    /// The scene (TOML with [[stages]] and a [probe] table; without [probe] its defaults are
    /// used).
    pub scene: PathBuf,
    /// Directory for the table, the JSON and the Pareto plot (default: the scene's
    /// output.path with /tradeoff appended, else out/tradeoff).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only these knobs (comma separated; default: all). Names: lambda, steps, integrator,
    /// relaxation, membrane, ramp, hold, magnitude, size.
    #[arg(long, value_delimiter = ',')]
    pub knobs: Vec<String>,
    /// Probe directions of every run (default: the scene's [probe] directions).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub directions: Option<u32>,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The scene (TOML with [[stages]]; with a [probe] table the envelope is part of the
    /// response compared).
    pub scene: PathBuf,
    /// Largest relative change of the strain response that a halving may make.
    #[arg(long, default_value_t = 0.05)]
    pub tolerance: f64,
    /// λ to start from, as a multiple of the scene's λ (each step halves it).
    #[arg(long, default_value_t = 8.0)]
    pub start_factor: f64,
    /// Most halvings of λ (and doublings of the steps per period) to try.
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u32).range(1..=20))]
    pub max_halvings: u32,
    /// Where to write the scene fragment with the settings found (default: beside the
    /// scene's output, calibrated.toml in the output directory, else out/calibrate).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// Directory for the report and the cases' recordings (default: out/stability).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only the cases small enough for CI (the ones the test suite runs).
    #[arg(long)]
    pub quick: bool,
    /// Only cases whose name contains this text.
    #[arg(long)]
    pub only: Option<String>,
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The recording (.mcap) written by `polypack run`.
    pub path: PathBuf,
    /// Write the converted recording to this .rrd file instead of opening a viewer.
    #[arg(long, value_name = "OUT.rrd")]
    pub save: Option<PathBuf>,
    /// What the colour of the particle outlines shows.
    #[arg(long, value_enum, default_value_t = ViewColor::Id)]
    pub color: ViewColor,
    /// Keep only every N-th recorded /particles, /contacts and /membrane message (the plots and
    /// events stay whole).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Start at this simulated time (t0).
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// End at this simulated time (t0), included.
    #[arg(long, value_name = "T")]
    pub to: Option<f64>,
}

/// `polypack view --color`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ViewColor {
    /// A hue of its own per particle.
    Id,
    /// Translational speed, log scale over three decades below the frame's fastest.
    Speed,
    /// Particle pressure from its contacts, relative to the applied mean stress.
    Pressure,
    /// Number of contacts (grey: none).
    Coordination,
}

#[derive(Debug, Subcommand)]
pub enum StudyCommand {
    /// Plan, run every task not yet done (in parallel) and merge: the whole study on this machine.
    Run(StudyRunArgs),
    /// Write the plan (DIR/manifest.json) and list its tasks.
    Plan(StudyRunArgs),
    /// Run exactly one task of a planned study (nothing to do if it is done).
    Task(StudyTaskArgs),
    /// Gather the finished tasks' recordings into DIR/report.md with its tables and figures.
    Merge(StudyDirArgs),
    /// Write Slurm batch scripts for a planned study (DIR/slurm/): a job array with one index
    /// per task, and the merge as a job after it; with --submit, submit both.
    Slurm(StudySlurmArgs),
}

#[derive(Debug, Args)]
pub struct StudySlurmArgs {
    /// The study directory holding manifest.json (`polypack study plan` writes it).
    pub dir: PathBuf,
    /// The partition (queue) of the jobs (default: the cluster's default partition).
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit of each job (default: the partition's).
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// CPUs of each job; a task runs its probe directions in parallel on them (default: 1).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub cpus_per_task: Option<u32>,
    /// Memory of each job, e.g. 2G (default: the partition's).
    #[arg(long, value_name = "M")]
    pub mem: Option<String>,
    /// Submit the array with sbatch, then the merge with --dependency=afterok on it.
    #[arg(long)]
    pub submit: bool,
}

#[derive(Debug, Args)]
pub struct StudyRunArgs {
    /// The study scene (TOML with a [study] table; see scenes/README.md).
    pub scene: PathBuf,
    /// The study directory (default: the scene's output.path, else out/study).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct StudyTaskArgs {
    /// The study directory holding manifest.json.
    pub dir: PathBuf,
    /// The task's index in the manifest.
    #[arg(long)]
    pub index: usize,
}

#[derive(Debug, Args)]
pub struct StudyDirArgs {
    /// The study directory holding manifest.json.
    pub dir: PathBuf,
}

#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Recordings (.mcap) written by `polypack run`, or one study directory (with
    /// manifest.json), whose report it writes.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// Directory for the tables and figures (default: `analysis/` beside the first recording).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Tables and JSON only, no figures.
    #[arg(long)]
    pub no_figures: bool,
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
