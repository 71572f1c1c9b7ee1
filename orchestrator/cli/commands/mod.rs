//! The commands, one module each.

pub mod bench;
pub mod cancel;
mod doctor;
mod envcheck;
pub mod gpu;
pub mod importance;
mod plan;
pub mod report;
mod run;
mod status;
pub mod view;

use crate::args::{Cli, Command, EnvCommand, PlanCommand};
use anyhow::Result;
use std::process::ExitCode;

/// Run the command the user asked for.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Status(args) => status::status(&args),
        Command::Plan(PlanCommand::Check { plan, json, epochs, num_envs, pilot, effect }) => {
            plan::check(&plan, json, epochs, num_envs, pilot.as_deref(), effect)
        }
        Command::Plan(PlanCommand::Reference) => {
            print!("{}", tactile_core::plan::reference_markdown());
            Ok(ExitCode::SUCCESS)
        }
        Command::Env(EnvCommand::Check { object, regions, backend, device, json, render }) => {
            envcheck::check(&object, &regions, &backend, &device, json, render.as_deref())
        }
        Command::Report(args) => report::report(&args),
        Command::Importance(args) => importance::importance(&args),
        Command::View(args) => view::view(&args),
        Command::Cancel(args) => cancel::cancel(&args),
        Command::Bench(args) => bench::bench(&args),
        Command::Gpu(command) => gpu::gpu(&command),
        Command::Setup(args) => doctor::setup(args.force),
        Command::Doctor => doctor::doctor(),
    }
}

/// Load a plan, turning its error into a bad-input failure.
pub fn load_plan(path: &std::path::Path, epochs: Option<u64>, num_envs: Option<u64>) -> Result<tactile_core::Plan> {
    let mut plan = tactile_core::Plan::load(path).map_err(|e| crate::failure::bad_input(e.to_string()))?;
    plan.scale_budget(epochs, num_envs).map_err(|e| {
        crate::failure::bad_input(format!("{}: --num-envs {}: {e}", path.display(), num_envs.unwrap_or_default()))
    })?;
    Ok(plan)
}

/// A published store (run folders and plan copies, as `docs/results/<plan>/store` holds them)
/// has no index: rebuild it from the run folders, as `tactile run` would, and say so.
pub(crate) fn rebuild_missing_index(path: &std::path::Path) -> Result<()> {
    let paths = tactile_store::StorePaths::new(path);
    if paths.db().exists() || paths.run_folders().is_empty() || paths.plan_copies().is_empty() {
        return Ok(());
    }
    eprintln!(
        "tactile: {} has run folders and plan copies but no index: rebuilding it from the run folders",
        path.display()
    );
    let mut store = tactile_store::Store::open(path)
        .map_err(|e| crate::failure::bad_input(format!("{}: cannot rebuild the index: {e}", path.display())))?;
    for note in store.take_notes() {
        eprintln!("tactile: {note}");
    }
    Ok(())
}
