//! `tactile run` on the Slurm backend: the worker command as the compute nodes run it and the
//! backend's options; and `--dry-run`, which prints the scripts and writes nothing.

use crate::args::RunArgs;
use crate::envvars;
use crate::failure::bad_input;
use crate::pyenv::{self, PyEnv};
use anyhow::Result;
use std::collections::HashMap;
use std::process::ExitCode;
use tactile_core::plan::{BackendKind, Plan};
use tactile_core::spec::RunSpec;
use tactile_runner::slurm::{self, SlurmOptions};
use tactile_runner::worker::WorkerCommand;
use tactile_store::{RunStatus, Store};

/// The worker command inside the allocation: `TACTILE_WORKER`, else `[slurm] python`, else the
/// project's environment (set up here, on the shared filesystem, unless `setup` is false).
pub(super) fn worker_command(plan: &Plan, setup: bool) -> Result<WorkerCommand> {
    if envvars::get(envvars::WORKER).is_some() {
        return super::worker_command();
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

/// The backend's options for `plan`.
pub(super) fn options(args: &RunArgs, plan: &Plan, command: WorkerCommand) -> SlurmOptions {
    SlurmOptions {
        settings: plan.slurm.clone(),
        throttle: args.jobs.map_or(plan.slurm.array_throttle, |j| j as u64),
        max_attempts: plan.sweep.max_attempts,
        command,
        tactile: std::env::current_exe().unwrap_or_else(|_| "tactile".into()),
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
    let command = worker_command(plan, false)?;
    let opts = options(args, plan, command);
    print!("{}", slurm::dry_run(&store_dir, &plan.sweep.name, &queue, next_submission, &opts));
    eprintln!("tactile: dry run: {} run(s) would be submitted as one job array; nothing was submitted or written", queue.len());
    Ok(ExitCode::SUCCESS)
}
