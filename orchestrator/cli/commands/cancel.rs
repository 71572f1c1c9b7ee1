//! `tactile cancel`: cancel a sweep's Slurm jobs (its job arrays and the report job). The runs
//! keep their checkpoints; `tactile run` again resubmits them.

use crate::failure::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;
use tactile_runner::slurm::{self, SlurmError};
use tactile_store::Store;

/// `tactile cancel` arguments.
#[derive(Debug, clap::Args)]
pub struct CancelArgs {
    /// The sweep store (`results/<sweep>`) whose Slurm jobs to cancel.
    pub path: PathBuf,
}

pub fn cancel(args: &CancelArgs) -> Result<ExitCode> {
    let index = Store::open_read_only(&args.path).map_err(|e| bad_input(e.to_string()))?;
    let ids = slurm::cancel(&index).map_err(|e| match e {
        e @ SlurmError::NotFound { .. } => bad_input(e.to_string()),
        e => anyhow::Error::new(e),
    })?;
    if ids.is_empty() {
        eprintln!("tactile: {} has no Slurm jobs in the queue", args.path.display());
    } else {
        eprintln!(
            "tactile: cancelled Slurm job(s) {} of {}; workers checkpoint on the way out, and `tactile run` on the \
                plan resubmits the unfinished runs",
            ids.join(", "),
            args.path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
