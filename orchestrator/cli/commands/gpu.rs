//! `tactile gpu kit`: everything the worker's GPU path needs, carried to an offline GPU node.
//!
//! The native module is built here as a wheel (abi3: one build serves every CPython from 3.11,
//! so the node needs no Rust toolchain), then `python -m tactile gpu-kit` in the worker
//! environment picks, downloads and packs the wheels the node lacks (`tactile.gpu.kit`;
//! docs/gpu.md, "Checking on an offline GPU node").

use crate::failure::bad_input;
use crate::pyenv::PyEnv;
use crate::scratch::Scratch;
use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::{Command, ExitCode};

/// `tactile gpu`.
#[derive(Debug, Subcommand)]
pub enum GpuCommand {
    /// Build an offline kit for a GPU node: the wheels its Python lacks, in parts, with
    /// SHA-256s and `install.sh TARGET` (no network or Rust needed there).
    Kit(KitArgs),
}

/// How the native module's wheel is compiled.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Profile {
    /// Optimised (what a node should run).
    Release,
    /// Unoptimised, faster to build (for checking the kit itself).
    Dev,
}

/// `tactile gpu kit`.
#[derive(Debug, Args)]
pub struct KitArgs {
    /// The node's Python, MAJOR.MINOR.
    #[arg(long, default_value = "3.12")]
    pub python: String,
    /// The node's `pip freeze`: what it has is left out of the kit, and every pin it has at
    /// another version is listed (it runs with its own).
    #[arg(long)]
    pub have: Option<PathBuf>,
    /// A new folder for the kit.
    #[arg(long)]
    pub out: PathBuf,
    /// The largest file the node's transfers take, MiB; bigger files are split into parts.
    #[arg(long, default_value_t = 60.0)]
    pub part_mib: f64,
    /// How to compile the native module.
    #[arg(long, value_enum, default_value = "release")]
    pub profile: Profile,
}

/// Run a `tactile gpu` command.
pub fn gpu(command: &GpuCommand) -> Result<ExitCode> {
    match command {
        GpuCommand::Kit(args) => kit(args),
    }
}

fn kit(args: &KitArgs) -> Result<ExitCode> {
    if args.out.exists() && std::fs::read_dir(&args.out).is_ok_and(|mut d| d.next().is_some()) {
        return Err(bad_input(format!("{}: not empty; give a new folder to --out", args.out.display())));
    }
    if let Some(have) = &args.have
        && !have.is_file()
    {
        return Err(bad_input(format!(
            "{}: no such file; on the node, `python3 -m pip freeze > freeze.txt` writes it",
            have.display()
        )));
    }
    if args.part_mib.is_nan() || args.part_mib <= 0.0 {
        return Err(bad_input(format!("--part-mib {}: give a size above 0", args.part_mib)));
    }
    let env = PyEnv::locate();
    env.ensure()?;
    let built = Scratch::new("tactile-gpu-kit")?;
    eprintln!("tactile gpu kit: building the native module's wheel (maturin, {:?})", args.profile);
    let mut maturin = Command::new(env.venv.join("bin/maturin"));
    maturin.current_dir(env.root.join("python_worker")).args(["build", "--quiet", "--out"]).arg(built.path());
    if matches!(args.profile, Profile::Release) {
        maturin.arg("--release");
    }
    let status = maturin.status().context("running maturin from the worker environment")?;
    if !status.success() {
        anyhow::bail!("maturin could not build the native module's wheel ({status})");
    }
    let wheels: Vec<PathBuf> = std::fs::read_dir(built.path())?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "whl"))
        .collect();
    let [wheel] = wheels.as_slice() else {
        anyhow::bail!("maturin wrote {} wheels into {}, expected one", wheels.len(), built.path().display());
    };
    let mut cmd = Command::new(env.python());
    cmd.args(["-m", "tactile", "gpu-kit", "--python", &args.python, "--out"])
        .arg(&args.out)
        .arg("--part-mib")
        .arg(args.part_mib.to_string())
        .arg("--requirements")
        .arg(env.root.join("python_worker/requirements.txt"))
        .arg("--worker")
        .arg(env.root.join("python_worker"))
        .arg("--wheel")
        .arg(wheel)
        .arg("--pip")
        .arg(env.tools_python());
    if let Some(have) = &args.have {
        cmd.arg("--have").arg(have);
    }
    let status = cmd.status().context("running `python -m tactile gpu-kit` in the worker environment")?;
    if !status.success() {
        return Ok(ExitCode::from(status.code().and_then(|c| u8::try_from(c).ok()).unwrap_or(1)));
    }
    eprintln!(
        "tactile gpu kit: written to {}; copy the folder to the node and run `bash install.sh TARGET` there (docs/gpu.md)",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
