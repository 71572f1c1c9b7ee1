//! The Python worker environment: a virtual environment with the pinned requirements and the
//! `tactile` package (whose native module maturin builds from the Rust core), created on first
//! use, reused while its inputs are unchanged, and updated when a pin or the core changes.

use crate::envvars;
use crate::failure::bad_input;
use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

/// uv, the installer used for the environment; pinned so every setup resolves the same way.
pub const UV_VERSION: &str = "0.13.14";

/// Files whose content decides the environment (a change triggers an update).
const STAMP_INPUTS: [&str; 6] = [
    "python_worker/requirements.txt",
    "python_worker/pyproject.toml",
    "orchestrator/py",
    "orchestrator/core",
    "mjcf",
    "Cargo.lock",
];

/// Where the environment lives.
pub struct PyEnv {
    /// Project root.
    pub root: PathBuf,
    /// The virtual environment.
    pub venv: PathBuf,
}

impl PyEnv {
    /// The environment of this project (see `envvars`).
    pub fn locate() -> PyEnv {
        let root = envvars::get(envvars::ROOT).map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
        let venv = envvars::get(envvars::VENV).map_or_else(|| root.join(".tactile/venv"), PathBuf::from);
        PyEnv { root, venv }
    }

    /// The environment's interpreter.
    pub fn python(&self) -> PathBuf {
        self.venv.join("bin/python")
    }

    fn stamp_file(&self) -> PathBuf {
        self.venv.join("tactile-stamp.txt")
    }

    fn tools(&self) -> PathBuf {
        self.venv.with_file_name(format!(
            "{}-tools",
            self.venv.file_name().map_or("venv".into(), |n| n.to_string_lossy().into_owned())
        ))
    }

    /// The Python of the tools environment (it has pip, which downloads wheels for another
    /// Python and platform).
    pub fn tools_python(&self) -> PathBuf {
        self.tools().join("bin/python")
    }

    fn uv(&self) -> PathBuf {
        self.tools().join("bin/uv")
    }

    /// Hash of everything the environment is built from.
    pub fn expected_stamp(&self) -> Result<String> {
        let mut files = Vec::new();
        for input in STAMP_INPUTS {
            collect_files(&self.root.join(input), &mut files);
        }
        if files.is_empty() {
            return Err(bad_input(format!(
                "{} does not look like the tactile project (no python_worker/requirements.txt); set {} to the repository",
                self.root.display(),
                envvars::ROOT
            )));
        }
        files.sort();
        let mut h = Sha256::new();
        h.update(UV_VERSION.as_bytes());
        for f in files {
            h.update(f.strip_prefix(&self.root).unwrap_or(&f).to_string_lossy().as_bytes());
            h.update(std::fs::read(&f).with_context(|| format!("reading {}", f.display()))?);
        }
        Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
    }

    /// Is the environment there and built from the current inputs?
    pub fn state(&self) -> Result<EnvState> {
        if !self.python().exists() {
            return Ok(EnvState::Missing);
        }
        let have = std::fs::read_to_string(self.stamp_file()).unwrap_or_default();
        Ok(if have.trim() == self.expected_stamp()? { EnvState::Current } else { EnvState::Stale })
    }

    /// The lock file of the environment: `tactile run` holds it shared while its workers may
    /// start, `setup` takes it exclusively before changing anything.
    fn lock_file(&self) -> Result<std::fs::File> {
        let path = self.venv.with_extension("lock");
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        std::fs::File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))
    }

    /// Keep the environment from being rebuilt while this process lives (its workers import the
    /// package as they start): a shared lock, held until exit. Waits while a setup runs.
    pub fn hold_while_running(&self) -> Result<()> {
        static HELD: std::sync::OnceLock<std::fs::File> = std::sync::OnceLock::new();
        let f = self.lock_file()?;
        f.lock_shared().with_context(|| format!("locking {}", self.venv.with_extension("lock").display()))?;
        let _ = HELD.set(f);
        Ok(())
    }

    /// Set up the environment unless it is current.
    pub fn ensure(&self) -> Result<()> {
        match self.state()? {
            EnvState::Current => Ok(()),
            state => {
                eprintln!("tactile: worker environment {} ({}), setting it up", self.venv.display(), state.describe());
                self.setup(false)
            }
        }
    }

    /// Create or update the environment.
    pub fn setup(&self, force: bool) -> Result<()> {
        let stamp = self.expected_stamp()?;
        if !force && self.state()? == EnvState::Current {
            eprintln!("tactile: worker environment {} is up to date", self.venv.display());
            return Ok(());
        }
        let lock = self.lock_file()?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(bad_input(format!(
                    "the worker environment {} is in use by a running `tactile run`: rebuilding it now would break \
                        the workers it starts meanwhile; wait for that sweep to finish (or stop it with Ctrl-C; it resumes), then run this again",
                    self.venv.display()
                )));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(
                    anyhow::Error::new(e).context(format!("locking {}", self.venv.with_extension("lock").display()))
                );
            }
        }
        let base = base_python()?;
        if !self.uv().exists() {
            step("installing uv (the environment installer)");
            run(
                Command::new(&base).args(["-m", "venv"]).arg(self.tools()),
                "creating the installer's venv",
                "on Debian or Ubuntu, `apt-get install python3-venv`",
            )?;
            run(
                Command::new(self.tools().join("bin/python")).args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    &format!("uv=={UV_VERSION}"),
                ]),
                "installing uv with pip",
                "check that PyPI is reachable (pip's index settings apply)",
            )?;
        }
        if force || !self.python().exists() {
            step(&format!("creating {}", self.venv.display()));
            run(
                Command::new(self.uv())
                    .args(["venv", "--quiet", "--allow-existing", "--python"])
                    .arg(&base)
                    .arg(&self.venv),
                "creating the virtual environment",
                "",
            )?;
        }
        let requirements = self.root.join("python_worker/requirements.txt");
        step("installing the pinned requirements (torch alone is about 3 GB to download the first time)");
        run(
            Command::new(self.uv()).args(["pip", "sync", "--python"]).arg(self.python()).arg(&requirements),
            "installing python_worker/requirements.txt",
            "check that PyPI is reachable and the disk has about 6 GB free",
        )?;
        step("building the native module and installing the worker package");
        run(
            Command::new(self.uv())
                .args(["pip", "install", "--no-deps", "--python"])
                .arg(self.python())
                .arg("-e")
                .arg(self.root.join("python_worker")),
            "building python_worker (maturin compiles orchestrator/py)",
            "the Rust toolchain must be on the PATH",
        )?;
        let info = self.info()?;
        check_native(&info)?;
        std::fs::write(self.stamp_file(), stamp).with_context(|| format!("writing {}", self.stamp_file().display()))?;
        step("worker environment ready");
        Ok(())
    }

    /// `python -m tactile info`, parsed.
    pub fn info(&self) -> Result<serde_json::Value> {
        self.json_command("info")
    }

    /// `python -m tactile gpu-info`: torch's CUDA devices, Warp's devices and driver, and a kernel
    /// compiled on each device (for `tactile doctor`; it takes seconds).
    pub fn gpu_info(&self) -> Result<serde_json::Value> {
        self.json_command("gpu-info")
    }

    fn json_command(&self, command: &str) -> Result<serde_json::Value> {
        let out = Command::new(self.python())
            .args(["-m", "tactile", command])
            .output()
            .with_context(|| format!("running {} -m tactile {command}", self.python().display()))?;
        if !out.status.success() {
            return Err(bad_input(format!(
                "{} -m tactile {command} failed ({}):\n{}\nhint: run `tactile setup --force`",
                self.python().display(),
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        serde_json::from_slice(&out.stdout)
            .with_context(|| format!("`python -m tactile {command}` printed something that is not JSON"))
    }

    /// The command that trains one run.
    pub fn worker_command(&self) -> tactile_runner::worker::WorkerCommand {
        tactile_runner::worker::WorkerCommand {
            program: self.python().to_string_lossy().into_owned(),
            args: vec!["-m".into(), "tactile".into(), "train".into()],
            env: worker_env(),
        }
    }
}

/// Environment of every worker: one thread per math library, so one worker uses one core.
pub fn worker_env() -> Vec<(String, String)> {
    ["OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "TACTILE_TORCH_THREADS"]
        .into_iter()
        .map(|k| (k.to_string(), "1".to_string()))
        .chain([("PYTHONUNBUFFERED".to_string(), "1".to_string())])
        .collect()
}

/// Is the environment usable?
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnvState {
    /// Built from the current inputs.
    Current,
    /// Built from other inputs (a pin or the core changed).
    Stale,
    /// Not there.
    Missing,
}

impl EnvState {
    /// In words.
    pub fn describe(self) -> &'static str {
        match self {
            EnvState::Current => "up to date",
            EnvState::Stale => "out of date: a pin or the Rust core changed",
            EnvState::Missing => "not created yet",
        }
    }
}

/// Does the native module speak our protocol and embed our catalogs?
pub fn check_native(info: &serde_json::Value) -> Result<()> {
    let native = &info["native"];
    if let Some(e) = native.get("error") {
        return Err(bad_input(format!(
            "the native module `tactile._core` does not load: {e}\nhint: run `tactile setup --force`"
        )));
    }
    let want_hash = tactile_core::hash::catalog_hash();
    let protocol = native["protocol"].as_u64().unwrap_or(0);
    if native["catalog_hash"].as_str() != Some(want_hash.as_str())
        || protocol != u64::from(tactile_core::protocol::PROTOCOL_VERSION)
    {
        return Err(bad_input(format!(
            "the native module was built from other sources than this `tactile` (catalog {} vs {}, protocol \
                {protocol} vs {})\nhint: run `tactile setup --force`",
            native["catalog_hash"].as_str().unwrap_or("?").chars().take(12).collect::<String>(),
            &want_hash[..12],
            tactile_core::protocol::PROTOCOL_VERSION
        )));
    }
    Ok(())
}

/// The interpreter that creates the environment.
pub fn base_python() -> Result<PathBuf> {
    let candidates: Vec<String> = match envvars::get(envvars::PYTHON) {
        Some(p) => vec![p],
        None => vec!["python3.11".into(), "python3".into()],
    };
    let mut tried = Vec::new();
    for c in &candidates {
        let out = Command::new(c)
            .args(["-c", "import sys; print(sys.version_info[0], sys.version_info[1]); print(sys.executable)"])
            .output();
        match out {
            Ok(o) if o.status.success() => {
                let text = String::from_utf8_lossy(&o.stdout).into_owned();
                let mut lines = text.lines();
                let version: Vec<u32> = lines.next().unwrap_or("").split(' ').filter_map(|v| v.parse().ok()).collect();
                let exe = lines.next().unwrap_or(c).to_string();
                if version.len() == 2 && (version[0], version[1]) >= (3, 11) {
                    return Ok(PathBuf::from(exe));
                }
                tried.push(format!(
                    "{c} is Python {}",
                    version.iter().map(u32::to_string).collect::<Vec<_>>().join(".")
                ));
            }
            Ok(o) => tried.push(format!("{c} failed: {}", String::from_utf8_lossy(&o.stderr).trim())),
            Err(e) => tried.push(format!("{c}: {e}")),
        }
    }
    Err(bad_input(format!(
        "the worker environment needs Python 3.11 or newer ({}); install it or set {}=/path/to/python3.11",
        tried.join("; "),
        envvars::PYTHON
    )))
}

fn step(what: &str) {
    eprintln!("tactile setup: {what}");
}

fn run(cmd: &mut Command, what: &str, hint: &str) -> Result<()> {
    let program = cmd.get_program().to_string_lossy().into_owned();
    let status = cmd.status().with_context(|| format!("{what}: could not start {program}"))?;
    if !status.success() {
        let hint = if hint.is_empty() { String::new() } else { format!("\nhint: {hint}") };
        return Err(bad_input(format!("{what} failed ({status}); its output is above{hint}")));
    }
    Ok(())
}

fn collect_files(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_file() {
        out.push(path.to_path_buf());
    } else if let Ok(entries) = std::fs::read_dir(path) {
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name();
            if name == "target" || name.to_string_lossy().starts_with('.') {
                continue;
            }
            collect_files(&p, out);
        }
    }
}
