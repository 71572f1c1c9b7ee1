//! The sweep store: `results/<sweep>/` with an SQLite index (runs, attempts, plans) and one
//! folder per run. [`paths`] owns every file name; [`fsutil`] the atomic writes; [`index`] the
//! database; [`files`] reads and checks what the run folders hold; [`Store`] ties them together
//! under an exclusive lock. The run folders are the truth: opening a store rebuilds a missing or
//! unreadable index from them and brings a disagreeing one in line (`recover`), and [`verify`]
//! checks a whole store without changing it.
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod files;
pub mod fsutil;
pub mod index;
pub mod paths;
mod recover;
pub mod verify;
pub mod zipcheck;

pub use index::{AttemptOutcome, RunRow, RunStatus};
pub use paths::{RunPaths, StorePaths};

use std::fs::File;
use std::path::{Path, PathBuf};
use tactile_core::plan::Plan;
use tactile_core::results::RunResult;
use tactile_core::spec::RunSpec;

/// Store errors.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file operation failed.
    #[error("{path}: {source}{}", io_hint(.source))]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The SQLite index failed.
    #[error("{path}: {source}{}", db_hint(.source))]
    Db {
        /// The database file.
        path: PathBuf,
        /// The cause.
        source: rusqlite::Error,
    },
    /// The disk holding the store is full (SQLite says only "disk I/O error" when it cannot
    /// create or grow the index's shared-memory file).
    #[error("{path}: {cause}: the disk is full{}", FULL_HINT)]
    DiskFull {
        /// The file.
        path: PathBuf,
        /// What failed.
        cause: String,
    },
    /// Another orchestrator holds the store (the store, and who holds it where the holder recorded
    /// itself).
    #[error("{} is in use by another `tactile` process ({}); wait for it to finish, or stop it first", .0.display(), .1)]
    Locked(PathBuf, String),
    /// The store belongs to another sweep or a newer schema.
    #[error("{0}")]
    Incompatible(String),
}

/// Result alias.
pub type Result<T, E = StoreError> = std::result::Result<T, E>;

/// What to do when the disk is full.
const FULL_HINT: &str = "; free some space and run the same command again (finished runs are kept)";

/// What to do about a damaged index, said wherever SQLite reports one (also mid-sweep).
const DAMAGED_INDEX_HINT: &str = ": the index is damaged; nothing in the run folders is lost: stop tactile, then run \
    `tactile run PLAN` again, which sets the index aside and rebuilds it from the run folders (`tactile status --verify STORE` lists what they hold)";

fn db_hint(e: &rusqlite::Error) -> &'static str {
    match e.sqlite_error_code() {
        Some(rusqlite::ErrorCode::DiskFull) => FULL_HINT,
        Some(rusqlite::ErrorCode::NotADatabase | rusqlite::ErrorCode::DatabaseCorrupt) => DAMAGED_INDEX_HINT,
        _ => "",
    }
}

fn io_hint(e: &std::io::Error) -> &'static str {
    if e.kind() == std::io::ErrorKind::StorageFull { FULL_HINT } else { "" }
}

impl StoreError {
    /// Is this SQLite saying that the index file is not a database or is corrupt (as opposed to
    /// a full disk, a lock or a newer schema)?
    pub fn is_unreadable(&self) -> bool {
        matches!(self, StoreError::Db { source, .. }
            if matches!(source.sqlite_error_code(), Some(rusqlite::ErrorCode::NotADatabase | rusqlite::ErrorCode::DatabaseCorrupt)))
    }

    /// An I/O error of SQLite on a disk that turns out to be full is [`StoreError::DiskFull`].
    pub fn or_disk_full(self) -> StoreError {
        match self {
            StoreError::Db { path, source }
                if source.sqlite_error_code() == Some(rusqlite::ErrorCode::SystemIoFailure)
                    && fsutil::no_space_left(path.parent().unwrap_or(Path::new("."))) =>
            {
                StoreError::DiskFull { path, cause: source.to_string() }
            }
            other => other,
        }
    }

    /// The cause alone, without the path.
    pub fn cause(&self) -> String {
        match self {
            StoreError::Io { source, .. } => source.to_string(),
            StoreError::Db { source, .. } => source.to_string(),
            StoreError::DiskFull { cause, .. } => format!("{cause}: the disk is full"),
            other => other.to_string(),
        }
    }
}

/// What changed between the plan of the store and the plan being run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanChange {
    /// Revision number of this plan in the store (1 for the first).
    pub revision: i64,
    /// The plan text differs from the previous revision.
    pub changed: bool,
    /// Runs added by this revision.
    pub added: Vec<String>,
    /// Runs of earlier revisions that this plan no longer contains (kept, not deleted).
    pub dropped: Vec<String>,
}

/// An open store, held exclusively until dropped.
pub struct Store {
    paths: StorePaths,
    index: index::Index,
    notes: Vec<String>,
    _lock: File,
    _dir_lock: File,
}

/// Do two specs train the same run? Equal but for `budget.checkpoint_every` (when it saves, not
/// what it learns), the label, the regime's name, the sweep's name and the id.
fn computes_the_same(a: &RunSpec, b: &RunSpec) -> bool {
    let norm = |s: &RunSpec| {
        let mut s = s.clone();
        s.run_id.clear();
        s.sweep.clear();
        s.regime = None;
        s.sensing = None;
        s.config.label.clear();
        s.budget.checkpoint_every = 0;
        s
    };
    norm(a) == norm(b)
}

/// Who holds a store, as [`Store::open`] records it in the `.lock` file.
fn holder(paths: &StorePaths) -> String {
    let from_file = std::fs::read_to_string(paths.lock()).ok().map(|t| t.trim().to_string()).filter(|t| !t.is_empty());
    let from_index = || index::Index::open_read_only(&paths.db()).ok()?.meta("holder").ok().flatten();
    match from_file.or_else(from_index) {
        Some(who) => format!("held by {who}"),
        None => "it holds the lock".into(),
    }
}

impl Store {
    /// Open (or create) the store at `dir` and take its lock; fails with [`StoreError::Locked`]
    /// if another live process holds it (the lock dies with its holder). Then the index is
    /// brought in line with the run folders: a missing or unreadable index is set aside and
    /// rebuilt from them, what the folders hold and the index lacks is added, and damaged results
    /// and checkpoints are set aside (their runs resume from a checkpoint). What was decided is
    /// in [`Store::take_notes`].
    pub fn open(dir: &Path) -> Result<Store> {
        let paths = StorePaths::new(dir);
        fsutil::create_dir_all(paths.root())?;
        fsutil::create_dir_all(&paths.runs_dir())?;
        // The exclusion rests on the store folder itself, which cannot vanish while the store is
        // in use: a deleted `.lock` (a common reflex with a lock that "looks stale") lets no second
        // orchestrator in. `.lock` is locked too (what earlier versions lock) and names the holder.
        let dir_lock =
            File::open(paths.root()).map_err(|e| StoreError::Io { path: paths.root().to_path_buf(), source: e })?;
        match dir_lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(StoreError::Locked(paths.root().to_path_buf(), holder(&paths)));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(StoreError::Io { path: paths.root().to_path_buf(), source: e });
            }
        }
        let mut lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(paths.lock())
            .map_err(|e| StoreError::Io { path: paths.lock(), source: e })?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(StoreError::Locked(paths.root().to_path_buf(), holder(&paths)));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(StoreError::Io { path: paths.lock(), source: e }),
        }
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map_or_else(|_| "this host".to_string(), |h| h.trim().to_string());
        let since = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        let who = format!("pid {} on {host} since unix time {since}", std::process::id());
        {
            use std::io::Write as _;
            let _ = lock.set_len(0).and_then(|_| writeln!(lock, "{who}"));
        }
        let mut notes = Vec::new();
        let (mut index, rebuilt) = recover::open_index(&paths, &mut notes)?;
        // Who holds the store, for a refused second orchestrator even when `.lock` was deleted.
        let _ = index.set_meta("holder", &who);
        recover::sync(&mut index, &paths, &mut notes)?;
        recover::check_files(&mut index, &paths, &mut notes)?;
        if rebuilt {
            notes.push(recover::summary(&index)?);
        }
        Ok(Store { paths, index, notes, _lock: lock, _dir_lock: dir_lock })
    }

    /// Open an existing store read-only, without the lock (for `status` while a sweep runs).
    /// A store whose index is missing or unreadable is refused with what to do.
    pub fn open_read_only(dir: &Path) -> Result<index::Index> {
        let paths = StorePaths::new(dir);
        let rebuild = "`tactile run` on the sweep's plan rebuilds it from the run folders (`tactile status --verify` lists what they hold)";
        if !paths.db().exists() {
            if !paths.run_folders().is_empty() {
                return Err(StoreError::Incompatible(format!("{} is missing; {rebuild}", paths.db().display())));
            }
            return Err(StoreError::Incompatible(format!(
                "{} is not a sweep store (no {}); pass the folder `tactile run` created, e.g. results/<sweep>",
                dir.display(),
                paths::DB_FILE
            )));
        }
        let index = index::Index::open_read_only(&paths.db()).map_err(StoreError::or_disk_full)?;
        match index.meta("schema_version") {
            Err(e) if e.is_unreadable() => Err(StoreError::Incompatible(format!(
                "{} is unreadable ({}); {rebuild}",
                paths.db().display(),
                e.cause()
            ))),
            Err(e) => Err(e.or_disk_full()),
            Ok(_) => Ok(index),
        }
    }

    /// What opening the store and reconciling it decided, one line each, since the last call.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// File names of the store.
    pub fn paths(&self) -> &StorePaths {
        &self.paths
    }

    /// The index.
    pub fn index(&self) -> &index::Index {
        &self.index
    }

    /// The index, for writing.
    pub fn index_mut(&mut self) -> &mut index::Index {
        &mut self.index
    }

    /// Record `plan` and its runs: copy the plan into the store, add new runs (with their
    /// `spec.json`), and report what changed against the previous revision.
    pub fn apply_plan(&mut self, plan: &Plan, specs: &[RunSpec]) -> Result<PlanChange> {
        if let Some(name) = self.index.meta("sweep")?
            && name != plan.sweep.name
        {
            return Err(StoreError::Incompatible(format!(
                "{} holds sweep `{name}`, not `{}`; use another results_dir or sweep name",
                self.paths.root().display(),
                plan.sweep.name
            )));
        }
        self.index.set_meta("sweep", &plan.sweep.name)?;
        let previous = self.index.latest_plan()?;
        let changed = previous.as_ref().is_none_or(|(_, hash)| *hash != plan.hash);
        let revision = if changed {
            let rev = previous.as_ref().map_or(1, |(r, _)| r + 1);
            fsutil::write_atomic(&self.paths.plan_copy(rev), plan.text.as_bytes())?;
            self.index.add_plan(rev, &plan.hash, &plan.text)?;
            rev
        } else {
            previous.as_ref().map_or(1, |(r, _)| *r)
        };
        let known: std::collections::HashSet<String> = self.index.run_ids()?.into_iter().collect();
        let specs = self.adopt_equivalent_runs(specs, &known)?;
        let wanted: std::collections::HashSet<&str> = specs.iter().map(|s| s.run_id.as_str()).collect();
        let mut added = Vec::new();
        for (pos, spec) in specs.iter().enumerate() {
            let run = self.paths.run(&spec.run_id);
            fsutil::create_dir_all(run.root())?;
            // The spec is content-addressed: a readable one is this spec, so only a missing or
            // damaged one is written (the damaged one is kept aside).
            let mut requeue = false;
            // A folder with files but no readable spec (its index lost too) is a run of this plan
            // that the rebuilt index left out: once its spec is back, it is recovered from its
            // files (a valid result keeps it finished, its logs give its attempts).
            let mut recover_folder = false;
            match files::read_spec(&run) {
                Ok(Some(_)) => {}
                Ok(None) => {
                    fsutil::write_atomic(&run.spec(), spec.to_json().as_bytes())?;
                    recover_folder = !known.contains(&spec.run_id);
                }
                Err(damage) => {
                    let kept = fsutil::set_aside(
                        &damage.path,
                        if damage.other_version { "other-version" } else { recover::DAMAGED },
                    )?;
                    fsutil::write_atomic(&run.spec(), spec.to_json().as_bytes())?;
                    self.notes.push(format!(
                        "{damage}: set aside as {}; wrote the plan's spec of the run again",
                        kept.display()
                    ));
                    recover_folder = !known.contains(&spec.run_id) && !damage.edited;
                    if damage.edited {
                        // What the run made under a damaged or edited spec is not the plan's run.
                        for made in [run.result(), run.checkpoints()] {
                            if made.exists() {
                                let aside = fsutil::set_aside(&made, recover::DAMAGED)?;
                                self.notes.push(format!(
                                    "{}: made under that spec, so not the plan's run: set aside \
                                    as {}; the run trains again from the start",
                                    made.display(),
                                    aside.display()
                                ));
                                requeue = true;
                            }
                        }
                    }
                }
            }
            if recover_folder && (run.result().exists() || !run.logged_attempts().is_empty()) {
                recover::add_run(&self.index, &run, revision, &mut self.notes)?;
            }
            if !known.contains(&spec.run_id) {
                added.push(spec.run_id.clone());
            }
            self.index.upsert_run(spec, revision, pos as i64)?;
            if requeue {
                self.index.set_status(&spec.run_id, RunStatus::Pending, None)?;
            }
        }
        let mut dropped: Vec<String> = known.into_iter().filter(|id| !wanted.contains(id.as_str())).collect();
        dropped.sort();
        self.index.set_in_plan(&specs.iter().map(|s| s.run_id.clone()).collect::<Vec<_>>())?;
        Ok(PlanChange {
            revision,
            changed: changed && previous.is_some(),
            added: if previous.is_some() { added } else { Vec::new() },
            dropped,
        })
    }

    /// The planned runs, each replaced by an earlier run of the store that computes the same
    /// (its spec equal but for when it checkpoints, its label, its regime's name and the sweep's
    /// name): a harmless edit of the plan (`checkpoint_every`, a label) keeps the finished runs
    /// instead of training them all again under new ids.
    fn adopt_equivalent_runs(
        &mut self,
        specs: &[RunSpec],
        known: &std::collections::HashSet<String>,
    ) -> Result<Vec<RunSpec>> {
        let planned: std::collections::HashSet<&str> = specs.iter().map(|s| s.run_id.as_str()).collect();
        let mut earlier: Vec<RunSpec> = Vec::new();
        for id in known.iter().filter(|id| !planned.contains(id.as_str())) {
            if let Ok(Some(spec)) = files::read_spec(&self.paths.run(id)) {
                earlier.push(spec);
            }
        }
        if earlier.is_empty() {
            return Ok(specs.to_vec());
        }
        let mut adopted = 0;
        let out: Vec<RunSpec> = specs
            .iter()
            .map(|s| {
                if known.contains(&s.run_id) {
                    return s.clone();
                }
                match earlier.iter().position(|e| computes_the_same(e, s)) {
                    Some(i) => {
                        adopted += 1;
                        let mut e = earlier.swap_remove(i);
                        e.config.label = s.config.label.clone();
                        e
                    }
                    None => s.clone(),
                }
            })
            .collect();
        if adopted > 0 {
            self.notes.push(format!(
                "{adopted} run(s) of this plan differ from earlier runs of the store only in when they checkpoint (or \
                    their labels): the earlier runs are kept, with their ids, results and checkpoints"
            ));
        }
        Ok(out)
    }

    /// Bring the index in line with the run folders after a crash, once no worker of an earlier
    /// orchestrator runs (local backend): runs whose folder holds a valid `result.json` are done,
    /// whatever the index said, and runs marked running whose worker is gone become pending
    /// again. Returns the ids recovered as done; each decision is also a note.
    pub fn reconcile(&mut self) -> Result<Vec<String>> {
        let mut recovered = Vec::new();
        for row in self.index.runs()? {
            if row.status == RunStatus::Done {
                continue;
            }
            let folder = self.paths.run(&row.run_id).root().display().to_string();
            if let Some(result) = self.read_result(&row.run_id) {
                self.index.close_open_attempts(&row.run_id, AttemptOutcome::Finished)?;
                self.index.mark_done(&row.run_id, &result)?;
                self.notes.push(format!(
                    "{folder}: finished while no orchestrator watched (its result.json is valid): recorded as done"
                ));
                recovered.push(row.run_id.clone());
            } else if row.status == RunStatus::Running {
                self.index.close_open_attempts(&row.run_id, AttemptOutcome::Lost)?;
                self.index.set_status(&row.run_id, RunStatus::Pending, None)?;
                let epoch = files::resume_epoch(&self.paths.run(&row.run_id));
                self.notes.push(format!(
                    "{folder}: its worker stopped with the orchestrator that ran it: back in the queue: {}",
                    recover::resumes(epoch)
                ));
            }
        }
        Ok(recovered)
    }

    /// The run's `result.json`, if it exists and is valid (see [`files::read_result`]).
    pub fn read_result(&self, run_id: &str) -> Option<RunResult> {
        files::read_result(&self.paths.run(run_id)).ok().flatten()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLAN: &str = r#"
[sweep]
name = "unit"
seeds = [0, 1]
[budget]
epochs = 2
num_envs = 2
[[object]]
name = "golf"
[[config]]
regions = []
[[config]]
regions = ["THdis"]
"#;

    fn plan(text: &str) -> (Plan, Vec<RunSpec>) {
        let p = Plan::parse(Path::new("p.toml"), text).expect("plan");
        let specs = p.expand();
        (p, specs)
    }

    #[test]
    fn a_damaged_index_says_what_to_do() {
        let dir = tempfile::tempdir().expect("tmp");
        let db = dir.path().join("index.sqlite");
        std::fs::write(&db, vec![7u8; 8192]).expect("garbage");
        let conn = rusqlite::Connection::open(&db).expect("open");
        let source =
            conn.query_row("SELECT 1 FROM sqlite_master", [], |r| r.get::<_, i64>(0)).expect_err("not a database");
        let e = StoreError::Db { path: db, source };
        assert!(e.is_unreadable(), "{e}");
        assert!(e.to_string().contains("rebuilds it from the run folders"), "{e}");
    }

    #[test]
    fn second_open_is_refused_while_the_first_lives() {
        let dir = tempfile::tempdir().expect("tmp");
        let first = Store::open(dir.path()).expect("open");
        assert!(matches!(Store::open(dir.path()), Err(StoreError::Locked(..))));
        std::fs::remove_file(dir.path().join(".lock")).expect("rm");
        match Store::open(dir.path()) {
            Err(StoreError::Locked(_, who)) => {
                assert!(who.contains("it holds the lock") || who.contains("pid"), "{who}")
            }
            other => panic!("a deleted .lock let a second store in: {:?}", other.is_ok()),
        }
        drop(first);
        Store::open(dir.path()).expect("lock released");
    }

    #[test]
    fn plans_add_runs_and_report_changes() {
        let dir = tempfile::tempdir().expect("tmp");
        let mut store = Store::open(dir.path()).expect("open");
        let (p, specs) = plan(PLAN);
        let c = store.apply_plan(&p, &specs).expect("apply");
        assert_eq!((c.revision, c.changed), (1, false));
        assert_eq!(store.index().runs().expect("runs").len(), 4);
        assert!(store.paths().run(&specs[0].run_id).spec().exists());
        // Same plan again: nothing changes.
        let c = store.apply_plan(&p, &specs).expect("apply");
        assert_eq!((c.revision, c.changed, c.added.len()), (1, false, 0));
        // One more config: a revision that adds two runs and drops none.
        let (p2, specs2) =
            plan(&PLAN.replace("regions = [\"THdis\"]", "regions = [\"THdis\"]\n[[config]]\nregions = [\"FFdis\"]"));
        let c = store.apply_plan(&p2, &specs2).expect("apply");
        assert_eq!((c.revision, c.changed, c.added.len(), c.dropped.len()), (2, true, 2, 0));
        // Another budget: every run is new; the old ones are kept but no longer in the plan.
        let (p3, specs3) = plan(&PLAN.replace("epochs = 2", "epochs = 3"));
        let c = store.apply_plan(&p3, &specs3).expect("apply");
        assert_eq!((c.added.len(), c.dropped.len()), (4, 6));
        assert_eq!(store.index().runs_in_plan().expect("runs").len(), 4);
    }

    #[test]
    fn another_sweep_name_is_refused() {
        let dir = tempfile::tempdir().expect("tmp");
        let mut store = Store::open(dir.path()).expect("open");
        let (p, specs) = plan(PLAN);
        store.apply_plan(&p, &specs).expect("apply");
        let (p2, specs2) = plan(&PLAN.replace("\"unit\"", "\"other\""));
        assert!(matches!(store.apply_plan(&p2, &specs2), Err(StoreError::Incompatible(_))));
    }
}
