//! The SQLite index of a store: plans, runs and attempts. Every change is one transaction, and
//! the database runs in WAL mode with full sync, so a killed process never leaves it half-written.

use crate::{Result, StoreError};
use rusqlite::{Connection, OpenFlags, OptionalExtension, params};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};
use tactile_core::results::RunResult;
use tactile_core::spec::RunSpec;

/// Version of the index schema. 2 added the Slurm tables (`slurm_jobs`, `slurm_tasks`); a
/// version-1 index is upgraded in place when opened for writing.
pub const INDEX_SCHEMA_VERSION: i64 = 2;

/// Tables of the Slurm backend (schema 2): one row per `sbatch` submission, one per array task.
/// A submission is recorded before `sbatch` runs (`job_id` NULL) so that an orchestrator killed
/// between `sbatch` and the record can find its job again by name and comment.
const SLURM_SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS slurm_jobs(
  submission INTEGER PRIMARY KEY, kind TEXT NOT NULL, job_id TEXT, name TEXT NOT NULL,
  comment TEXT NOT NULL, script TEXT NOT NULL, submitted_at REAL NOT NULL, done INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS slurm_tasks(
  submission INTEGER NOT NULL, task_id INTEGER NOT NULL, run_id TEXT NOT NULL, attempt INTEGER NOT NULL,
  state TEXT, reason TEXT, exit_code INTEGER, ended INTEGER NOT NULL DEFAULT 0, updated_at REAL,
  PRIMARY KEY(submission, task_id));
";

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

    /// The status stored as `s`; any other text is an error that names it.
    pub fn parse(s: &str) -> std::result::Result<RunStatus, UnknownStatus> {
        [RunStatus::Pending, RunStatus::Running, RunStatus::Done, RunStatus::Failed]
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| UnknownStatus(s.to_string()))
    }
}

/// A run status in the index that is none of the known ones (a newer or damaged index).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown run status `{0}` (expected pending, running, done or failed)")]
pub struct UnknownStatus(pub String);

impl rusqlite::types::FromSql for RunStatus {
    fn column_result(value: rusqlite::types::ValueRef<'_>) -> rusqlite::types::FromSqlResult<Self> {
        RunStatus::parse(value.as_str()?).map_err(|e| rusqlite::types::FromSqlError::Other(Box::new(e)))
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

/// `path` percent-encoded for an SQLite `file:` URI.
fn uri_path(path: &Path) -> String {
    let mut out = String::new();
    for b in path.to_string_lossy().bytes() {
        if b.is_ascii_alphanumeric() || b"/-_.~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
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
            None => {
                index.conn.execute_batch(SLURM_SCHEMA).map_err(index.db())?;
                index.set_meta("schema_version", &INDEX_SCHEMA_VERSION.to_string())?
            }
            Some(v) if v == INDEX_SCHEMA_VERSION.to_string() => {}
            // Schema 1 lacks only the Slurm tables.
            Some(v) if v == "1" => {
                index.conn.execute_batch(SLURM_SCHEMA).map_err(index.db())?;
                index.set_meta("schema_version", &INDEX_SCHEMA_VERSION.to_string())?
            }
            Some(v) => {
                return Err(StoreError::Incompatible(format!(
                    "{}: index schema {v} is not supported by this build (schema {INDEX_SCHEMA_VERSION}); use a matching `tactile`",
                    path.display()
                )));
            }
        }
        Ok(index)
    }

    /// Open read-only. Reading needs no write access: where SQLite cannot create its shared-memory
    /// file beside the index (a read-only mount, a folder of someone else's), the index is opened
    /// as immutable, which is exact when no write-ahead log is pending (`tactile` leaves none when
    /// it closes the index); a pending one is an error that says what to do.
    pub fn open_read_only(path: &Path) -> Result<Index> {
        let db = |source| StoreError::Db { path: path.to_path_buf(), source };
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(db)?;
        conn.busy_timeout(std::time::Duration::from_secs(10)).map_err(db)?;
        match conn.query_row("PRAGMA schema_version", [], |r| r.get::<_, i64>(0)) {
            Err(rusqlite::Error::SqliteFailure(e, _))
                if e.code == rusqlite::ErrorCode::CannotOpen
                    && !crate::fsutil::writable(path.parent().unwrap_or(Path::new("."))) =>
            {
                drop(conn);
                let wal = PathBuf::from(format!("{}-wal", path.display()));
                if std::fs::metadata(&wal).is_ok_and(|m| m.len() > 0) {
                    return Err(StoreError::Incompatible(format!(
                        "{}: the index has a write-ahead log ({}) that cannot be applied where the store cannot be \
                            written; open the store once where it can be (`tactile status` there), or copy it to a writable place",
                        path.display(),
                        wal.display()
                    )));
                }
                let uri = format!("file:{}?immutable=1", uri_path(path));
                let conn =
                    Connection::open_with_flags(&uri, OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_URI)
                        .map_err(db)?;
                Ok(Index { conn, path: path.to_path_buf() })
            }
            _ => Ok(Index { conn, path: path.to_path_buf() }),
        }
    }

    fn db(&self) -> impl FnOnce(rusqlite::Error) -> StoreError + '_ {
        |source| StoreError::Db { path: self.path.clone(), source }
    }

    /// Run one statement.
    fn exec(&self, sql: &str, params: impl rusqlite::Params) -> Result<()> {
        self.conn.execute(sql, params).map(|_| ()).map_err(self.db())
    }

    /// Run a query and map every row it returns.
    fn rows<T>(
        &self,
        sql: &str,
        params: impl rusqlite::Params,
        map: impl FnMut(&rusqlite::Row<'_>) -> rusqlite::Result<T>,
    ) -> Result<Vec<T>> {
        let mut st = self.conn.prepare(sql).map_err(self.db())?;
        let rows = st.query_map(params, map).map_err(self.db())?;
        rows.collect::<std::result::Result<_, _>>().map_err(self.db())
    }

    /// SQLite's own check of the file (`PRAGMA quick_check`): `None` when it is sound, else what
    /// SQLite found.
    pub fn damage(&self) -> Result<Option<String>> {
        let found: Vec<String> = self.rows("PRAGMA quick_check", [], |r| r.get(0))?;
        Ok(if found.len() == 1 && found[0] == "ok" {
            None
        } else {
            Some(found.into_iter().take(3).collect::<Vec<_>>().join("; "))
        })
    }

    /// Run `f` in one transaction (many changes, one sync to disk); nothing of it stays on error.
    pub fn in_transaction<T>(&mut self, f: impl FnOnce(&Index) -> Result<T>) -> Result<T> {
        self.conn.execute_batch("BEGIN IMMEDIATE").map_err(self.db())?;
        match f(self) {
            Ok(v) => {
                self.conn.execute_batch("COMMIT").map_err(self.db())?;
                Ok(v)
            }
            Err(e) => {
                let _ = self.conn.execute_batch("ROLLBACK");
                Err(e)
            }
        }
    }

    /// Plan revisions recorded.
    pub fn plan_revisions(&self) -> Result<Vec<i64>> {
        self.rows("SELECT revision FROM plans ORDER BY revision", [], |r| r.get(0))
    }

    /// A meta value.
    pub fn meta(&self, key: &str) -> Result<Option<String>> {
        self.conn.query_row("SELECT value FROM meta WHERE key = ?1", [key], |r| r.get(0)).optional().map_err(self.db())
    }

    /// Set a meta value.
    pub fn set_meta(&self, key: &str, value: &str) -> Result<()> {
        self.exec(
            "INSERT INTO meta(key, value) VALUES (?1, ?2) ON CONFLICT(key) DO UPDATE SET value = excluded.value",
            [key, value],
        )
    }

    /// Latest plan revision and hash.
    pub fn latest_plan(&self) -> Result<Option<(i64, String)>> {
        self.conn
            .query_row("SELECT revision, hash FROM plans ORDER BY revision DESC LIMIT 1", [], |r| {
                Ok((r.get(0)?, r.get(1)?))
            })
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
        self.exec(
            "INSERT INTO plans(revision, hash, created_at, text) VALUES (?1, ?2, ?3, ?4)",
            params![revision, hash, now(), text],
        )
    }

    /// Every run id.
    pub fn run_ids(&self) -> Result<Vec<String>> {
        self.rows("SELECT run_id FROM runs", [], |r| r.get(0))
    }

    /// Insert a run if it is new; refresh its queue position either way.
    pub fn upsert_run(&self, spec: &RunSpec, revision: i64, queue_pos: i64) -> Result<()> {
        let regions = serde_json::to_string(&spec.config.regions).unwrap_or_default();
        self.exec(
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

    fn query_runs(&self, filter: &str, params: &[&dyn rusqlite::ToSql]) -> Result<Vec<RunRow>> {
        let sql = format!(
            "SELECT run_id, config_id, label, regions, object, seed, status, in_plan, queue_pos, attempts,
                    epochs_total, epochs_done, env_steps, consecutive_successes, steps_per_s, wall_s, score, error,
                    (SELECT COUNT(*) FROM attempts a WHERE a.run_id = runs.run_id AND a.outcome IN ('crashed', 'timeout', 'bad_input'))
             FROM runs {filter} ORDER BY in_plan DESC, queue_pos, run_id"
        );
        self.rows(&sql, params, |r| {
            let regions: String = r.get(3)?;
            Ok(RunRow {
                run_id: r.get(0)?,
                config_id: r.get(1)?,
                label: r.get(2)?,
                regions: serde_json::from_str(&regions).unwrap_or_default(),
                object: r.get(4)?,
                seed: r.get::<_, i64>(5)? as u64,
                status: r.get(6)?,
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
    }

    /// Every run, those of the latest plan first, in queue order.
    pub fn runs(&self) -> Result<Vec<RunRow>> {
        self.query_runs("", &[])
    }

    /// The runs of the latest plan, in queue order.
    pub fn runs_in_plan(&self) -> Result<Vec<RunRow>> {
        self.query_runs("WHERE in_plan = 1", &[])
    }

    /// One run.
    pub fn run(&self, run_id: &str) -> Result<Option<RunRow>> {
        Ok(self.query_runs("WHERE run_id = ?1", &[&run_id])?.into_iter().next())
    }

    /// Set a run's place in the queue.
    pub fn set_queue_pos(&self, run_id: &str, pos: i64) -> Result<()> {
        self.exec("UPDATE runs SET queue_pos = ?2 WHERE run_id = ?1", params![run_id, pos])
    }

    /// Set a run's status (and its error message).
    pub fn set_status(&self, run_id: &str, status: RunStatus, error: Option<&str>) -> Result<()> {
        self.exec("UPDATE runs SET status = ?2, error = ?3 WHERE run_id = ?1", params![run_id, status.as_str(), error])
    }

    /// Number of a run's next attempt: one more than any attempt recorded for it, by either backend.
    pub fn next_attempt(&self, run_id: &str) -> Result<i64> {
        self.conn
            .query_row(
                "SELECT MAX(COALESCE((SELECT MAX(attempt) FROM attempts WHERE run_id = ?1), 0),
                            COALESCE((SELECT attempts FROM runs WHERE run_id = ?1), 0)) + 1",
                [run_id],
                |r| r.get(0),
            )
            .map_err(self.db())
    }

    /// Start attempt `attempt` (from [`Index::next_attempt`]) of worker `pid`: the run becomes running.
    pub fn start_attempt(&mut self, run_id: &str, attempt: i64, pid: u32) -> Result<()> {
        let path = self.path.clone();
        let db = move |source| StoreError::Db { path: path.clone(), source };
        let tx = self.conn.transaction().map_err(db.clone())?;
        tx.execute(
            "INSERT INTO attempts(run_id, attempt, started_at, pid) VALUES (?1, ?2, ?3, ?4)",
            params![run_id, attempt, now(), i64::from(pid)],
        )
        .map_err(db.clone())?;
        tx.execute(
            "UPDATE runs SET status = 'running', attempts = ?2, started_at = COALESCE(started_at, ?3), error = NULL WHERE run_id = ?1",
            params![run_id, attempt, now()],
        )
        .map_err(db.clone())?;
        tx.commit().map_err(db)
    }

    /// Close an attempt.
    pub fn end_attempt(
        &self,
        run_id: &str,
        attempt: i64,
        outcome: AttemptOutcome,
        exit_code: Option<i32>,
        message: Option<&str>,
        stderr_tail: Option<&str>,
    ) -> Result<()> {
        self.exec(
            "UPDATE attempts SET ended_at = ?3, exit_code = ?4, outcome = ?5, message = ?6, stderr_tail = ?7 WHERE run_id = ?1 AND attempt = ?2",
            params![run_id, attempt, now(), exit_code, outcome.as_str(), message, stderr_tail],
        )
    }

    /// Record attempt `attempt` of a run as its logs tell it (when the index did not know it): an
    /// open attempt (its worker `pid` still runs) when `outcome` is `None`, else a closed one.
    pub fn record_logged_attempt(
        &self,
        run_id: &str,
        attempt: i64,
        at: f64,
        pid: Option<u32>,
        outcome: Option<AttemptOutcome>,
        message: &str,
    ) -> Result<()> {
        let ended = outcome.map(|_| at);
        self.conn
            .execute(
                "INSERT OR IGNORE INTO attempts(run_id, attempt, started_at, ended_at, pid, outcome, message) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![run_id, attempt, at, ended, pid.map(i64::from), outcome.map(AttemptOutcome::as_str), message],
            )
            .map_err(self.db())?;
        self.exec("UPDATE runs SET attempts = MAX(attempts, ?2) WHERE run_id = ?1", params![run_id, attempt])
    }

    /// Close attempts left open by a dead orchestrator.
    pub fn close_open_attempts(&self, run_id: &str, outcome: AttemptOutcome) -> Result<()> {
        self.exec(
            "UPDATE attempts SET ended_at = ?2, outcome = ?3, message = 'the orchestrator stopped while this attempt \
                ran' WHERE run_id = ?1 AND ended_at IS NULL",
            params![run_id, now(), outcome.as_str()],
        )
    }

    /// Pids of attempts still open (their orchestrator died while they ran).
    pub fn open_attempt_pids(&self) -> Result<Vec<u32>> {
        let pids: Vec<i64> =
            self.rows("SELECT pid FROM attempts WHERE ended_at IS NULL AND pid IS NOT NULL", [], |r| r.get(0))?;
        Ok(pids.into_iter().filter_map(|p| u32::try_from(p).ok()).collect())
    }

    /// Attempts of a run.
    pub fn attempts(&self, run_id: &str) -> Result<Vec<AttemptRow>> {
        self.rows(
            "SELECT run_id, attempt, pid, exit_code, outcome, message FROM attempts WHERE run_id = ?1 ORDER BY attempt",
            [run_id],
            |r| {
                Ok(AttemptRow {
                    run_id: r.get(0)?,
                    attempt: r.get(1)?,
                    pid: r.get(2)?,
                    exit_code: r.get(3)?,
                    outcome: r.get(4)?,
                    message: r.get(5)?,
                })
            },
        )
    }

    /// Record an epoch report.
    pub fn progress(&self, run_id: &str, epoch: u64, env_steps: u64, cs: f64, steps_per_s: f64) -> Result<()> {
        self.exec(
            "UPDATE runs SET epochs_done = ?2, env_steps = ?3, consecutive_successes = ?4, steps_per_s = ?5 WHERE run_id = ?1",
            params![run_id, epoch as i64, env_steps as i64, cs, steps_per_s],
        )
    }

    /// The run is done with `result`.
    pub fn mark_done(&self, run_id: &str, result: &RunResult) -> Result<()> {
        self.exec(
            "UPDATE runs SET status = 'done', finished_at = ?2, wall_s = ?3, score = ?4, final_cs = ?5, epochs_done = \
                ?6, env_steps = ?7, error = NULL WHERE run_id = ?1",
            params![
                run_id,
                now(),
                result.wall_s,
                result.score,
                result.final_consecutive_successes,
                result.epochs as i64,
                result.env_steps as i64
            ],
        )
    }
}

// ---------------------------------------------------------------------------------------------
// The Slurm backend's records (schema 2).

/// A task of a submission being recorded: (task id, run id, attempt).
pub type PlannedTask = (i64, String, i64);

/// One `sbatch` submission.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlurmJobRow {
    /// Submission number in this store, from 1.
    pub submission: i64,
    /// `array` (the runs) or `report` (the dependent report job).
    pub kind: String,
    /// Slurm's job id (the array job id), once `sbatch` answered.
    pub job_id: Option<String>,
    /// `--job-name`.
    pub name: String,
    /// `--comment`, unique to this submission.
    pub comment: String,
    /// The batch script.
    pub script: String,
    /// Every task has ended (or, for a report job, it left the queue).
    pub done: bool,
}

/// One array task: one attempt of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlurmTaskRow {
    /// Submission number.
    pub submission: i64,
    /// Array task id.
    pub task_id: i64,
    /// The array job id, once known.
    pub job_id: Option<String>,
    /// Run id.
    pub run_id: String,
    /// Attempt number of the run.
    pub attempt: i64,
    /// Latest Slurm state seen (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, ...).
    pub state: Option<String>,
    /// Latest reason (pending reason, or why it ended).
    pub reason: Option<String>,
    /// Exit code, once ended.
    pub exit_code: Option<i64>,
    /// The task has ended and its attempt is closed.
    pub ended: bool,
}

impl SlurmTaskRow {
    /// `JOBID_TASK`, as Slurm names the task.
    pub fn slurm_id(&self) -> Option<String> {
        self.job_id.as_ref().map(|j| format!("{j}_{}", self.task_id))
    }
}

impl Index {
    fn has_slurm_tables(&self) -> Result<bool> {
        let n: i64 = self
            .conn
            .query_row("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = 'slurm_tasks'", [], |r| {
                r.get(0)
            })
            .map_err(self.db())?;
        Ok(n > 0)
    }

    /// Record a submission before `sbatch` runs: its job row (without a job id) and one task per
    /// run, each with the run's next attempt number. Returns the submission number and
    /// `(task_id, run_id, attempt)` in task order.
    pub fn slurm_begin_submission(
        &mut self,
        kind: &str,
        name: &str,
        comment_prefix: &str,
        script: &str,
        run_ids: &[String],
    ) -> Result<(i64, Vec<PlannedTask>)> {
        let path = self.path.clone();
        let db = move |source| StoreError::Db { path: path.clone(), source };
        let tx = self.conn.transaction().map_err(db.clone())?;
        let submission: i64 = tx
            .query_row("SELECT COALESCE(MAX(submission), 0) + 1 FROM slurm_jobs", [], |r| r.get(0))
            .map_err(db.clone())?;
        tx.execute(
            "INSERT INTO slurm_jobs(submission, kind, name, comment, script, submitted_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![submission, kind, name, format!("{comment_prefix}{submission}"), script, now()],
        )
        .map_err(db.clone())?;
        let mut tasks = Vec::new();
        for (task, run_id) in run_ids.iter().enumerate() {
            let attempt: i64 = tx
                .query_row(
                    "SELECT MAX((SELECT COALESCE(MAX(attempt), 0) FROM attempts WHERE run_id = ?1),
                                (SELECT COALESCE(MAX(attempt), 0) FROM slurm_tasks WHERE run_id = ?1)) + 1",
                    [run_id],
                    |r| r.get(0),
                )
                .map_err(db.clone())?;
            tx.execute(
                "INSERT INTO slurm_tasks(submission, task_id, run_id, attempt, state, updated_at) VALUES (?1, ?2, ?3, ?4, 'SUBMITTING', ?5)",
                params![submission, task as i64, run_id, attempt, now()],
            )
            .map_err(db.clone())?;
            tasks.push((task as i64, run_id.clone(), attempt));
        }
        tx.commit().map_err(db)?;
        Ok((submission, tasks))
    }

    /// `sbatch` accepted submission `submission` as `job_id`: its tasks become attempts and
    /// their runs become running, in one transaction.
    pub fn slurm_confirm_submission(&mut self, submission: i64, job_id: &str) -> Result<()> {
        let path = self.path.clone();
        let db = move |source| StoreError::Db { path: path.clone(), source };
        let tx = self.conn.transaction().map_err(db.clone())?;
        tx.execute("UPDATE slurm_jobs SET job_id = ?2 WHERE submission = ?1", params![submission, job_id])
            .map_err(db.clone())?;
        let tasks: Vec<(String, i64)> = {
            let mut st =
                tx.prepare("SELECT run_id, attempt FROM slurm_tasks WHERE submission = ?1").map_err(db.clone())?;
            let rows = st.query_map([submission], |r| Ok((r.get(0)?, r.get(1)?))).map_err(db.clone())?;
            rows.collect::<std::result::Result<_, _>>().map_err(db.clone())?
        };
        tx.execute(
            "UPDATE slurm_tasks SET state = 'PENDING', updated_at = ?2 WHERE submission = ?1",
            params![submission, now()],
        )
        .map_err(db.clone())?;
        for (run_id, attempt) in tasks {
            tx.execute(
                "INSERT OR IGNORE INTO attempts(run_id, attempt, started_at) VALUES (?1, ?2, ?3)",
                params![run_id, attempt, now()],
            )
            .map_err(db.clone())?;
            tx.execute(
                "UPDATE runs SET status = 'running', attempts = ?2, started_at = COALESCE(started_at, ?3), error = NULL WHERE run_id = ?1",
                params![run_id, attempt, now()],
            )
            .map_err(db.clone())?;
        }
        tx.commit().map_err(db)
    }

    /// Forget a submission that `sbatch` refused (or that never reached Slurm).
    pub fn slurm_abandon_submission(&mut self, submission: i64) -> Result<()> {
        let path = self.path.clone();
        let db = move |source| StoreError::Db { path: path.clone(), source };
        let tx = self.conn.transaction().map_err(db.clone())?;
        tx.execute("DELETE FROM slurm_tasks WHERE submission = ?1", [submission]).map_err(db.clone())?;
        tx.execute("DELETE FROM slurm_jobs WHERE submission = ?1", [submission]).map_err(db.clone())?;
        tx.commit().map_err(db)
    }

    /// Submissions, oldest first (all of them, or those not done yet).
    pub fn slurm_jobs(&self, only_open: bool) -> Result<Vec<SlurmJobRow>> {
        if !self.has_slurm_tables()? {
            return Ok(Vec::new());
        }
        let filter = if only_open { "WHERE done = 0" } else { "" };
        self.rows(&format!("SELECT submission, kind, job_id, name, comment, script, done FROM slurm_jobs {filter} ORDER BY submission"), [], |r| {
            Ok(SlurmJobRow {
                submission: r.get(0)?,
                kind: r.get(1)?,
                job_id: r.get(2)?,
                name: r.get(3)?,
                comment: r.get(4)?,
                script: r.get(5)?,
                done: r.get::<_, i64>(6)? != 0,
            })
        })
    }

    /// Record a submission found in the store's Slurm folder but not in the index, as done: its
    /// number is taken (a new submission never reuses its folder) and nothing watches it.
    pub fn slurm_record_past_submission(
        &self,
        submission: i64,
        kind: &str,
        name: &str,
        comment: &str,
        script: &str,
    ) -> Result<()> {
        self.exec(
            "INSERT OR IGNORE INTO slurm_jobs(submission, kind, name, comment, script, submitted_at, done) VALUES (?1, ?2, ?3, ?4, ?5, ?6, 1)",
            params![submission, kind, name, comment, script, now()],
        )
    }

    /// Mark a submission done.
    pub fn slurm_job_done(&self, submission: i64) -> Result<()> {
        self.exec("UPDATE slurm_jobs SET done = 1 WHERE submission = ?1", [submission])
    }

    fn query_slurm_tasks(&self, filter: &str) -> Result<Vec<SlurmTaskRow>> {
        if !self.has_slurm_tables()? {
            return Ok(Vec::new());
        }
        let sql = format!(
            "SELECT t.submission, t.task_id, j.job_id, t.run_id, t.attempt, t.state, t.reason, t.exit_code, t.ended
             FROM slurm_tasks t JOIN slurm_jobs j ON j.submission = t.submission {filter} ORDER BY t.submission, t.task_id"
        );
        self.rows(&sql, [], |r| {
            Ok(SlurmTaskRow {
                submission: r.get(0)?,
                task_id: r.get(1)?,
                job_id: r.get(2)?,
                run_id: r.get(3)?,
                attempt: r.get(4)?,
                state: r.get(5)?,
                reason: r.get(6)?,
                exit_code: r.get(7)?,
                ended: r.get::<_, i64>(8)? != 0,
            })
        })
    }

    /// Tasks of confirmed submissions that have not ended.
    pub fn slurm_open_tasks(&self) -> Result<Vec<SlurmTaskRow>> {
        self.query_slurm_tasks("WHERE t.ended = 0 AND j.job_id IS NOT NULL")
    }

    /// Tasks of a submission.
    pub fn slurm_tasks_of(&self, submission: i64) -> Result<Vec<SlurmTaskRow>> {
        self.query_slurm_tasks(&format!("WHERE t.submission = {submission}"))
    }

    /// The latest task of every run that has one (for `tactile status`).
    pub fn slurm_latest_tasks(&self) -> Result<Vec<SlurmTaskRow>> {
        self.query_slurm_tasks("WHERE t.attempt = (SELECT MAX(u.attempt) FROM slurm_tasks u WHERE u.run_id = t.run_id)")
    }

    /// Record the state Slurm reports for a task still in the queue.
    pub fn slurm_task_state(&self, submission: i64, task_id: i64, state: &str, reason: Option<&str>) -> Result<()> {
        self.exec(
            "UPDATE slurm_tasks SET state = ?3, reason = ?4, updated_at = ?5 WHERE submission = ?1 AND task_id = ?2",
            params![submission, task_id, state, reason, now()],
        )
    }

    /// A task has ended with `state` (and its exit code when known).
    pub fn slurm_task_ended(
        &self,
        submission: i64,
        task_id: i64,
        state: &str,
        reason: Option<&str>,
        exit_code: Option<i32>,
    ) -> Result<()> {
        self.exec(
            "UPDATE slurm_tasks SET state = ?3, reason = ?4, exit_code = ?5, ended = 1, updated_at = ?6 WHERE submission = ?1 AND task_id = ?2",
            params![submission, task_id, state, reason, exit_code, now()],
        )
    }
}

#[cfg(test)]
mod slurm_tests {
    use super::*;

    #[test]
    fn a_schema_1_index_is_upgraded_with_the_slurm_tables() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("index.sqlite");
        {
            // A store written before the Slurm tables existed.
            let conn = Connection::open(&path).expect("open");
            conn.execute_batch(SCHEMA).expect("schema");
            conn.execute("INSERT INTO meta(key, value) VALUES ('schema_version', '1')", []).expect("meta");
        }
        let ro = Index::open_read_only(&path).expect("read-only");
        assert!(ro.slurm_jobs(false).expect("no tables yet is no jobs").is_empty());
        assert!(ro.slurm_latest_tasks().expect("no tables yet is no tasks").is_empty());
        drop(ro);
        let mut index = Index::open(&path).expect("upgrade");
        assert_eq!(index.meta("schema_version").expect("meta").as_deref(), Some("2"));
        let (sub, tasks) = index
            .slurm_begin_submission("array", "tactile-x", "tactile:t:", "job.sbatch", &["r1".to_string()])
            .expect("begin");
        assert_eq!((sub, tasks), (1, vec![(0, "r1".to_string(), 1)]));
        assert!(index.slurm_open_tasks().expect("open").is_empty(), "not confirmed yet");
        assert_eq!(index.slurm_jobs(true).expect("jobs")[0].comment, "tactile:t:1");
        index.slurm_confirm_submission(sub, "42").expect("confirm");
        let open = index.slurm_open_tasks().expect("open");
        assert_eq!(open[0].slurm_id().as_deref(), Some("42_0"));
        index.slurm_task_ended(sub, 0, "FAILED", None, Some(1)).expect("end");
        let (sub2, tasks) = index
            .slurm_begin_submission("array", "tactile-x", "tactile:t:", "job.sbatch", &["r1".to_string()])
            .expect("begin");
        assert_eq!((sub2, tasks[0].2), (2, 2), "the next attempt of r1");
        index.slurm_abandon_submission(sub2).expect("abandon");
        assert_eq!(index.slurm_jobs(false).expect("jobs").len(), 1);
    }
}

#[cfg(test)]
mod status_tests {
    use super::*;

    #[test]
    fn statuses_round_trip_and_unknown_text_is_an_error_naming_it() {
        for s in [RunStatus::Pending, RunStatus::Running, RunStatus::Done, RunStatus::Failed] {
            assert_eq!(RunStatus::parse(s.as_str()), Ok(s));
        }
        assert_eq!(RunStatus::parse("runing"), Err(UnknownStatus("runing".into())));

        let dir = tempfile::tempdir().expect("tmp");
        let index = Index::open(&dir.path().join("index.sqlite")).expect("open");
        index
            .conn
            .execute(
                "INSERT INTO runs(run_id, config_id, label, regions, object, seed, first_revision, queue_pos, \
                epochs_total, status) VALUES ('r1', 'c', 'B1', '[]', 'tennis', 0, 1, 0, 3, 'runing')",
                [],
            )
            .expect("insert");
        let err = index.runs().expect_err("an unknown status is not read as pending").to_string();
        assert!(err.contains("unknown run status `runing`"), "{err}");
    }
}
