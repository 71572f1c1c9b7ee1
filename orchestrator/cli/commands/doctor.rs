//! `tactile setup` and `tactile doctor`: the Python worker environment.

use crate::failure::EXIT_FAILED;
use crate::pyenv::{self, EnvState, PyEnv};
use anyhow::Result;
use std::process::ExitCode;

pub fn setup(force: bool) -> Result<ExitCode> {
    PyEnv::locate().setup(force)?;
    Ok(ExitCode::SUCCESS)
}

pub fn doctor() -> Result<ExitCode> {
    let env = PyEnv::locate();
    let mut ok = true;
    println!("project root     {}", env.root.display());
    match pyenv::base_python() {
        Ok(p) => println!("base python      {}", p.display()),
        Err(e) => {
            ok = false;
            println!("base python      PROBLEM: {e}");
        }
    }
    let state = env.state()?;
    println!("environment      {} ({})", env.venv.display(), state.describe());
    if state == EnvState::Missing {
        println!("hint: run `tactile setup` (or any `tactile run`, which sets it up)");
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    ok &= state == EnvState::Current;
    match env.info() {
        Ok(info) => {
            println!("interpreter      {}", info["executable"].as_str().unwrap_or("?"));
            if let Some(v) = info["versions"].as_object() {
                for (k, v) in v {
                    println!("  {k:<19}{}", v.as_str().unwrap_or("?"));
                }
            }
            println!("MuJoCo           {}", info["mujoco_version"].as_str().unwrap_or("?"));
            match pyenv::check_native(&info) {
                Ok(()) => println!(
                    "native module    matches this tactile (catalog {}, protocol v{})",
                    info["native"]["catalog_hash"].as_str().unwrap_or("").chars().take(12).collect::<String>(),
                    info["native"]["protocol"]
                ),
                Err(e) => {
                    ok = false;
                    println!("native module    PROBLEM: {e}");
                }
            }
        }
        Err(e) => {
            ok = false;
            println!("interpreter      PROBLEM: {e}");
        }
    }
    if !ok && state == EnvState::Stale {
        println!("hint: run `tactile setup` to update the environment");
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}
