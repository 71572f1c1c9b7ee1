//! `tactile report`: the analysis of a sweep (or a folder of sweeps) written into `DIR/report/`.
//!
//! The numbers and figures come from `tactile-analysis`; the MuJoCo-painted hand is drawn by the
//! worker's `python -m tactile paint-hand` in the worker environment, and is left out (with a note in the
//! page) when that environment or an OpenGL context is missing.

use super::importance::EstimateArgs;
use crate::failure::bad_input;
use crate::pyenv::PyEnv;
use anyhow::Result;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use tactile_analysis::report::Progress;
use tactile_analysis::report::page::{self, PageOptions};
use tactile_analysis::report::{self, ExtraImage, ReportOptions};
use tactile_analysis::{ScoreKind, plots, sweep};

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
    /// Keep the report fresh while the sweep runs: look every SECONDS (default 60), write the
    /// report again when a run has finished (the open page reloads itself at the same pace), and
    /// stop once no run is running or waiting.
    #[arg(long, value_name = "SECONDS", num_args = 0..=1, default_missing_value = "60")]
    pub watch: Option<u64>,
}

/// Options from the arguments.
fn options(args: &ReportArgs) -> Result<ReportOptions> {
    let score = ScoreKind::parse(&args.score)
        .ok_or_else(|| bad_input(format!("--score must be {}, found `{}`", ScoreKind::names(), args.score)))?;
    if args.window == 0 {
        return Err(bad_input("--window must be at least 1"));
    }
    Ok(ReportOptions { window: args.window, score, importance: args.estimate.options()?, ..ReportOptions::default() })
}

/// One report of the experiments as they are now; returns how far the sweep has got.
fn report_once(args: &ReportArgs, experiments: &[sweep::Experiment]) -> Result<Progress> {
    let mut opts = options(args)?;
    opts.curves = args.curves.split(',').map(str::trim).filter(|s| !s.is_empty()).map(str::to_string).collect();
    for problem in sweep::damaged_results(experiments) {
        eprintln!("tactile: warning: {problem}");
    }
    for (e, r) in experiments.iter().flat_map(|e| e.runs.iter().map(move |r| (e, r))) {
        if let Some(line) = r.torn_metrics_line {
            eprintln!(
                "tactile: warning: {}: {} seed {} ({}): the last line ({line}) of metrics.jsonl is torn (a worker \
                    killed while writing it): left out of the curve",
                e.name, r.label, r.seed, r.run_id
            );
        }
    }
    let rep = report::analyze(experiments, &opts).map_err(|e| bad_input(format!("{}: {e}", args.path.display())))?;
    let out = args.out.clone().unwrap_or_else(|| args.path.join("report"));
    std::fs::create_dir_all(&out).map_err(|e| bad_input(format!("{}: {e}", out.display())))?;
    report::clean(&out, args.out.is_none()).map_err(bad_input)?;
    // The images painted in the worker environment land beside the report's own files: a foreign
    // file of one of their names stops the report before anything is written.
    if !args.no_mujoco {
        for e in &rep.experiments {
            for kind in ["hand", "forces"] {
                let (_, base) = painted(kind, e, &out);
                report::refuse_clash(&base)
                    .and_then(|_| report::refuse_clash(&base.with_extension("png.json")))
                    .map_err(bad_input)?;
            }
        }
    }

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
            eprintln!(
                "tactile: {}: partial, {} of {} runs used ({} missing)",
                e.name,
                e.runs_used,
                e.runs_planned,
                e.missing.len()
            );
        }
        for s in &e.short_curves {
            let flags: Vec<String> = s.flags.iter().map(ToString::to_string).collect();
            eprintln!(
                "tactile: warning: {}: {} seed {} ({}): short curve, {}",
                e.name,
                s.label,
                s.seed,
                s.run_id,
                flags.join("; ")
            );
        }
    }
    for i in &rep.interactions {
        eprintln!("tactile: {}: does importance depend on the object? {}", i.sweep, report::interaction_sentence(i));
    }
    for s in &rep.sensing {
        eprintln!("tactile: {}: sensing models: {}", s.sweep, s.sentence);
    }
    for t in &rep.regimes {
        eprintln!("tactile: {}: touch across regimes: {}", t.sweep, t.sentence);
    }
    let stores = sweep::stores_at(&args.path).map_err(bad_input)?;
    let page_opts = PageOptions {
        runs: page::run_links(experiments, &stores),
        refresh_s: args.watch,
        source: args.path.display().to_string(),
    };
    if let Some(Err(e)) = (!args.no_mujoco).then(|| paint_forces(&rep, &page_opts, &out, &mut extra)) {
        eprintln!("tactile: warning: the mean contact forces of a run are left out: {e}");
        notes.push(format!("The mean contact forces of a run are not included: {e}"));
    }
    let files = report::write(&out, &rep, &extra, &notes, &page_opts).map_err(bad_input)?;
    for f in files.iter().chain(
        extra
            .iter()
            .filter_map(|x| x.path.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect::<Vec<_>>()
            .iter(),
    ) {
        println!("{}", out.join(f).display());
    }
    let progress = Progress::total(&rep.experiments);
    eprintln!(
        "tactile: {}{}",
        progress.sentence(),
        if progress.in_progress() { " (the sweep is still running: this report is a snapshot)" } else { "" }
    );
    eprintln!("tactile: report written to {}", out.join("index.html").display());
    Ok(progress)
}

pub fn report(args: &ReportArgs) -> Result<ExitCode> {
    super::rebuild_missing_index(&args.path)?;
    let Some(every) = args.watch else {
        let experiments = sweep::load(&args.path).map_err(bad_input)?;
        report_once(args, &experiments)?;
        return Ok(ExitCode::SUCCESS);
    };
    let every = every.max(1);
    let mut seen: Option<Vec<(String, String)>> = None;
    loop {
        let experiments = sweep::load(&args.path).map_err(bad_input)?;
        // What a new report would differ by: a run's state.
        let state: Vec<(String, String)> =
            experiments.iter().flat_map(|e| e.runs.iter().map(|r| (r.run_id.clone(), r.status.clone()))).collect();
        let running =
            experiments.iter().flat_map(|e| &e.runs).any(|r| matches!(r.status.as_str(), "running" | "pending"));
        if seen.as_ref() != Some(&state) {
            match report_once(args, &experiments) {
                Ok(p) if !p.in_progress() => return Ok(ExitCode::SUCCESS),
                Ok(_) => {}
                // Nothing finished yet: wait for the first run.
                Err(e) if running => eprintln!("tactile: {e:#}; waiting"),
                Err(e) => return Err(e),
            }
            seen = Some(state);
        } else if !running {
            return Ok(ExitCode::SUCCESS);
        }
        eprintln!("tactile: watching {}: next look in {every} s (Ctrl-C to stop)", args.path.display());
        std::thread::sleep(std::time::Duration::from_secs(every));
    }
}

/// The name of an image painted in the worker environment (`hand` or `forces`) for experiment
/// `e`, and the render's path in `out`.
fn painted(kind: &str, e: &report::ExperimentReport, out: &Path) -> (String, PathBuf) {
    let name = format!("{kind}_{}", tactile_analysis::sweep::slug(&e.name));
    let path = out.join(format!("{name}.render.png"));
    (name, path)
}

/// The worker environment the painting jobs run in, or what to do without one.
fn worker_env() -> Result<PyEnv, String> {
    let env = PyEnv::locate();
    if !env.python().exists() {
        return Err(format!("no worker environment at {} (run `tactile setup`)", env.venv.display()));
    }
    Ok(env)
}

/// Paint every experiment's importance (additive model where identified, else the study's
/// estimator) onto the MuJoCo hand, one worker process for all.
fn paint_hands(rep: &report::Report, out: &Path) -> Result<Vec<ExtraImage>, String> {
    worker_env()?;
    let mut jobs = Vec::new();
    let mut images = Vec::new();
    for e in &rep.experiments {
        let Some(imp) = &e.importance else { continue };
        let (study_ok, additive_ok) = report::pictures_supported(imp);
        if !(study_ok || additive_ok) {
            continue; // the design supports no picture of region importance
        }
        let additive = imp.additive.identified || !study_ok;
        let values: serde_json::Map<String, serde_json::Value> = report::heat_regions(imp, additive)
            .into_iter()
            .map(|r| (r.name, r.value.map_or(serde_json::Value::Null, serde_json::Value::from)))
            .collect();
        let (name, path) = painted("hand", e, out);
        let estimator = if additive { "additive model" } else { "study's estimator" };
        let scale =
            format!("normalised importance ({estimator}): 0 = least important region, 1 = most; skin: no value");
        let intervals = report::heat_regions(imp, additive)
            .into_iter()
            .filter_map(|r| Some((r.name, r.ci.filter(|(lo, hi)| lo.is_finite() && hi.is_finite())?)))
            .collect();
        let size = plots::hand_render_size();
        jobs.push(serde_json::json!({
            "values": values, "out": path, "object": e.object, "scale": scale, "size": [size.0, size.1],
        }));
        images.push(ExtraImage {
            experiment: e.name.clone(),
            caption: format!("{}: region importance ({estimator}) on the MuJoCo hand, palm side", e.name),
            path,
            name,
            scale,
            lead: true,
            intervals,
        });
    }
    if jobs.is_empty() {
        return Ok(images);
    }
    run_paint_jobs(&jobs, out)?;
    Ok(images.into_iter().filter(|i| i.path.exists()).collect())
}

/// The mean contact forces of one run per experiment on the same view: the first finished run
/// of the best configuration that has recorded episodes.
fn paint_forces(
    rep: &report::Report,
    page: &PageOptions,
    out: &Path,
    extra: &mut Vec<ExtraImage>,
) -> Result<(), String> {
    worker_env()?;
    let mut jobs = Vec::new();
    let mut images = Vec::new();
    for e in &rep.experiments {
        let picks = e.best.iter().map(|b| b.config.clone());
        let Some(run) = picks.into_iter().find_map(|c| {
            page.runs
                .iter()
                .find(|r| r.experiment == e.name && r.config == c && r.status == "done" && has_episodes(&r.dir))
        }) else {
            continue;
        };
        let (name, path) = painted("forces", e, out);
        let size = plots::hand_render_size();
        jobs.push(serde_json::json!({"run": run.dir, "out": path, "size": [size.0, size.1]}));
        let caption =
            format!("{}: mean contact force per region of {} seed {} on the MuJoCo hand", e.name, run.label, run.seed);
        images.push(ExtraImage {
            experiment: e.name.clone(),
            caption,
            path,
            name,
            scale: "mean contact force (N)".into(),
            lead: false,
            intervals: BTreeMap::new(),
        });
    }
    if jobs.is_empty() {
        return Ok(());
    }
    run_paint_jobs(&jobs, out)?;
    extra.extend(images.into_iter().filter(|i| i.path.exists()));
    Ok(())
}

fn has_episodes(run: &Path) -> bool {
    std::fs::read_dir(run.join("episodes"))
        .is_ok_and(|d| d.flatten().any(|f| f.path().extension().is_some_and(|x| x == "mcap")))
}

/// Run `python -m tactile paint-hand` on `jobs` in the worker environment.
pub(crate) fn run_paint_jobs(jobs: &[serde_json::Value], out: &Path) -> Result<(), String> {
    let env = PyEnv::locate();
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
        return Err(format!(
            "`python -m tactile paint-hand` failed ({}): {}",
            output.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" / ")
        ));
    }
    Ok(())
}
