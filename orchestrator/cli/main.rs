//! `tactile`: plans, runs, resumes and aggregates tactile-sensing sweeps.
//!
//! `main` only parses the arguments, runs the command and turns the outcome into an exit code:
//! 0 success, 1 runs failed (or a check failed), 2 bad input (plan, paths, environment),
//! 130 stopped by Ctrl-C.

mod args;
mod commands;
mod console;
mod envvars;
mod failure;
mod progress;
mod pyenv;
mod scratch;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    if !matches!(cli.command, args::Command::Run(_)) {
        tactile_runner::sys::quiet_on_closed_stdout();
    }
    match commands::run(cli) {
        Ok(code) => code,
        Err(err) => failure::report(&err),
    }
}
