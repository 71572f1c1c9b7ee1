//! A whole store checked without changing it (`tactile status --verify`): the index against the
//! run folders, and every file the orchestrator and the report read: specs, results, metrics and
//! every checkpoint to its last byte (CRC-32 of each entry). Each problem comes with its path and
//! what to do; it takes no lock, so it runs beside a sweep (whose newest runs may then be
//! finished in their folders before the index records them: those are notes, not problems).

use crate::files::{self, Damage};
use crate::index::{Index, RunRow, RunStatus};
use crate::paths::{RunPaths, StorePaths};
use crate::recover::DAMAGED;
use crate::zipcheck::Depth;
use crate::{Result, StoreError};
use serde::Serialize;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// The command that repairs most problems.
const RUN: &str = "`tactile run` on the sweep's plan";

/// One thing found, with what to do about it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Finding {
    /// The file or folder.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: String,
    /// What to do.
    pub fix: String,
}

/// What [`verify`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Verification {
    /// Runs in the index (0 when it is missing or unreadable).
    pub runs_in_index: usize,
    /// Run folders.
    pub run_folders: usize,
    /// Checkpoint files read.
    pub checkpoints: usize,
    /// What is wrong: the store is sound when there is nothing here.
    pub problems: Vec<Finding>,
    /// What is worth knowing but needs nothing done (runs finished since the index last looked,
    /// files set aside earlier).
    pub notes: Vec<Finding>,
}

impl Verification {
    /// Is the store sound?
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }

    fn problem(&mut self, path: &Path, problem: impl Into<String>, fix: impl Into<String>) {
        self.problems.push(Finding { path: path.to_path_buf(), problem: problem.into(), fix: fix.into() });
    }

    fn damaged(&mut self, d: Damage, fix: impl Into<String>) {
        self.problems.push(Finding { path: d.path, problem: format!("damaged ({})", d.problem), fix: fix.into() });
    }

    fn note(&mut self, path: &Path, what: impl Into<String>, fix: impl Into<String>) {
        self.notes.push(Finding { path: path.to_path_buf(), problem: what.into(), fix: fix.into() });
    }

    fn other_version(&mut self, d: &Damage) {
        self.note(
            &d.path,
            format!("written by another version of tactile ({})", d.problem),
            "nothing: this build leaves it as it is; a matching tactile reads it",
        );
    }
}

/// Check the store at `dir`. Fails only when `dir` is not a store at all.
pub fn verify(dir: &Path) -> Result<Verification> {
    let paths = StorePaths::new(dir);
    let folders = paths.run_folders();
    if !paths.db().exists() && folders.is_empty() {
        return Err(StoreError::Incompatible(format!(
            "{} is not a sweep store (no index, no run folders); pass the folder `tactile run` created",
            dir.display()
        )));
    }
    let mut v = Verification { run_folders: folders.len(), ..Verification::default() };
    if !crate::fsutil::writable(paths.root()) {
        v.note(
            paths.root(),
            "the store's folder cannot be written here (a read-only mount, or another user's files): \
            it is read as it is, which is no damage",
            "to run or resume the sweep, copy the store where it can be written",
        );
    }
    let rows = index_rows(&paths, &mut v);
    v.runs_in_index = rows.as_ref().map_or(0, Vec::len);
    let by_id: HashMap<&str, &RunRow> = rows.iter().flatten().map(|r| (r.run_id.as_str(), r)).collect();
    let ids: BTreeSet<&str> = by_id.keys().copied().chain(folders.iter().map(String::as_str)).collect();
    for id in ids {
        check_run(&paths.run(id), by_id.get(id).copied(), rows.is_some(), &mut v);
    }
    set_aside_files(paths.root(), &mut v);
    Ok(v)
}

/// The index's runs, or `None` (and a problem) when it is missing or unreadable.
fn index_rows(paths: &StorePaths, v: &mut Verification) -> Option<Vec<RunRow>> {
    let db = paths.db();
    if !db.exists() {
        v.problem(&db, "the index is missing", format!("{RUN} rebuilds it from the run folders"));
        return None;
    }
    let found = Index::open_read_only(&db).and_then(|ix| match ix.damage()? {
        None => ix.runs().map(Ok),
        Some(found) => Ok(Err(found)),
    });
    let why = match found.map_err(StoreError::or_disk_full) {
        Ok(Ok(rows)) => return Some(rows),
        Ok(Err(found)) => found,
        Err(e @ StoreError::DiskFull { .. }) => {
            v.problem(&db, format!("cannot be read: {}", e.cause()), "free some space on its disk, then verify again");
            return None;
        }
        Err(e) => e.cause(),
    };
    v.problem(
        &db,
        format!("the index is unreadable ({why})"),
        format!("{RUN} sets it aside and rebuilds it from the run folders"),
    );
    None
}

/// One run: its folder against its row (`row`; `indexed` says whether there is an index to
/// have one), its spec, result, checkpoints and metrics.
fn check_run(run: &RunPaths, row: Option<&RunRow>, indexed: bool, v: &mut Verification) {
    let done = row.is_some_and(|r| r.status == RunStatus::Done);
    if !run.root().exists() {
        let fix = if done {
            format!("{RUN} runs it again, or restore the folder from a copy")
        } else {
            format!("{RUN} creates it again")
        };
        v.problem(run.root(), "the index has this run but its folder is missing", fix);
        return;
    }
    if row.is_none() && indexed {
        v.problem(
            run.root(),
            "the run folder is not in the index",
            format!("{RUN} adds it (its result, checkpoints and logs say where it stands)"),
        );
    }
    match files::read_spec(run) {
        Ok(Some(_)) => {}
        Ok(None) => v.problem(&run.spec(), "missing", format!("{RUN} writes it again (for the runs of that plan)")),
        Err(d) if d.other_version => v.other_version(&d),
        Err(d) => v.damaged(d, format!("{RUN} sets it aside and writes the plan's spec again")),
    }
    let result = files::read_result(run);
    let finished = matches!(&result, Ok(Some(_))) || matches!(&result, Err(d) if d.other_version);
    match (result, row) {
        (Err(d), _) if d.other_version => v.other_version(&d),
        (Err(d), _) => v.damaged(d, format!("{RUN} sets it aside and resumes the run from its checkpoint")),
        (Ok(None), Some(_)) if done => v.problem(
            &run.result(),
            "missing, but the index has the run as done",
            format!("{RUN} resumes the run from its checkpoint"),
        ),
        (Ok(Some(r)), Some(row)) if done && row.score != Some(r.score) => {
            v.problem(
                &run.result(),
                format!("its score {} is not the index's {:?}", r.score, row.score),
                format!("{RUN} records result.json's"),
            );
        }
        (Ok(Some(_)), Some(row)) if !done => {
            v.note(
                &run.result(),
                format!(
                    "the run is finished but the index has it {}",
                    serde_json::to_value(row.status)
                        .ok()
                        .and_then(|s| s.as_str().map(str::to_string))
                        .unwrap_or_default()
                ),
                format!("nothing: {RUN} records it"),
            );
        }
        _ => {}
    }
    for (_, path) in run.checkpoint_files() {
        v.checkpoints += 1;
        if let Err(d) = files::check_checkpoint(&path, Depth::Contents) {
            let fix = if finished {
                "nothing needs it: the run is finished (its result.json is valid); delete it".to_string()
            } else {
                format!("{RUN} sets it aside; the run resumes from the checkpoint before it")
            };
            v.damaged(d, fix);
        }
    }
    if finished {
        match files::check_metrics(run) {
            Err(d) => v.damaged(
                d,
                "the report scores this run from its result.json and draws no curve for it; to get \
                the curve back, move the run folder away and run it again",
            ),
            Ok(Some(line)) => v.note(
                &run.metrics(),
                format!(
                    "its last line ({line}) is torn (a worker killed while \
                writing it)"
                ),
                "the report leaves that line out of the curve and says so; nothing to do",
            ),
            Ok(None) => {}
        }
    }
    set_aside_files(run.root(), v);
    set_aside_files(&run.checkpoints(), v);
}

/// Files set aside earlier as damaged, in `dir`: notes.
fn set_aside_files(dir: &Path, v: &mut Verification) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let tag = format!(".{DAMAGED}");
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains(&tag)))
        .collect();
    found.sort();
    for p in found {
        v.note(&p, "set aside earlier as damaged", "nothing: delete it once you no longer need it");
    }
}
