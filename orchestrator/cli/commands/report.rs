//! `tactile report`: the analysis of a sweep.

use crate::failure::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// `tactile report` arguments.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The sweep store, run folder or file to work on.
    pub path: PathBuf,
}

pub fn report(args: &ReportArgs) -> Result<ExitCode> {
    Err(bad_input(format!("`tactile report` is not available in this build yet ({})", args.path.display())))
}
