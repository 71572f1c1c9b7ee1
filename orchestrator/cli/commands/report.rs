//! `tactile report`: the analysis of a sweep (or a folder of sweeps) written into `DIR/report/`.
//!
//! The numbers and figures come from `tactile-analysis`; the MuJoCo-painted hand is drawn by the
//! worker's `python -m tactile paint-hand` in the worker environment, and is left out (with a note in the
//! page) when that environment or an OpenGL context is missing.

use crate::failure::bad_input;
use crate::pyenv::PyEnv;
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use tactile_analysis::report::{self, ExtraImage, ReportOptions};
use super::importance::EstimateArgs;
use tactile_analysis::{sweep, ScoreKind};

/// `tactile report` arguments.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The sweep store (`results/<sweep>`), or a folder of stores (`results/`) for a report
    /// across experiments (Table II with one column per sweep and object).
    pub path: PathBuf,
    /// Where to write (default: PATH/report).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Moving-average window of the learning curves (epochs).
    #[arg(long, default_value_t = 50)]
    pub window: usize,
    /// A run's score: `tail` (mean over the last quarter of training), `mean` (the earlier default:
    /// mean of the smoothed curve, early epochs weighed most), `final` (last smoothed value) or `auc`
    /// (docs/analysis.md, "Scores and speeds of a run").
    #[arg(long, default_value = "tail")]
    pub score: String,
    #[command(flatten)]
    pub estimate: EstimateArgs,
    /// Configurations whose learning curves are drawn: labels or region lists, comma-separated.
    #[arg(long, default_value = "B1,B2")]
    pub curves: String,
    /// Do not paint the MuJoCo hand (no worker environment or OpenGL needed).
    #[arg(long)]
    pub no_mujoco: bool,
}

/// Options from the arguments.
fn options(args: &ReportArgs) -> Result<ReportOptions> {
    let score = ScoreKind::parse(&args.score).ok_or_else(|| bad_input(format!("--score must be {}, found `{}`", ScoreKind::names(), args.score)))?;
    if args.window == 0 {
        return Err(bad_input("--window must be at least 1"));
    }
    Ok(ReportOptions { window: args.window, score, importance: args.estimate.options()?, ..ReportOptions::default() })
}

pub fn report(args: &ReportArgs) -> Result<ExitCode> {
    let mut opts = options(args)?;
    opts.curves = args.curves.split(',').map(str::trim).filter(|s| !s.is_empty()).map(str::to_string).collect();
    let experiments = sweep::load(&args.path).map_err(bad_input)?;
    for problem in sweep::damaged_results(&experiments) {
        eprintln!("tactile: warning: {problem}");
    }
    let rep = report::analyze(&experiments, &opts).map_err(|e| bad_input(format!("{}: {e}", args.path.display())))?;
    let out = args.out.clone().unwrap_or_else(|| args.path.join("report"));
    std::fs::create_dir_all(&out).map_err(|e| bad_input(format!("{}: {e}", out.display())))?;
    report::clean(&out).map_err(bad_input)?;

    let mut notes = Vec::new();
    let mut extra = Vec::new();
    if args.no_mujoco {
        notes.push("The MuJoCo-painted hand was not rendered (--no-mujoco).".to_string());
    } else {
        match paint_hands(&rep, &out) {
            Ok(images) => extra = images,
            Err(e) => {
                eprintln!("tactile: warning: the MuJoCo-painted hand is left out: {e}");
                notes.push(format!("The MuJoCo-painted hand is not included: {e}"));
            }
        }
    }
    for e in &rep.experiments {
        if !e.missing.is_empty() {
            eprintln!("tactile: {}: partial, {} of {} runs used ({} missing)", e.name, e.runs_used, e.runs_planned, e.missing.len());
        }
        for s in &e.short_curves {
            let flags: Vec<String> = s.flags.iter().map(ToString::to_string).collect();
            eprintln!("tactile: warning: {}: {} seed {} ({}): short curve, {}", e.name, s.label, s.seed, s.run_id, flags.join("; "));
        }
    }
    for i in &rep.interactions {
        eprintln!("tactile: {}: does importance depend on the object? {}", i.sweep, report::interaction_sentence(i));
    }
    let files = report::write(&out, &rep, &extra, &notes).map_err(bad_input)?;
    for f in files.iter().chain(extra.iter().filter_map(|x| x.path.file_name().map(|n| n.to_string_lossy().into_owned())).collect::<Vec<_>>().iter()) {
        println!("{}", out.join(f).display());
    }
    eprintln!("tactile: report written to {}", out.join("index.html").display());
    Ok(ExitCode::SUCCESS)
}

/// Paint every experiment's importance (additive model where identified, else the study's
/// estimator) onto the MuJoCo hand, one worker process for all.
fn paint_hands(rep: &report::Report, out: &Path) -> Result<Vec<ExtraImage>, String> {
    let env = PyEnv::locate();
    if !env.python().exists() {
        return Err(format!("no worker environment at {} (run `tactile setup`)", env.venv.display()));
    }
    let mut jobs = Vec::new();
    let mut images = Vec::new();
    for e in &rep.experiments {
        let Some(imp) = &e.importance else { continue };
        let additive = imp.additive.identified;
        let values: serde_json::Map<String, serde_json::Value> = report::heat_regions(imp, additive)
            .into_iter()
            .map(|r| (r.name, r.value.map_or(serde_json::Value::Null, serde_json::Value::from)))
            .collect();
        let path = out.join(format!("hand_{}.png", report::slug(&e.name)));
        let estimator = if additive { "additive model" } else { "study's estimator" };
        jobs.push(serde_json::json!({"values": values, "out": path, "object": e.object}));
        images.push(ExtraImage { experiment: e.name.clone(), caption: format!("{}: region importance ({estimator}) painted on the MuJoCo hand", e.name), path });
    }
    if jobs.is_empty() {
        return Ok(images);
    }
    let job_file = out.join(".handpaint.json");
    std::fs::write(&job_file, serde_json::to_string(&jobs).unwrap_or_default()).map_err(|e| e.to_string())?;
    let mut cmd = Command::new(env.python());
    cmd.args(["-m", "tactile", "paint-hand", "--jobs"]).arg(&job_file);
    if std::env::var_os("MUJOCO_GL").is_none() {
        cmd.env("MUJOCO_GL", "osmesa");
    }
    let output = cmd.output().map_err(|e| format!("running {}: {e}", env.python().display()));
    let _ = std::fs::remove_file(&job_file);
    let output = output?;
    if !output.status.success() {
        let err = String::from_utf8_lossy(&output.stderr);
        let tail: Vec<&str> = err.lines().rev().take(3).collect();
        return Err(format!("`python -m tactile paint-hand` failed ({}): {}", output.status, tail.into_iter().rev().collect::<Vec<_>>().join(" / ")));
    }
    Ok(images.into_iter().filter(|i| i.path.exists()).collect())
}
