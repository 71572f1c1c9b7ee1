//! `tactile view`: recorded episodes in the Rerun viewer.
//!
//! The orchestrator does not link Rerun (its Rust crate builds for many minutes). It resolves
//! what to show (a run folder, an episode file, or runs of a sweep store) and runs the worker
//! environment's `python -m tactile view`, which logs with the Python `rerun-sdk` and either
//! writes an `.rrd` file (`--save`) or spawns the viewer as a separate process. Rerun's usage
//! analytics are switched off in the environment of everything started here (`CI` set,
//! `FORCE_RERUN_ANALYTICS` removed; see docs/viewer.md).

use crate::failure::bad_input;
use crate::pyenv::{EnvState, PyEnv};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use tactile_store::{RunRow, Store, StorePaths};

/// `tactile view` arguments.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// A run folder (`results/<sweep>/runs/<run id>`), an episode `.mcap` file, or a sweep store
    /// (`results/<sweep>`; without `--run` its runs are listed).
    pub path: PathBuf,
    /// Run of the sweep store to show (its id or a unique prefix); repeat it for the learning
    /// curves or episodes of several runs.
    #[arg(long = "run", value_name = "RUN_ID")]
    pub runs: Vec<String>,
    /// Episode number within the epoch (default: the first).
    #[arg(long, value_name = "N")]
    pub episode: Option<u32>,
    /// Evaluation epoch whose episode to show (default: the latest recorded).
    #[arg(long, value_name = "E")]
    pub epoch: Option<u64>,
    /// Write a Rerun recording to this file instead of opening the viewer (no display needed);
    /// open it later with `rerun FILE.rrd`.
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
    /// Another run folder (or episode file) to compare with: its episode becomes a second
    /// recording in the same viewer, and both learning curves are overlaid.
    #[arg(long, value_name = "RUN_DIR")]
    pub compare: Vec<PathBuf>,
    /// Only the learning curves (metrics.jsonl) of the chosen runs, as Rerun time series; with a
    /// sweep store and no `--run`, of every run that has finished an epoch.
    #[arg(long)]
    pub curves: bool,
}

pub fn view(args: &ViewArgs) -> Result<ExitCode> {
    if !args.path.exists() {
        return Err(bad_input(format!(
            "{} does not exist; give a run folder (results/<sweep>/runs/<run id>), an episode .mcap file or a sweep store (results/<sweep>)",
            args.path.display()
        )));
    }
    let mut targets = if is_store(&args.path) {
        store_targets(&args.path, args)?
    } else {
        if !args.runs.is_empty() {
            return Err(bad_input(format!(
                "--run picks runs of a sweep store, and {} is not one (it has no index.sqlite)",
                args.path.display()
            )));
        }
        vec![args.path.clone()]
    };
    targets.extend(args.compare.iter().cloned());
    if let Some(save) = &args.save
        && save.extension().and_then(|e| e.to_str()) != Some("rrd")
    {
        return Err(bad_input(format!("--save {}: the file name must end in .rrd", save.display())));
    }
    run_viewer(&targets, args)
}

/// Is `path` a sweep store (`results/<sweep>/` with its index)?
fn is_store(path: &Path) -> bool {
    StorePaths::new(path).db().is_file()
}

/// Episode files of a run folder.
fn episode_count(run_dir: &Path) -> usize {
    std::fs::read_dir(run_dir.join("episodes"))
        .map_or(0, |d| d.flatten().filter(|e| e.file_name().to_string_lossy().ends_with(".mcap")).count())
}

/// The run folders of a store that `--run` (or `--curves`) picks; without a choice, the list.
fn store_targets(store: &Path, args: &ViewArgs) -> Result<Vec<PathBuf>> {
    let index = Store::open_read_only(store).map_err(|e| bad_input(e.to_string()))?;
    let runs = index.runs()?;
    let paths = StorePaths::new(store);
    if runs.is_empty() {
        return Err(bad_input(format!(
            "the sweep store {} has no runs yet; start it with `tactile run PLAN.toml`",
            store.display()
        )));
    }
    if args.runs.is_empty() {
        if args.curves {
            let with_metrics: Vec<PathBuf> = runs
                .iter()
                .map(|r| paths.run(&r.run_id).root().to_path_buf())
                .filter(|d| d.join("metrics.jsonl").is_file())
                .collect();
            if with_metrics.is_empty() {
                return Err(bad_input(format!(
                    "no run of {} has finished an epoch yet (no metrics.jsonl), so there are no learning curves",
                    store.display()
                )));
            }
            return Ok(with_metrics);
        }
        print_runs(store, &runs, &paths);
        return Err(bad_input(format!(
            "pick a run: `tactile view {} --run RUN_ID` (add --epoch E / --episode N, or --save FILE.rrd without a \
                display); `--curves` shows the learning curves of every run",
            store.display()
        )));
    }
    let mut out = Vec::new();
    for want in &args.runs {
        out.push(paths.run(&pick_run(&runs, want, store)?.run_id).root().to_path_buf());
    }
    Ok(out)
}

/// The run whose id is `want`, or the only one that starts with it.
fn pick_run<'a>(runs: &'a [RunRow], want: &str, store: &Path) -> Result<&'a RunRow> {
    if let Some(r) = runs.iter().find(|r| r.run_id == want) {
        return Ok(r);
    }
    let matches: Vec<&RunRow> = runs.iter().filter(|r| r.run_id.starts_with(want)).collect();
    match matches.as_slice() {
        [one] => Ok(one),
        [] => Err(bad_input(format!(
            "no run `{want}` in {}; `tactile view {}` lists them",
            store.display(),
            store.display()
        ))),
        many => Err(bad_input(format!(
            "`{want}` matches {} runs of {} ({}); give more of the id",
            many.len(),
            store.display(),
            many.iter().take(5).map(|r| r.run_id.as_str()).collect::<Vec<_>>().join(", ")
        ))),
    }
}

fn print_runs(store: &Path, runs: &[RunRow], paths: &StorePaths) {
    println!("runs of {} ({}):", store.display(), runs.len());
    println!(
        "  {:<8} {:<26} {:<10} {:>4} {:>11} {:>8}  run",
        "state", "config", "object", "seed", "epochs", "episodes"
    );
    for r in runs {
        let status =
            serde_json::to_value(r.status).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
        let dir = paths.run(&r.run_id);
        println!(
            "  {:<8} {:<26} {:<10} {:>4} {:>5}/{:<5} {:>8}  {}",
            status,
            truncate(&r.label, 26),
            truncate(&r.object, 10),
            r.seed,
            r.epochs_done,
            r.epochs_total,
            episode_count(dir.root()),
            r.run_id
        );
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n { s.to_string() } else { format!("{}…", s.chars().take(n - 1).collect::<String>()) }
}

/// The worker environment's interpreter: set up when missing; used as it is when merely out of
/// date (viewing needs only rerun-sdk and the recording readers, not a fresh native module).
fn python() -> Result<PathBuf> {
    let env = PyEnv::locate();
    match env.state()? {
        EnvState::Missing => env.ensure()?,
        EnvState::Stale => eprintln!(
            "tactile: note: the worker environment {} is out of date (`tactile setup` updates it); viewing with it as it is",
            env.venv.display()
        ),
        EnvState::Current => {}
    }
    Ok(env.python())
}

/// Run `python -m tactile view` on the resolved paths; its exit code is ours.
fn run_viewer(targets: &[PathBuf], args: &ViewArgs) -> Result<ExitCode> {
    let py = python()?;
    let mut cmd = Command::new(&py);
    cmd.args(["-m", "tactile", "view"]).args(targets);
    if let Some(e) = args.epoch {
        cmd.arg("--epoch").arg(e.to_string());
    }
    if let Some(n) = args.episode {
        cmd.arg("--episode").arg(n.to_string());
    }
    if let Some(s) = &args.save {
        cmd.arg("--save").arg(s);
    }
    if args.curves {
        cmd.arg("--curves");
    }
    analytics_off(&mut cmd);
    let status = cmd.status().with_context(|| format!("running {} -m tactile view", py.display()))?;
    Ok(ExitCode::from(status.code().map_or(1, |c| c.clamp(0, 255) as u8)))
}

/// Rerun 0.41 starts no usage-analytics pipeline when `CI` is set (any value), unless
/// `FORCE_RERUN_ANALYTICS` forces it; the viewer and CLI started by the worker inherit this.
pub fn analytics_off(cmd: &mut Command) {
    if std::env::var_os("CI").is_none() {
        cmd.env("CI", "1");
    }
    cmd.env_remove("FORCE_RERUN_ANALYTICS");
}
