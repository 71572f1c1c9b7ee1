//! `tactile view`: recorded episodes in the Rerun viewer.

use crate::failure::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// `tactile view` arguments.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// The sweep store, run folder or file to work on.
    pub path: PathBuf,
}

pub fn view(args: &ViewArgs) -> Result<ExitCode> {
    Err(bad_input(format!("`tactile view` is not available in this build yet ({})", args.path.display())))
}
