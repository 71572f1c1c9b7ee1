//! `tactile status`: every run's state, from the store's index.

use anyhow::Result;
use serde_json::json;
use std::process::ExitCode;
use tactile_store::{RunStatus, Store};

use crate::args::StatusArgs;
use crate::failure::bad_input;

pub fn status(args: &StatusArgs) -> Result<ExitCode> {
    let index = Store::open_read_only(&args.dir).map_err(|e| bad_input(e.to_string()))?;
    let runs = index.runs_in_plan()?;
    let count = |s: RunStatus| runs.iter().filter(|r| r.status == s).count();
    let (done, running, pending, failed) = (count(RunStatus::Done), count(RunStatus::Running), count(RunStatus::Pending), count(RunStatus::Failed));
    if args.json {
        let out = json!({
            "store": args.dir,
            "sweep": index.meta("sweep")?,
            "counts": {"runs": runs.len(), "done": done, "running": running, "pending": pending, "failed": failed},
            "runs": runs,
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
    println!("  {:<8} {:<26} {:<10} {:>4} {:>11} {:>8} {:>8} {:>3}  run", "state", "config", "object", "seed", "epochs", "cons.s.", "score", "att");
    for r in &runs {
        let status = serde_json::to_value(r.status)?.as_str().unwrap_or("").to_string();
        let cs = r.consecutive_successes.map_or("-".to_string(), |v| format!("{v:.2}"));
        let score = r.score.map_or("-".to_string(), |v| format!("{v:.3}"));
        println!(
            "  {:<8} {:<26} {:<10} {:>4} {:>5}/{:<5} {:>8} {:>8} {:>3}  {}",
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

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n { s.to_string() } else { format!("{}…", s.chars().take(n - 1).collect::<String>()) }
}
