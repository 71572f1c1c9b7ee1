//! Every file name of a store, in one place.

use std::path::{Path, PathBuf};
use tactile_core::layout;

/// The SQLite index file.
pub const DB_FILE: &str = "index.sqlite";

/// The folder of the Slurm backend's submissions (`sub-NNNN/`, named by the runner).
pub const SLURM_DIR: &str = "slurm";

/// Paths of a sweep store.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StorePaths {
    root: PathBuf,
}

impl StorePaths {
    /// Paths under `root`.
    pub fn new(root: &Path) -> Self {
        StorePaths { root: root.to_path_buf() }
    }

    /// The store folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The SQLite index.
    pub fn db(&self) -> PathBuf {
        self.root.join(DB_FILE)
    }

    /// The files SQLite keeps beside the index in WAL mode (`-wal`, `-shm`).
    pub fn db_sidecars(&self) -> [PathBuf; 2] {
        [self.root.join(format!("{DB_FILE}-wal")), self.root.join(format!("{DB_FILE}-shm"))]
    }

    /// The single-writer lock.
    pub fn lock(&self) -> PathBuf {
        self.root.join(".lock")
    }

    /// Copy of plan revision `rev`.
    pub fn plan_copy(&self, rev: i64) -> PathBuf {
        self.plans_dir().join(format!("plan-{rev:03}.toml"))
    }

    /// Folder of the plan copies.
    pub fn plans_dir(&self) -> PathBuf {
        self.root.join("plans")
    }

    /// The plan copies in the store, `(revision, path)`, oldest first.
    pub fn plan_copies(&self) -> Vec<(i64, PathBuf)> {
        numbered_files(&self.plans_dir(), |name| name.strip_prefix("plan-")?.strip_suffix(".toml")?.parse().ok())
    }

    /// Folder holding the run folders.
    pub fn runs_dir(&self) -> PathBuf {
        self.root.join("runs")
    }

    /// Paths of one run.
    pub fn run(&self, run_id: &str) -> RunPaths {
        RunPaths { root: self.runs_dir().join(run_id) }
    }

    /// The names of the run folders in the store, sorted.
    pub fn run_folders(&self) -> Vec<String> {
        let Ok(entries) = std::fs::read_dir(self.runs_dir()) else { return Vec::new() };
        let mut ids: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
            .filter_map(|e| e.file_name().to_str().map(str::to_string))
            .filter(|name| !name.starts_with('.'))
            .collect();
        ids.sort();
        ids
    }

    /// The Slurm submission folders in the store, `(submission, path)`, oldest first.
    pub fn slurm_submissions(&self) -> Vec<(i64, PathBuf)> {
        numbered_files(&self.root.join(SLURM_DIR), |name| name.strip_prefix("sub-")?.parse().ok())
    }
}

/// The entries of `dir` whose names `number` parses, sorted by that number.
fn numbered_files<T: Ord + Copy>(dir: &Path, number: impl Fn(&str) -> Option<T>) -> Vec<(T, PathBuf)> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut out: Vec<(T, PathBuf)> =
        entries.filter_map(|e| e.ok()).filter_map(|e| Some((number(e.file_name().to_str()?)?, e.path()))).collect();
    out.sort_by_key(|(n, _)| *n);
    out
}

/// Paths of one run folder (what the orchestrator and the worker write).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPaths {
    root: PathBuf,
}

impl RunPaths {
    /// Paths of the run folder `root`.
    pub fn new(root: &Path) -> Self {
        RunPaths { root: root.to_path_buf() }
    }

    /// The run folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The run id: the folder's name.
    pub fn run_id(&self) -> String {
        self.root.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }

    /// `spec.json`, written by the orchestrator.
    pub fn spec(&self) -> PathBuf {
        self.root.join(layout::SPEC)
    }

    /// `result.json`, written by the worker when the run is complete.
    pub fn result(&self) -> PathBuf {
        self.root.join(layout::RESULT)
    }

    /// Per-epoch metrics (JSON lines), written by the worker.
    pub fn metrics(&self) -> PathBuf {
        self.root.join(layout::METRICS)
    }

    /// Checkpoints, written by the worker.
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join(layout::CHECKPOINTS)
    }

    /// The checkpoint files, `(epoch, path)`, oldest first (temporary and set-aside files are not
    /// checkpoints).
    pub fn checkpoint_files(&self) -> Vec<(u64, PathBuf)> {
        numbered_files(&self.checkpoints(), layout::checkpoint_epoch)
    }

    /// Recorded evaluation episodes (MCAP).
    pub fn episodes(&self) -> PathBuf {
        self.root.join(layout::EPISODES)
    }

    /// The compiled scene the worker trained on.
    pub fn scene(&self) -> PathBuf {
        self.root.join(layout::SCENE)
    }

    /// Worker logs.
    pub fn logs(&self) -> PathBuf {
        self.root.join(layout::LOGS)
    }

    /// Standard error of attempt `n`.
    pub fn attempt_stderr(&self, n: i64) -> PathBuf {
        self.logs().join(format!("attempt-{n}.stderr"))
    }

    /// Protocol lines of attempt `n` as received.
    pub fn attempt_events(&self, n: i64) -> PathBuf {
        self.logs().join(format!("attempt-{n}.events.jsonl"))
    }

    /// Written when the run gave up after attempt `n` (the reason): a rebuilt index keeps the run
    /// failed.
    pub fn attempt_gave_up(&self, n: i64) -> PathBuf {
        self.logs().join(format!("attempt-{n}.gave-up"))
    }

    /// The attempt numbers that have a log (stderr or protocol lines), in order.
    pub fn logged_attempts(&self) -> Vec<i64> {
        let number = |name: &str| -> Option<i64> {
            let rest = name.strip_prefix("attempt-")?;
            rest.strip_suffix(".stderr").or_else(|| rest.strip_suffix(".events.jsonl"))?.parse().ok()
        };
        let mut out: Vec<i64> = numbered_files(&self.logs(), number).into_iter().map(|(n, _)| n).collect();
        out.dedup();
        out
    }
}
