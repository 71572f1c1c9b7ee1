//! `tactile cancel`: cancel a sweep's Slurm jobs.

use crate::failure::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// `tactile cancel` arguments.
#[derive(Debug, clap::Args)]
pub struct CancelArgs {
    /// The sweep store, run folder or file to work on.
    pub path: PathBuf,
}

pub fn cancel(args: &CancelArgs) -> Result<ExitCode> {
    Err(bad_input(format!("`tactile cancel` is not available in this build yet ({})", args.path.display())))
}
