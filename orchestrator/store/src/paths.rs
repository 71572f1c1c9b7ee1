//! Every file name of a store, in one place.

use std::path::{Path, PathBuf};
use tactile_core::layout;

/// The SQLite index file.
pub const DB_FILE: &str = "index.sqlite";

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

    /// The single-writer lock.
    pub fn lock(&self) -> PathBuf {
        self.root.join(".lock")
    }

    /// Copy of plan revision `rev`.
    pub fn plan_copy(&self, rev: i64) -> PathBuf {
        self.root.join("plans").join(format!("plan-{rev:03}.toml"))
    }

    /// Folder holding the run folders.
    pub fn runs_dir(&self) -> PathBuf {
        self.root.join("runs")
    }

    /// Paths of one run.
    pub fn run(&self, run_id: &str) -> RunPaths {
        RunPaths { root: self.runs_dir().join(run_id) }
    }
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
}
