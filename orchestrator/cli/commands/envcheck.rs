//! `tactile env check`: the worker's `env-check` command, run in the worker environment.

use crate::pyenv::PyEnv;
use anyhow::{Context, Result};
use std::path::Path;
use std::process::{Command, ExitCode};

pub fn check(
    object: &str,
    regions: &str,
    backend: &str,
    device: &str,
    json: bool,
    render: Option<&Path>,
) -> Result<ExitCode> {
    let env = PyEnv::locate();
    env.ensure()?;
    let mut cmd = Command::new(env.python());
    cmd.args([
        "-m",
        "tactile",
        "env-check",
        "--object",
        object,
        "--regions",
        regions,
        "--backend",
        backend,
        "--device",
        device,
    ]);
    if json {
        cmd.arg("--json");
    }
    if let Some(r) = render {
        cmd.arg("--render").arg(r);
    }
    let status = cmd.status().with_context(|| format!("running {}", env.python().display()))?;
    Ok(ExitCode::from(status.code().map_or(1, |c| c.clamp(0, 255) as u8)))
}
