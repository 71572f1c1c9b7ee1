//! Helpers: run the binary, write plans, read stores.

#![allow(dead_code)]

pub mod slurm;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A `tactile` command.
pub fn tactile() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tactile"));
    c.env_remove("TACTILE_WORKER").env_remove("FAULTS");
    c
}

/// A `tactile` command that uses the fault-injection worker.
pub fn tactile_with_fake_worker(faults: &str) -> Command {
    let mut c = tactile();
    c.env("TACTILE_WORKER", format!("python3 {}", root().join("tests/fault_worker.py").display()));
    c.env("FAULTS", faults);
    c
}

/// Output as text, for messages.
pub fn text(o: &Output) -> String {
    format!("status: {}\nstdout:\n{}\nstderr:\n{}", o.status, String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A plan for the fake worker, stored under `dir`: `configs` are `(label, regions)`.
pub fn write_plan(dir: &Path, name: &str, configs: &[(&str, &str)], extra_sweep: &str, epochs: u64) -> PathBuf {
    let mut plan = format!(
        "[sweep]\nname = \"{name}\"\nresults_dir = \"{}\"\njobs = 2\nmax_attempts = 2\n{extra_sweep}\n\n[budget]\nepochs = {epochs}\nnum_envs = 2\ncheckpoint_every = 1\n\n[[object]]\nname = \"tennis\"\n",
        dir.join("results").display()
    );
    for (label, regions) in configs {
        plan.push_str(&format!("\n[[config]]\nlabel = \"{label}\"\nregions = [{regions}]\n"));
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, plan).expect("write plan");
    path
}

/// `tactile status --json` of a store.
pub fn status_json(store: &Path) -> serde_json::Value {
    let out = tactile().args(["status", "--json"]).arg(store).output().expect("status");
    assert!(out.status.success(), "{}", text(&out));
    serde_json::from_slice(&out.stdout).expect("json")
}

/// Every run folder of a store.
pub fn run_dirs(store: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(store.join("runs")).expect("runs").map(|e| e.expect("entry").path()).collect();
    v.sort();
    v
}

/// Is the real worker environment set up? When `TACTILE_REQUIRE_WORKER=1` (the test script
/// sets it) a missing environment is a failure, never a silent pass.
pub fn real_worker_available() -> bool {
    let venv = std::env::var("TACTILE_VENV").map(PathBuf::from).unwrap_or_else(|_| root().join(".tactile/venv"));
    let ok = venv.join("bin/python").exists() && venv.join("tactile-stamp.txt").exists();
    if !ok {
        assert!(
            std::env::var("TACTILE_REQUIRE_WORKER").as_deref() != Ok("1"),
            "the worker environment {} is missing; run `cargo run -- setup`",
            venv.display()
        );
        eprintln!("skipped: the worker environment {} is not set up (run `cargo run -- setup`)", venv.display());
    }
    ok
}

/// How often the fake worker finished the run in `run` (it appends a line to `completions.log`).
pub fn completions(run: &Path) -> usize {
    std::fs::read_to_string(run.join("completions.log")).map_or(0, |s| s.lines().count())
}

/// Poll `f` until it holds; fail the test after `limit`.
pub fn wait_until(what: &str, limit: Duration, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Wait until the store has `runs` run folders and each holds a checkpoint (so the orchestrator
/// is past its setup and every worker has made progress).
pub fn wait_for_checkpoints(store: &Path, runs: usize, limit: Duration) {
    wait_until("checkpoints", limit, || {
        store.join("runs").exists() && {
            let dirs = run_dirs(store);
            dirs.len() == runs && dirs.iter().all(|r| r.join("checkpoint.json").exists())
        }
    });
}
