//! Command-line arguments. The doc comments are the `--help` text.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Plan, run, resume and aggregate tactile-sensing sweeps on the MuJoCo Shadow Hand.
#[derive(Debug, Parser)]
#[command(name = "tactile", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a plan: create or open its store and run every run not done yet. Running it again
    /// resumes: finished runs are kept, interrupted ones continue from their checkpoint.
    Run(RunArgs),
    /// Show the state of every run of a sweep store.
    Status(StatusArgs),
    /// Plans: check one.
    #[command(subcommand)]
    Plan(PlanCommand),
    /// The simulated hand: check the scene.
    #[command(subcommand)]
    Env(EnvCommand),
    /// Analyse a sweep: region importance, convergence speed, tables, heat maps, an HTML report.
    Report(crate::commands::report::ReportArgs),
    /// Region importance from scores that come from elsewhere (a CSV of configuration, object, seed, score).
    Importance(crate::commands::importance::ImportanceArgs),
    /// Open a recorded episode in the Rerun viewer, or save it as a recording.
    View(crate::commands::view::ViewArgs),
    /// Cancel the Slurm jobs of a sweep.
    Cancel(crate::commands::cancel::CancelArgs),
    /// Measure the env, training and the orchestrator on this machine (docs/benchmarks.md).
    Bench(BenchArgs),
    /// The GPU half on an offline node: build the kit that carries the worker there.
    #[command(subcommand)]
    Gpu(crate::commands::gpu::GpuCommand),
    /// Create or update the Python worker environment (done by `run` when needed).
    Setup(SetupArgs),
    /// Report the interpreter, packages, MuJoCo version and whether the native module matches.
    Doctor,
}

/// `tactile run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The plan (TOML).
    pub plan: PathBuf,
    /// Workers at once (default: the plan's `sweep.jobs`, else one per core).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Scale the budget down: train this many epochs per run instead of the plan's.
    #[arg(long)]
    pub epochs: Option<u64>,
    /// Scale the budget down: this many environments per worker instead of the plan's.
    #[arg(long)]
    pub num_envs: Option<u64>,
    /// Try runs that failed in an earlier invocation again.
    #[arg(long)]
    pub retry_failed: bool,
    /// Slurm backend: print the `sbatch` scripts (and task index) that would be submitted, and
    /// submit nothing. Nothing is written.
    #[arg(long)]
    pub dry_run: bool,
}

/// `tactile status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The sweep store (`results/<sweep>`).
    pub dir: PathBuf,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
    /// Check the whole store instead: the index against the run folders, and every result,
    /// spec, metrics file and checkpoint readable; exits 1 with a list when something is wrong.
    #[arg(long)]
    pub verify: bool,
}

/// `tactile plan ...`.
#[derive(Debug, Subcommand)]
pub enum PlanCommand {
    /// Validate a plan and print its expansion into runs, with env steps and core-hours.
    Check {
        /// The plan (TOML).
        plan: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
        /// Scale the budget down (as `tactile run --epochs`).
        #[arg(long)]
        epochs: Option<u64>,
        /// Scale the budget down (as `tactile run --num-envs`).
        #[arg(long)]
        num_envs: Option<u64>,
        /// A finished pilot store (`results/<sweep>`): from its seed-to-seed variation, the smallest
        /// B2 - B1 difference and region effect this plan detects (80 % power, two-sided 5 %)
        #[arg(long, value_name = "STORE")]
        pilot: Option<PathBuf>,
        /// With `--pilot`: a difference on the score to size the seeds for
        #[arg(long, requires = "pilot", value_name = "SCORE")]
        effect: Option<f64>,
    },
    /// Print the plan reference (every field, its type, default and meaning) as Markdown.
    Reference,
}

/// `tactile env ...`.
#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Drop the object on the open hand, let it settle, print every region's reading.
    Check {
        /// Catalog object.
        #[arg(long, default_value = "tennis")]
        object: String,
        /// Comma-separated region or group names.
        #[arg(long, default_value = "all")]
        regions: String,
        /// Physics engine (`task.physics`): `mujoco` (MuJoCo's C engine) or `warp` (MuJoCo Warp).
        #[arg(long, default_value = "mujoco", value_parser = ["mujoco", "warp"])]
        backend: String,
        /// Where `--backend warp` runs (`task.device`): `cpu` (Warp's CPU device) or `cuda`.
        #[arg(long, default_value = "cpu", value_parser = ["cpu", "cuda"])]
        device: String,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
        /// Write an offscreen image of the hand with the regions drawn.
        #[arg(long, value_name = "FILE.png")]
        render: Option<PathBuf>,
    },
}

/// `tactile setup`.
#[derive(Debug, Args)]
pub struct SetupArgs {
    /// Rebuild even if the environment is up to date.
    #[arg(long)]
    pub force: bool,
}

/// `tactile bench` arguments.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// What to measure: the env, training, the orchestrator (sweep), or all of them.
    #[arg(value_enum)]
    pub what: BenchWhat,
    /// Machine-readable output: every figure under the names listed in docs/benchmarks.md.
    #[arg(long)]
    pub json: bool,
    /// Tiny sizes: checks in about a minute that every benchmark runs and reports every figure;
    /// the figures themselves mean nothing.
    #[arg(long)]
    pub quick: bool,
}

/// The benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchWhat {
    /// Env steps per second against the raw physics, and memory per env.
    Env,
    /// Training steps per second at the CPU default and the study's network.
    Train,
    /// The orchestrator's CPU per run and its hand-off latency (and the speed-up on all cores).
    Sweep,
    /// Env, physics and training throughput of the MuJoCo Warp backend against the CPU backend,
    /// and one step against the C engine (not part of `all`; on a GPU when there is one).
    Warp,
    /// The env, train and sweep benchmarks.
    All,
}
