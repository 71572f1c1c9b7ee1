//! `tactile run` on the Slurm backend: the worker command as the compute nodes run it, the
//! queue, the watch, the summary; and `--dry-run`, which prints the scripts and writes nothing.

use super::{prepare, stop_on_ctrl_c, summary, worker_command};
use crate::args::RunArgs;
use crate::envvars;
use crate::failure::{bad_input, EXIT_FAILED, EXIT_INTERRUPTED};
use crate::progress::Progress;
use crate::pyenv::{self, PyEnv};
use anyhow::Result;
use std::collections::HashMap;
use std::process::ExitCode;
use std::time::Instant;
use tactile_core::plan::{BackendKind, Plan};
use tactile_core::spec::RunSpec;
use tactile_runner::slurm::{self, SlurmError, SlurmObserver, SlurmOptions};
use tactile_runner::worker::WorkerCommand;
use tactile_runner::{Observer, SweepEvent};
use tactile_store::{RunStatus, Store};

/// The worker command inside the allocation: `TACTILE_WORKER`, else `[slurm] python`, else the
/// project's environment (set up here, on the shared filesystem, unless `setup` is false).
fn slurm_worker_command(plan: &Plan, setup: bool) -> Result<WorkerCommand> {
    if envvars::get(envvars::WORKER).is_some() {
        return worker_command();
    }
    if let Some(python) = &plan.slurm.python {
        return Ok(WorkerCommand { program: python.display().to_string(), args: vec!["-m".into(), "tactile".into(), "train".into()], env: pyenv::worker_env() });
    }
    let env = PyEnv::locate();
    if setup {
        env.ensure()?;
    }
    Ok(env.worker_command())
}

fn options(args: &RunArgs, plan: &Plan, command: WorkerCommand) -> SlurmOptions {
    SlurmOptions {
        settings: plan.slurm.clone(),
        throttle: args.jobs.map_or(plan.slurm.array_throttle, |j| j as u64),
        max_attempts: plan.sweep.max_attempts,
        command,
        tactile: std::env::current_exe().unwrap_or_else(|_| "tactile".into()),
    }
}

fn slurm_failure(e: SlurmError) -> anyhow::Error {
    match e {
        e @ (SlurmError::NotFound { .. } | SlurmError::Rejected { .. }) => bad_input(e.to_string()),
        e => anyhow::Error::new(e),
    }
}

/// `tactile run PLAN --dry-run`: the scripts of the next submission, from the store's state if
/// it exists.
pub fn dry_run(args: &RunArgs, plan: &Plan, specs: &[RunSpec]) -> Result<ExitCode> {
    if plan.sweep.backend != BackendKind::Slurm {
        return Err(bad_input(format!(
            "{}: --dry-run prints the sbatch scripts of the Slurm backend, and this plan runs locally (backend = \"local\"); `tactile plan check` lists its runs",
            args.plan.display()
        )));
    }
    let store_dir = plan.store_dir();
    let index = if store_dir.join(tactile_store::paths::DB_FILE).exists() { Some(Store::open_read_only(&store_dir).map_err(|e| bad_input(e.to_string()))?) } else { None };
    let mut queue = Vec::new();
    let mut next_submission = 1;
    if let Some(index) = &index {
        let open: std::collections::HashSet<String> = index.slurm_open_tasks()?.into_iter().map(|t| t.run_id).collect();
        let latest: HashMap<String, i64> = index.slurm_latest_tasks()?.into_iter().map(|t| (t.run_id, t.attempt)).collect();
        next_submission = index.slurm_jobs(false)?.last().map_or(1, |j| j.submission + 1);
        for s in specs {
            let row = index.run(&s.run_id)?;
            let skip = row.as_ref().is_some_and(|r| r.status == RunStatus::Done || (r.status == RunStatus::Failed && !args.retry_failed));
            if skip || open.contains(&s.run_id) {
                continue;
            }
            let attempt = row.map_or(0, |r| r.attempts).max(latest.get(&s.run_id).copied().unwrap_or(0)) + 1;
            queue.push((s.run_id.clone(), attempt));
        }
        if !open.is_empty() {
            eprintln!("tactile: {} run(s) are already in Slurm and would be watched, not submitted", open.len());
        }
    } else {
        queue = specs.iter().map(|s| (s.run_id.clone(), 1)).collect();
    }
    let command = slurm_worker_command(plan, false)?;
    let opts = options(args, plan, command);
    print!("{}", slurm::dry_run(&store_dir, &plan.sweep.name, &queue, next_submission, &opts));
    eprintln!("tactile: dry run: {} run(s) would be submitted as one job array; nothing was submitted or written", queue.len());
    Ok(ExitCode::SUCCESS)
}

struct SlurmProgress(Progress);

impl Observer for SlurmProgress {
    fn event(&mut self, event: &SweepEvent) {
        self.0.event(event);
    }
    fn tick(&mut self, running: usize, queued: usize) {
        self.0.tick(running, queued);
    }
}

impl SlurmObserver for SlurmProgress {
    fn note(&mut self, text: &str) {
        eprintln!("tactile: {text}");
    }
}

/// `tactile run` with `backend = "slurm"`, on an open store.
pub fn run(args: &RunArgs, plan: &Plan, specs: &[RunSpec], mut store: Store) -> Result<ExitCode> {
    let store_dir = plan.store_dir();
    let command = slurm_worker_command(plan, true)?;
    let todo = prepare(&mut store, plan, specs, args, ", Slurm backend")?;
    let stop = stop_on_ctrl_c();
    let opts = options(args, plan, command);
    let started = Instant::now();
    let outcome = {
        let mut progress = SlurmProgress(todo.progress());
        slurm::run(&mut store, todo.queue, &opts, &mut progress, &stop).map_err(slurm_failure)?
    };

    let rows = store.index().runs_in_plan()?;
    summary(&rows, started.elapsed(), &store);
    if outcome.interrupted {
        if stop.requests() > 0 {
            eprintln!(
                "tactile: stopped watching; the jobs keep running in Slurm: `tactile run {}` reattaches to them, `tactile cancel {}` cancels them",
                args.plan.display(),
                store_dir.display()
            );
        } else {
            eprintln!("tactile: run the same command again to resubmit the cancelled runs");
        }
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if rows.iter().any(|r| r.status == RunStatus::Failed) {
        eprintln!("tactile: some runs failed; see `tactile status {}`", store_dir.display());
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    Ok(ExitCode::SUCCESS)
}
