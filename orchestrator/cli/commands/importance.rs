//! `tactile importance`: region importance from a CSV of scores.

use crate::failure::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// `tactile importance` arguments.
#[derive(Debug, clap::Args)]
pub struct ImportanceArgs {
    /// The sweep store, run folder or file to work on.
    pub path: PathBuf,
}

pub fn importance(args: &ImportanceArgs) -> Result<ExitCode> {
    Err(bad_input(format!("`tactile importance` is not available in this build yet ({})", args.path.display())))
}
