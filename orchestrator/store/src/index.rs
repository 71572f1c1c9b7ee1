//! The SQLite index of a store: plans, runs and attempts. Every change is one transaction, and
//! the database runs in WAL mode with full sync, so a killed process never leaves it half-written.

use crate::{Result, StoreError};
use rusqlite::{params, Connection, OpenFlags, OptionalExtension};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};
use tactile_core::results::RunResult;
use tactile_core::spec::RunSpec;

/// Version of the index schema.
pub const INDEX_SCHEMA_VERSION: i64 = 1;

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS plans(
  revision INTEGER PRIMARY KEY, hash TEXT NOT NULL, created_at REAL NOT NULL, text TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs(
  run_id TEXT PRIMARY KEY,
  config_id TEXT NOT NULL, label TEXT NOT NULL, regions TEXT NOT NULL, object TEXT NOT NULL,
  seed INTEGER NOT NULL,
  status TEXT NOT NULL DEFAULT 'pending',
  in_plan INTEGER NOT NULL DEFAULT 1,
  first_revision INTEGER NOT NULL,
  queue_pos INTEGER NOT NULL,
  attempts INTEGER NOT NULL DEFAULT 0,
  epochs_total INTEGER NOT NULL,
  epochs_done INTEGER NOT NULL DEFAULT 0,
  env_steps INTEGER NOT NULL DEFAULT 0,
  consecutive_successes REAL,
  steps_per_s REAL,
  started_at REAL, finished_at REAL, wall_s REAL,
  score REAL, final_cs REAL, error TEXT);
CREATE TABLE IF NOT EXISTS attempts(
  run_id TEXT NOT NULL, attempt INTEGER NOT NULL,
  started_at REAL NOT NULL, ended_at REAL, pid INTEGER,
  exit_code INTEGER, outcome TEXT, message TEXT, stderr_tail TEXT,
  PRIMARY KEY(run_id, attempt));
";

/// State of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Not started, or interrupted and waiting to resume.
    Pending,
    /// A worker is on it.
    Running,
    /// `result.json` is written.
    Done,
    /// Gave up after the attempt limit or on bad input.
    Failed,
}

impl RunStatus {
    fn as_str(self) -> &'static str {
        match self {
            RunStatus::Pending => "pending",
            RunStatus::Running => "running",
            RunStatus::Done => "done",
            RunStatus::Failed => "failed",
        }
    }

    fn parse(s: &str) -> RunStatus {
        match s {
            "running" => RunStatus::Running,
            "done" => RunStatus::Done,
            "failed" => RunStatus::Failed,
            _ => RunStatus::Pending,
        }
    }
}

/// How an attempt ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AttemptOutcome {
    /// Finished the run.
    Finished,
    /// Exited badly or died of a signal.
    Crashed,
    /// Said nothing for too long and was killed.
    Timeout,
    /// Stopped on request after a checkpoint.
    Interrupted,
    /// Rejected its input; retrying does not help.
    BadInput,
    /// Its orchestrator died while it ran.
    Lost,
}

impl AttemptOutcome {
    /// Name as stored.
    pub fn as_str(self) -> &'static str {
        match self {
            AttemptOutcome::Finished => "finished",
            AttemptOutcome::Crashed => "crashed",
            AttemptOutcome::Timeout => "timeout",
            AttemptOutcome::Interrupted => "interrupted",
            AttemptOutcome::BadInput => "bad_input",
            AttemptOutcome::Lost => "lost",
        }
    }

    /// Does this outcome use up one of the run's attempts?
    pub fn counts_against_limit(self) -> bool {
        matches!(self, AttemptOutcome::Crashed | AttemptOutcome::Timeout | AttemptOutcome::BadInput)
    }
}

/// One run as the index knows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    /// Run id.
    pub run_id: String,
    /// Configuration id.
    pub config_id: String,
    /// Configuration label.
    pub label: String,
    /// Region names.
    pub regions: Vec<String>,
    /// Object name.
    pub object: String,
    /// Seed.
    pub seed: u64,
    /// State.
    pub status: RunStatus,
    /// Part of the latest plan.
    pub in_plan: bool,
    /// Position in the queue.
    pub queue_pos: i64,
    /// Attempts started.
    pub attempts: i64,
    /// Failed attempts (those that count against the limit).
    pub failed_attempts: i64,
    /// Epochs of the budget.
    pub epochs_total: u64,
    /// Epochs reported so far.
    pub epochs_done: u64,
    /// Env steps reported so far.
    pub env_steps: u64,
    /// Latest consecutive successes.
    pub consecutive_successes: Option<f64>,
    /// Latest steps per second.
    pub steps_per_s: Option<f64>,
    /// Training wall time (s) from `result.json`.
    pub wall_s: Option<f64>,
    /// Score from `result.json`.
    pub score: Option<f64>,
    /// Last error.
    pub error: Option<String>,
}

/// One attempt.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttemptRow {
    /// Run id.
    pub run_id: String,
    /// Attempt number, from 1.
    pub attempt: i64,
    /// Process id.
    pub pid: Option<i64>,
    /// Exit code.
    pub exit_code: Option<i64>,
    /// Outcome.
    pub outcome: Option<String>,
    /// Message.
    pub message: Option<String>,
}

/// The database.
pub struct Index {
    conn: Connection,
    path: PathBuf,
}

fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

impl Index {
    /// Open or create the index at `path`.
    pub fn open(path: &Path) -> Result<Index> {
        let db = |source| StoreError::Db { path: path.to_path_buf(), source };
        let conn = Connection::open(path).map_err(db)?;
        conn.busy_timeout(std::time::Duration::from_secs(10)).map_err(db)?;
        conn.pragma_update(None, "journal_mode", "WAL").map_err(db)?;
        conn.pragma_update(None, "synchronous", "FULL").map_err(db)?;
        conn.execute_batch(SCHEMA).map_err(db)?;
        let index = Index { conn, path: path.to_path_buf() };
        match index.meta("schema_version")? {
            None => index.set_meta("schema_version", &INDEX_SCHEMA_VERSION.to_string())?,
            Some(v) if v == INDEX_SCHEMA_VERSION.to_string() => {}
            Some(v) => {
                return Err(StoreError::Incompatible(format!(
                    "{}: index schema {v} is not supported by this build (schema {INDEX_SCHEMA_VERSION}); use a matching `tactile`",
                    path.display()
                )));
            }
        }
        Ok(index)
    }

    /// Open read-only.
    pub fn open_read_only(path: &Path) -> Result<Index> {
        let db = |source| StoreError::Db { path: path.to_path_buf(), source };
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(db)?;
        conn.busy_timeout(std::time::Duration::from_secs(10)).map_err(db)?;
        Ok(Index { conn, path: path.to_path_buf() })
    }

    fn db(&self) -> impl FnOnce(rusqlite::Error) -> StoreError + '_ {
        |source| StoreError::Db { path: self.path.clone(), source }
    }

    /// A meta value.
    pub fn meta(&self, key: &str) -> Result<Option<String>> {
        self.conn
            .query_row("SELECT value FROM meta WHERE key = ?1", [key], |r| r.get(0))
            .optional()
            .map_err(self.db())
    }

    /// Set a meta value.
    pub fn set_meta(&self, key: &str, value: &str) -> Result<()> {
        self.conn
            .execute("INSERT INTO meta(key, value) VALUES (?1, ?2) ON CONFLICT(key) DO UPDATE SET value = excluded.value", [key, value])
            .map(|_| ())
            .map_err(self.db())
    }

    /// Latest plan revision and hash.
    pub fn latest_plan(&self) -> Result<Option<(i64, String)>> {
        self.conn
            .query_row("SELECT revision, hash FROM plans ORDER BY revision DESC LIMIT 1", [], |r| Ok((r.get(0)?, r.get(1)?)))
            .optional()
            .map_err(self.db())
    }

    /// Text of the latest plan.
    pub fn latest_plan_text(&self) -> Result<Option<String>> {
        self.conn
            .query_row("SELECT text FROM plans ORDER BY revision DESC LIMIT 1", [], |r| r.get(0))
            .optional()
            .map_err(self.db())
    }

    /// Record a plan revision.
    pub fn add_plan(&self, revision: i64, hash: &str, text: &str) -> Result<()> {
        self.conn
            .execute("INSERT INTO plans(revision, hash, created_at, text) VALUES (?1, ?2, ?3, ?4)", params![revision, hash, now(), text])
            .map(|_| ())
            .map_err(self.db())
    }

    /// Every run id.
    pub fn run_ids(&self) -> Result<Vec<String>> {
        let mut st = self.conn.prepare("SELECT run_id FROM runs").map_err(self.db())?;
        let rows = st.query_map([], |r| r.get(0)).map_err(self.db())?;
        rows.collect::<std::result::Result<_, _>>().map_err(self.db())
    }

    /// Insert a run if it is new; refresh its queue position either way.
    pub fn upsert_run(&self, spec: &RunSpec, revision: i64, queue_pos: i64) -> Result<()> {
        let regions = serde_json::to_string(&spec.config.regions).unwrap_or_default();
        self.conn
            .execute(
                "INSERT INTO runs(run_id, config_id, label, regions, object, seed, first_revision, queue_pos, epochs_total)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)
                 ON CONFLICT(run_id) DO UPDATE SET queue_pos = excluded.queue_pos, label = excluded.label",
                params![
                    spec.run_id,
                    spec.config.id,
                    spec.config.label,
                    regions,
                    spec.object.name,
                    spec.seed as i64,
                    revision,
                    queue_pos,
                    spec.budget.epochs as i64
                ],
            )
            .map(|_| ())
            .map_err(self.db())
    }

    /// Mark exactly `ids` as the runs of the latest plan.
    pub fn set_in_plan(&mut self, ids: &[String]) -> Result<()> {
        let path = self.path.clone();
        let db = move |source| StoreError::Db { path: path.clone(), source };
        let tx = self.conn.transaction().map_err(db.clone())?;
        tx.execute("UPDATE runs SET in_plan = 0", []).map_err(db.clone())?;
        {
            let mut st = tx.prepare("UPDATE runs SET in_plan = 1 WHERE run_id = ?1").map_err(db.clone())?;
            for id in ids {
                st.execute([id]).map_err(db.clone())?;
            }
        }
        tx.commit().map_err(db)
    }

    fn query_runs(&self, filter: &str) -> Result<Vec<RunRow>> {
        let sql = format!(
            "SELECT run_id, config_id, label, regions, object, seed, status, in_plan, queue_pos, attempts,
                    epochs_total, epochs_done, env_steps, consecutive_successes, steps_per_s, wall_s, score, error,
                    (SELECT COUNT(*) FROM attempts a WHERE a.run_id = runs.run_id AND a.outcome IN ('crashed', 'timeout', 'bad_input'))
             FROM runs {filter} ORDER BY in_plan DESC, queue_pos, run_id"
        );
        let mut st = self.conn.prepare(&sql).map_err(self.db())?;
        let rows = st
            .query_map([], |r| {
                let regions: String = r.get(3)?;
                Ok(RunRow {
                    run_id: r.get(0)?,
                    config_id: r.get(1)?,
                    label: r.get(2)?,
                    regions: serde_json::from_str(&regions).unwrap_or_default(),
                    object: r.get(4)?,
                    seed: r.get::<_, i64>(5)? as u64,
                    status: RunStatus::parse(&r.get::<_, String>(6)?),
                    in_plan: r.get::<_, i64>(7)? != 0,
                    queue_pos: r.get(8)?,
                    attempts: r.get(9)?,
                    epochs_total: r.get::<_, i64>(10)? as u64,
                    epochs_done: r.get::<_, i64>(11)? as u64,
                    env_steps: r.get::<_, i64>(12)? as u64,
                    consecutive_successes: r.get(13)?,
                    steps_per_s: r.get(14)?,
                    wall_s: r.get(15)?,
                    score: r.get(16)?,
                    error: r.get(17)?,
                    failed_attempts: r.get(18)?,
                })
            })
            .map_err(self.db())?;
        rows.collect::<std::result::Result<_, _>>().map_err(self.db())
    }

    /// Every run, those of the latest plan first, in queue order.
    pub fn runs(&self) -> Result<Vec<RunRow>> {
        self.query_runs("")
    }

    /// The runs of the latest plan, in queue order.
    pub fn runs_in_plan(&self) -> Result<Vec<RunRow>> {
        self.query_runs("WHERE in_plan = 1")
    }

    /// One run.
    pub fn run(&self, run_id: &str) -> Result<Option<RunRow>> {
        let escaped = run_id.replace('\'', "''");
        Ok(self.query_runs(&format!("WHERE run_id = '{escaped}'"))?.into_iter().next())
    }

    /// Set a run's status (and its error message).
    pub fn set_status(&self, run_id: &str, status: RunStatus, error: Option<&str>) -> Result<()> {
        self.conn
            .execute("UPDATE runs SET status = ?2, error = ?3 WHERE run_id = ?1", params![run_id, status.as_str(), error])
            .map(|_| ())
            .map_err(self.db())
    }

    /// Start an attempt: the run becomes running; returns the attempt number.
    pub fn start_attempt(&mut self, run_id: &str, pid: u32) -> Result<i64> {
        let path = self.path.clone();
        let db = move |source| StoreError::Db { path: path.clone(), source };
        let tx = self.conn.transaction().map_err(db.clone())?;
        let n: i64 = tx
            .query_row("SELECT COALESCE(MAX(attempt), 0) + 1 FROM attempts WHERE run_id = ?1", [run_id], |r| r.get(0))
            .map_err(db.clone())?;
        tx.execute(
            "INSERT INTO attempts(run_id, attempt, started_at, pid) VALUES (?1, ?2, ?3, ?4)",
            params![run_id, n, now(), i64::from(pid)],
        )
        .map_err(db.clone())?;
        tx.execute(
            "UPDATE runs SET status = 'running', attempts = ?2, started_at = COALESCE(started_at, ?3), error = NULL WHERE run_id = ?1",
            params![run_id, n, now()],
        )
        .map_err(db.clone())?;
        tx.commit().map_err(db)?;
        Ok(n)
    }

    /// Close an attempt.
    pub fn end_attempt(&self, run_id: &str, attempt: i64, outcome: AttemptOutcome, exit_code: Option<i32>, message: Option<&str>, stderr_tail: Option<&str>) -> Result<()> {
        self.conn
            .execute(
                "UPDATE attempts SET ended_at = ?3, exit_code = ?4, outcome = ?5, message = ?6, stderr_tail = ?7 WHERE run_id = ?1 AND attempt = ?2",
                params![run_id, attempt, now(), exit_code, outcome.as_str(), message, stderr_tail],
            )
            .map(|_| ())
            .map_err(self.db())
    }

    /// Close attempts left open by a dead orchestrator.
    pub fn close_open_attempts(&self, run_id: &str, outcome: AttemptOutcome) -> Result<()> {
        self.conn
            .execute(
                "UPDATE attempts SET ended_at = ?2, outcome = ?3, message = 'the orchestrator stopped while this attempt ran' WHERE run_id = ?1 AND ended_at IS NULL",
                params![run_id, now(), outcome.as_str()],
            )
            .map(|_| ())
            .map_err(self.db())
    }

    /// Pids of attempts still open (their orchestrator died while they ran).
    pub fn open_attempt_pids(&self) -> Result<Vec<u32>> {
        let mut st = self.conn.prepare("SELECT pid FROM attempts WHERE ended_at IS NULL AND pid IS NOT NULL").map_err(self.db())?;
        let rows = st.query_map([], |r| r.get::<_, i64>(0)).map_err(self.db())?;
        let pids: Vec<i64> = rows.collect::<std::result::Result<_, _>>().map_err(self.db())?;
        Ok(pids.into_iter().filter_map(|p| u32::try_from(p).ok()).collect())
    }

    /// Attempts of a run.
    pub fn attempts(&self, run_id: &str) -> Result<Vec<AttemptRow>> {
        let mut st = self
            .conn
            .prepare("SELECT run_id, attempt, pid, exit_code, outcome, message FROM attempts WHERE run_id = ?1 ORDER BY attempt")
            .map_err(self.db())?;
        let rows = st
            .query_map([run_id], |r| {
                Ok(AttemptRow { run_id: r.get(0)?, attempt: r.get(1)?, pid: r.get(2)?, exit_code: r.get(3)?, outcome: r.get(4)?, message: r.get(5)? })
            })
            .map_err(self.db())?;
        rows.collect::<std::result::Result<_, _>>().map_err(self.db())
    }

    /// Record an epoch report.
    pub fn progress(&self, run_id: &str, epoch: u64, env_steps: u64, cs: f64, steps_per_s: f64) -> Result<()> {
        self.conn
            .execute(
                "UPDATE runs SET epochs_done = ?2, env_steps = ?3, consecutive_successes = ?4, steps_per_s = ?5 WHERE run_id = ?1",
                params![run_id, epoch as i64, env_steps as i64, cs, steps_per_s],
            )
            .map(|_| ())
            .map_err(self.db())
    }

    /// The run is done with `result`.
    pub fn mark_done(&self, run_id: &str, result: &RunResult) -> Result<()> {
        self.conn
            .execute(
                "UPDATE runs SET status = 'done', finished_at = ?2, wall_s = ?3, score = ?4, final_cs = ?5, epochs_done = ?6, env_steps = ?7, error = NULL WHERE run_id = ?1",
                params![run_id, now(), result.wall_s, result.score, result.final_consecutive_successes, result.epochs as i64, result.env_steps as i64],
            )
            .map(|_| ())
            .map_err(self.db())
    }
}
