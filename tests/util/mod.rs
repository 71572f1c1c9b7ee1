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
    format!(
        "status: {}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A plan for the fake worker, stored under `dir`: `configs` are `(label, regions)`.
pub fn write_plan(dir: &Path, name: &str, configs: &[(&str, &str)], extra_sweep: &str, epochs: u64) -> PathBuf {
    let mut plan = format!(
        "[sweep]\nname = \"{name}\"\nresults_dir = \"{}\"\njobs = 2\nmax_attempts = \
            2\n{extra_sweep}\n\n[budget]\nepochs = {epochs}\nnum_envs = 2\ncheckpoint_every = 1\n\n[[object]]\nname = \"tennis\"\n",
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

/// Say that a test (or part of one) did not run, and why. Under `CI` (set by `.ci/run`) a skip is
/// a failure: the environment CI builds has everything these tests need. The message goes straight
/// to stderr, past the harness's capture, so a skip is never silent.
pub fn skipped(why: &str) {
    let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0");
    assert!(!ci, "CI is set, so this may not be skipped: {why}");
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED: {why}");
}

/// Every run folder of a store.
pub fn run_dirs(store: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(store.join("runs")).expect("runs").map(|e| e.expect("entry").path()).collect();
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
        skipped(&format!("the worker environment {} is not set up (run `cargo run -- setup`)", venv.display()));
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
            dirs.len() == runs && dirs.iter().all(|r| !checkpoints(r).is_empty())
        }
    });
}

/// The checkpoint files of a run folder (`checkpoints/epoch-NNNNN.pt`), oldest first.
pub fn checkpoints(run: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(run.join("checkpoints")) else { return Vec::new() };
    let mut v: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("epoch-") && n.ends_with(".pt"))
        })
        .collect();
    v.sort();
    v
}

/// A small tmpfs, mounted for one test and unmounted when dropped: a disk that fills up.
pub struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    /// Where it is mounted.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("--lazy").arg(self.dir.path()).status();
    }
}

/// Mount a tmpfs of `size` (`mount -t tmpfs -o size=SIZE`, which needs root) for `test`; `None`
/// (after printing why, past the harness's capture) when that cannot be done here. Under CI (`CI`
/// set; CI runs as root) a tmpfs that cannot be mounted is a failure, never a silent pass.
pub fn small_tmpfs(test: &str, size: &str) -> Option<Tmpfs> {
    let dir = tempfile::tempdir().expect("tmp");
    let out =
        Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(dir.path()).output();
    let why = match out {
        Ok(o) if o.status.success() => return Some(Tmpfs { dir }),
        Ok(o) => String::from_utf8_lossy(&o.stderr).trim().to_string(),
        Err(e) => format!("cannot run `mount`: {e}"),
    };
    assert!(std::env::var_os("CI").is_none(), "CI is set but {test} could not mount a tmpfs: {why}");
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: cannot mount a tmpfs here ({why}); run the tests as root to cover a full disk"
    );
    None
}

/// Fill the file system of `dir` with one file until it has no space left; returns that file.
pub fn fill_disk(dir: &Path) -> PathBuf {
    use std::io::Write;
    let path = dir.join("filler");
    let mut f = std::fs::File::create(&path).expect("filler");
    let chunk = vec![0u8; 64 * 1024];
    loop {
        match f.write(&chunk) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) if e.raw_os_error() == Some(28) => break,
            Err(e) => panic!("filling {}: {e}", dir.display()),
        }
    }
    path
}

/// Copy the folder `from` to `to`, files and sub-folders.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read dir").flatten() {
        if e.path().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).expect("copy");
        }
    }
}
