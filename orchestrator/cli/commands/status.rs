//! `tactile status`: every run's state, from the store's index; with `--verify`, the whole
//! store checked against its run folders.

use anyhow::Result;
use serde_json::json;
use std::collections::HashMap;
use std::process::ExitCode;
use tactile_runner::slurm::{self, Slurm};
use tactile_store::index::{Index, SlurmTaskRow};
use tactile_store::verify::{self, Finding};
use tactile_store::{RunStatus, Store};

use crate::args::StatusArgs;
use crate::failure::{EXIT_FAILED, bad_input};

pub fn status(args: &StatusArgs) -> Result<ExitCode> {
    if args.verify {
        return verify_store(args);
    }
    let index = Store::open_read_only(&args.dir).map_err(|e| bad_input(e.to_string()))?;
    let runs = index.runs_in_plan()?;
    let count = |s: RunStatus| runs.iter().filter(|r| r.status == s).count();
    let (done, running, pending, failed) =
        (count(RunStatus::Done), count(RunStatus::Running), count(RunStatus::Pending), count(RunStatus::Failed));
    let tasks = slurm_tasks(&index)?;
    // The `[[regime]]` or `[[sensing]]` model of each run, from its spec (plans without either
    // have none; a plan has at most one of the two axes).
    let paths = tactile_store::StorePaths::new(&args.dir);
    let cells: Vec<(Option<String>, Option<String>)> = runs
        .iter()
        .map(|r| {
            tactile_store::files::read_spec(&paths.run(&r.run_id))
                .ok()
                .flatten()
                .map_or((None, None), |s| (s.regime, s.sensing))
        })
        .collect();
    let axis = if cells.iter().any(|c| c.1.is_some()) { "sensing" } else { "regime" };
    let regimes: Vec<Option<String>> = cells.into_iter().map(|(g, m)| g.or(m)).collect();
    let with_regimes = regimes.iter().any(Option::is_some);
    if args.json {
        let mut runs_json = serde_json::to_value(&runs)?;
        if with_regimes && let Some(list) = runs_json.as_array_mut() {
            for (r, g) in list.iter_mut().zip(&regimes) {
                r[axis] = g.clone().map_or(serde_json::Value::Null, serde_json::Value::from);
            }
        }
        if !tasks.is_empty()
            && let Some(list) = runs_json.as_array_mut()
        {
            for r in list {
                let id = r["run_id"].as_str().unwrap_or("").to_string();
                r["slurm"] = tasks.get(&id).map_or(serde_json::Value::Null, |t| {
                    json!({"job_id": t.slurm_id(), "array_job_id": t.job_id, "task_id": t.task_id, "state": t.state, "reason": t.reason, "exit_code": t.exit_code, "attempt": t.attempt, "ended": t.ended})
                });
            }
        }
        let jobs = index.slurm_jobs(false)?;
        let out = json!({
            "store": args.dir,
            "sweep": index.meta("sweep")?,
            "counts": {"runs": runs.len(), "done": done, "running": running, "pending": pending, "failed": failed},
            "runs": runs_json,
            "slurm_jobs": jobs,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "sweep `{}` in {}: {} runs, {done} done, {running} running, {pending} pending, {failed} failed",
        index.meta("sweep")?.unwrap_or_default(),
        args.dir.display(),
        runs.len()
    );
    if !tasks.is_empty() {
        return print_with_slurm(&runs, &tasks);
    }
    let regime_head = if with_regimes { format!(" {axis:<10}") } else { String::new() };
    println!(
        "  {:<8} {:<26} {:<10}{regime_head} {:>4} {:>11} {:>8} {:>8} {:>3}  run",
        "state", "config", "object", "seed", "epochs", "cons.s.", "score", "att"
    );
    for (r, g) in runs.iter().zip(&regimes) {
        let regime = if with_regimes { format!(" {:<10}", g.as_deref().unwrap_or("-")) } else { String::new() };
        let status = serde_json::to_value(r.status)?.as_str().unwrap_or("").to_string();
        let cs = r.consecutive_successes.map_or("-".to_string(), |v| format!("{v:.2}"));
        let score = r.score.map_or("-".to_string(), |v| format!("{v:.3}"));
        println!(
            "  {:<8} {:<26} {:<10}{regime} {:>4} {:>5}/{:<5} {:>8} {:>8} {:>3}  {}",
            status,
            truncate(&r.label, 26),
            r.object,
            r.seed,
            r.epochs_done,
            r.epochs_total,
            cs,
            score,
            r.attempts,
            r.run_id
        );
        if let Some(e) = &r.error
            && r.status != RunStatus::Done
        {
            println!("           {}", truncate(e, 200));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--verify`: the list of problems (and notes) on stdout, exit 1 when there is a problem.
fn verify_store(args: &StatusArgs) -> Result<ExitCode> {
    let v = verify::verify(&args.dir).map_err(|e| bad_input(e.to_string()))?;
    if args.json {
        let mut out = serde_json::to_value(&v)?;
        out["ok"] = v.ok().into();
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "verify {}: {} runs in the index, {} run folders, {} checkpoints read",
            args.dir.display(),
            v.runs_in_index,
            v.run_folders,
            v.checkpoints
        );
        let print = |kind: &str, f: &Finding| {
            println!(
                "{kind}: {}: {}
    fix: {}",
                f.path.display(),
                f.problem,
                f.fix
            )
        };
        v.problems.iter().for_each(|f| print("problem", f));
        v.notes.iter().for_each(|f| print("note", f));
        println!(
            "{}",
            if v.ok() { "the store is sound".to_string() } else { format!("{} problem(s)", v.problems.len()) }
        );
    }
    Ok(if v.ok() { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}

/// The latest Slurm task of every run, with the live queue state where `squeue` answers (the
/// store holds what the last `tactile run` saw).
fn slurm_tasks(index: &Index) -> Result<HashMap<String, SlurmTaskRow>> {
    let mut tasks: HashMap<String, SlurmTaskRow> =
        index.slurm_latest_tasks()?.into_iter().map(|t| (t.run_id.clone(), t)).collect();
    if tasks.values().any(|t| !t.ended)
        && let Some(sweep) = index.meta("sweep")?
        && let Ok(queue) = Slurm::default().squeue(&slurm::job_name(&sweep))
    {
        for t in tasks.values_mut().filter(|t| !t.ended) {
            match queue.iter().find(|q| Some(&q.job_id) == t.job_id.as_ref() && q.task_id == Some(t.task_id)) {
                Some(q) => {
                    t.state = Some(q.state.clone());
                    t.reason = q.reason.clone();
                }
                None => t.reason = Some("left the queue; the next `tactile run` records how it ended".into()),
            }
        }
    }
    Ok(tasks)
}

fn print_with_slurm(runs: &[tactile_store::RunRow], tasks: &HashMap<String, SlurmTaskRow>) -> Result<ExitCode> {
    println!(
        "  {:<8} {:<12} {:<10} {:<26} {:<10} {:>4} {:>11} {:>8} {:>3}  run",
        "state", "slurm job", "slurm", "config", "object", "seed", "epochs", "score", "att"
    );
    for r in runs {
        let status = serde_json::to_value(r.status)?.as_str().unwrap_or("").to_string();
        let score = r.score.map_or("-".to_string(), |v| format!("{v:.3}"));
        let (job, state) = tasks.get(&r.run_id).map_or(("-".to_string(), "-".to_string()), |t| {
            (t.slurm_id().unwrap_or_else(|| "?".into()), t.state.clone().unwrap_or_default())
        });
        println!(
            "  {:<8} {:<12} {:<10} {:<26} {:<10} {:>4} {:>5}/{:<5} {:>8} {:>3}  {}",
            status,
            job,
            state,
            truncate(&r.label, 26),
            r.object,
            r.seed,
            r.epochs_done,
            r.epochs_total,
            score,
            r.attempts,
            r.run_id
        );
        if let Some(reason) = tasks.get(&r.run_id).and_then(|t| t.reason.as_ref())
            && r.status != RunStatus::Done
        {
            println!("           slurm: {}", truncate(reason, 200));
        }
        if let Some(e) = &r.error
            && r.status != RunStatus::Done
        {
            println!("           {}", truncate(e, 200));
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n { s.to_string() } else { format!("{}…", s.chars().take(n - 1).collect::<String>()) }
}
