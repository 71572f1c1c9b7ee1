//! `tactile run` on the Slurm backend: the worker command as the compute nodes run it and the
//! backend's options.

use crate::args::RunArgs;
use crate::envvars;
use crate::pyenv::{self, PyEnv};
use anyhow::Result;
use tactile_core::plan::Plan;
use tactile_runner::slurm::SlurmOptions;
use tactile_runner::worker::WorkerCommand;

/// The worker command inside the allocation: `TACTILE_WORKER`, else `[slurm] python`, else the
/// project's environment (set up here, on the shared filesystem, unless `setup` is false).
pub(super) fn worker_command(plan: &Plan, setup: bool) -> Result<WorkerCommand> {
    if envvars::get(envvars::WORKER).is_some() {
        return super::worker_command(setup);
    }
    if let Some(python) = &plan.slurm.python {
        return Ok(WorkerCommand {
            program: python.display().to_string(),
            args: vec!["-m".into(), "tactile".into(), "train".into()],
            env: pyenv::worker_env(),
        });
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
