//! Recovery: the run folders are the truth and the index is what the orchestrator knows of them.
//! [`open_index`] sets a missing or unreadable index aside and starts a new one; [`sync`] adds
//! what the folders hold and the index lacks (plan copies, run folders with their attempt logs,
//! Slurm submissions), which rebuilds a new index whole; [`check_files`] sets damaged results and
//! checkpoints aside and puts a run whose result is gone or damaged back in the queue, to resume
//! from its checkpoint. Every decision becomes one line for the user.

use crate::files::{self, AttemptLog};
use crate::index::{AttemptOutcome, Index, RunRow, RunStatus};
use crate::paths::{DB_FILE, RunPaths, StorePaths};
use crate::zipcheck::Depth;
use crate::{Result, StoreError, fsutil};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use tactile_core::layout;

/// The tag of a file set aside because it is damaged (`result.json.damaged`).
pub const DAMAGED: &str = "damaged";

/// Open the index of the store at `paths`; a missing one (beside run folders) or an unreadable
/// one is replaced by a new, empty index for [`sync`] to fill. Returns the index and whether it
/// is a replacement.
pub(crate) fn open_index(paths: &StorePaths, notes: &mut Vec<String>) -> Result<(Index, bool)> {
    let db = paths.db();
    if db.exists() {
        match open_checked(&db)? {
            Ok(index) => return Ok((index, false)),
            Err(why) => {
                let kept = fsutil::set_aside(&db, DAMAGED)?;
                for side in paths.db_sidecars().iter().filter(|p| p.exists()) {
                    // Beside the copy under its own name, so that SQLite can still open the copy.
                    let suffix = side.to_string_lossy()[db.to_string_lossy().len()..].to_string();
                    fsutil::rename(side, &PathBuf::from(format!("{}{suffix}", kept.display())))?;
                }
                notes.push(format!(
                    "{} is unreadable ({why}): set aside as {}; rebuilding the index from the run folders",
                    db.display(),
                    kept.display()
                ));
            }
        }
    } else {
        let folders = paths.run_folders().len();
        if folders == 0 {
            return Ok((Index::open(&db).map_err(StoreError::or_disk_full)?, false));
        }
        // A write-ahead log without its database must not be replayed into the new one.
        for side in paths.db_sidecars().iter().filter(|p| p.exists()) {
            fsutil::set_aside(side, "orphaned")?;
        }
        notes.push(format!("{} is missing: rebuilding it from the {folders} run folder(s)", db.display()));
    }
    Ok((Index::open(&db).map_err(StoreError::or_disk_full)?, true))
}

/// The index at `db`, or why it cannot be read (errors that are not about the file, such as a
/// full disk or a newer schema, are errors: the file is kept as it is).
fn open_checked(db: &Path) -> Result<std::result::Result<Index, String>> {
    let index = match Index::open(db) {
        Ok(index) => index,
        Err(e) if e.is_unreadable() => return Ok(Err(e.cause())),
        Err(e) => return Err(e.or_disk_full()),
    };
    match index.damage() {
        Ok(None) => Ok(Ok(index)),
        Ok(Some(found)) => Ok(Err(found)),
        Err(e) if e.is_unreadable() => Ok(Err(e.cause())),
        Err(e) => Err(e.or_disk_full()),
    }
}

/// Add to the index what the store's folders hold and it lacks, in one transaction.
pub(crate) fn sync(index: &mut Index, paths: &StorePaths, notes: &mut Vec<String>) -> Result<()> {
    index.in_transaction(|ix| {
        sync_plans(ix, paths, notes)?;
        sync_runs(ix, paths, notes)?;
        sync_slurm(ix, paths, notes)
    })
}

/// Plan copies (`plans/plan-NNN.toml`) that the index lacks become its revisions.
fn sync_plans(ix: &Index, paths: &StorePaths, notes: &mut Vec<String>) -> Result<()> {
    let known: HashSet<i64> = ix.plan_revisions()?.into_iter().collect();
    for (rev, path) in paths.plan_copies().into_iter().filter(|(rev, _)| !known.contains(rev)) {
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                ix.add_plan(rev, &tactile_core::hash::sha256_hex(text.as_bytes()), &text)?;
                notes.push(format!("{}: recorded as plan revision {rev}", path.display()));
            }
            Err(e) => notes.push(format!("{}: unreadable ({e}); left out of the plan revisions", path.display())),
        }
    }
    Ok(())
}

/// Run folders that the index lacks become runs; attempts in a run's logs that the index lacks
/// become attempts.
fn sync_runs(ix: &Index, paths: &StorePaths, notes: &mut Vec<String>) -> Result<()> {
    let rows: HashMap<String, RunRow> = ix.runs()?.into_iter().map(|r| (r.run_id.clone(), r)).collect();
    let revision = ix.latest_plan()?.map_or(1, |(r, _)| r);
    let order = plan_order(ix)?;
    for id in paths.run_folders() {
        let run = paths.run(&id);
        match rows.get(&id) {
            None => {
                add_run(ix, &run, revision, notes)?;
                // Its place in the latest plan's queue (runs no plan copy expands to keep 0).
                if let Some(&pos) = order.get(&id) {
                    ix.set_queue_pos(&id, pos)?;
                }
            }
            Some(row) => {
                let known: HashSet<i64> = ix.attempts(&id)?.iter().map(|a| a.attempt).collect();
                let logged = record_attempts(ix, &run, &known)?;
                if !logged.numbers.is_empty() {
                    if logged.open.is_some() && row.status != RunStatus::Done {
                        ix.set_status(&id, RunStatus::Running, None)?;
                    }
                    let list = logged.numbers.iter().map(i64::to_string).collect::<Vec<_>>().join(", ");
                    notes.push(format!(
                        "{}: attempt(s) {list} are in its logs but were not in the index: recorded",
                        run.root().display()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The queue position of every run of the latest plan copy the index holds (none when it has none
/// or the copy no longer parses), so a rebuilt index keeps the plan's order.
fn plan_order(ix: &Index) -> Result<HashMap<String, i64>> {
    let Some(text) = ix.latest_plan_text()? else { return Ok(HashMap::new()) };
    Ok(match tactile_core::Plan::parse(std::path::Path::new("plan.toml"), &text) {
        Ok(plan) => plan.expand().into_iter().enumerate().map(|(i, s)| (s.run_id, i as i64)).collect(),
        Err(_) => HashMap::new(),
    })
}

/// Attempts recorded from a run's logs.
#[derive(Default)]
struct Logged {
    /// Their numbers.
    numbers: Vec<i64>,
    /// The latest attempt's log, when there is one.
    latest: Option<AttemptLog>,
    /// The pid of the latest attempt's worker, when it still runs (the attempt is left open).
    open: Option<u32>,
}

/// Record the attempts in `run`'s logs that are not in `known`.
fn record_attempts(ix: &Index, run: &RunPaths, known: &HashSet<i64>) -> Result<Logged> {
    let id = run.run_id();
    let all = run.logged_attempts();
    let last = all.last().copied();
    let mut out = Logged::default();
    for n in all.into_iter().filter(|n| !known.contains(n)) {
        let log = files::read_attempt_log(run, n);
        let alive = log.pid.filter(|&p| log.outcome.is_none() && Some(n) == last && files::worker_alive(p, &id));
        let outcome = if alive.is_some() { None } else { Some(log.outcome.unwrap_or(AttemptOutcome::Lost)) };
        let message =
            log.message.clone().unwrap_or_else(|| "recorded from its logs: the index that saw it end was lost".into());
        ix.record_logged_attempt(&id, n, log.modified, alive, outcome, &message)?;
        out.numbers.push(n);
        if Some(n) == last {
            out.open = alive;
            out.latest = Some(log);
        }
    }
    Ok(out)
}

/// A run folder the index lacks: its spec makes the run, its logs the attempts, its result (or
/// checkpoints) the state, by the rules of the whole store. Folders without a readable spec are
/// left out, with a note.
pub(crate) fn add_run(ix: &Index, run: &RunPaths, revision: i64, notes: &mut Vec<String>) -> Result<()> {
    let spec = match files::read_spec(run) {
        Ok(Some(spec)) => spec,
        Ok(None) => {
            notes.push(format!(
                "{}: no {}, so not a run of this store: left out of the index",
                run.root().display(),
                layout::SPEC
            ));
            return Ok(());
        }
        Err(damage) if damage.other_version => {
            notes.push(format!("{damage}: the folder is left out of the index"));
            return Ok(());
        }
        Err(damage) => {
            notes.push(format!("{damage}: the folder is left out of the index; `tactile run` on the plan that has this run writes its spec again"));
            return Ok(());
        }
    };
    let id = spec.run_id.clone();
    if ix.meta("sweep")?.is_none() {
        ix.set_meta("sweep", &spec.sweep)?;
    }
    ix.upsert_run(&spec, revision, 0)?;
    let logged = record_attempts(ix, run, &HashSet::new())?;
    let epoch = files::resume_epoch(run);
    if let Some((cs, steps_per_s)) = logged.latest.as_ref().and_then(|l| l.last_epoch) {
        ix.progress(&id, epoch, epoch * spec.budget.steps_per_epoch(), cs, steps_per_s)?;
    }
    let state = match files::read_result(run) {
        Ok(Some(result)) => {
            // A worker that wrote its result is on its way out: nothing to wait for.
            ix.close_open_attempts(&id, AttemptOutcome::Finished)?;
            ix.mark_done(&id, &result)?;
            format!("done (its result.json, score {:.3})", result.score)
        }
        Err(damage) if damage.other_version => keep_finished_elsewhere(ix, &id, &damage)?,
        Err(_) => "unfinished: its result.json is damaged (below)".to_string(),
        Ok(None)
            if logged.open.is_none() && logged.numbers.last().is_some_and(|n| run.attempt_gave_up(*n).exists()) =>
        {
            let n = logged.numbers.last().copied().unwrap_or(0);
            let why = std::fs::read_to_string(run.attempt_gave_up(n)).unwrap_or_default();
            ix.set_status(&id, RunStatus::Failed, Some(why.trim()))?;
            format!(
                "failed: it gave up after attempt {n} ({}); `tactile run --retry-failed` tries it again",
                why.trim()
            )
        }
        Ok(None) => match (&logged.open, &logged.latest) {
            (Some(pid), _) => {
                ix.set_status(&id, RunStatus::Running, None)?;
                format!(
                    "a worker of an earlier orchestrator (pid {pid}) still runs it: it is waited for, then the run resumes"
                )
            }
            (None, Some(log)) if log.outcome == Some(AttemptOutcome::BadInput) => {
                let why = log.message.clone().unwrap_or_else(|| "bad input".into());
                ix.set_status(&id, RunStatus::Failed, Some(&why))?;
                format!("failed: its worker rejected its input ({why}); fix that, then `tactile run --retry-failed`")
            }
            (None, None) => "not started yet".to_string(),
            (None, Some(_)) => format!("unfinished: {}", resumes(epoch)),
        },
    };
    let attempts = match logged.numbers.len() {
        0 => String::new(),
        n => format!("; {n} attempt(s) in its logs"),
    };
    notes.push(format!("{}: {state}{attempts}", run.root().display()));
    Ok(())
}

/// A run whose `result.json` another version of tactile wrote is finished, but this build can
/// read neither its score nor the file: it is kept as failed with why, so that nothing runs it
/// again (and overwrites the result) unless asked with `--retry-failed`.
fn keep_finished_elsewhere(ix: &Index, run_id: &str, damage: &files::Damage) -> Result<String> {
    let why =
        format!("{damage}; read it with a matching tactile, or `tactile run --retry-failed` to train the run again");
    ix.set_status(run_id, RunStatus::Failed, Some(&why))?;
    Ok(format!("kept as failed: {why}"))
}

/// Where an unfinished run goes on from: its checkpoint at `epoch`, or the start.
pub(crate) fn resumes(epoch: u64) -> String {
    match epoch {
        0 => "it starts again (no usable checkpoint)".to_string(),
        e => format!("it resumes from its checkpoint at epoch {e}"),
    }
}

/// Slurm submission folders (`slurm/sub-NNNN`) that the index lacks are recorded as past
/// submissions, so that new ones never reuse their folders; their jobs are not watched.
fn sync_slurm(ix: &Index, paths: &StorePaths, notes: &mut Vec<String>) -> Result<()> {
    let known: HashSet<i64> = ix.slurm_jobs(false)?.iter().map(|j| j.submission).collect();
    let mut found = Vec::new();
    for (n, dir) in paths.slurm_submissions().into_iter().filter(|(n, _)| !known.contains(n)) {
        ix.slurm_record_past_submission(n, "array", "", "", &dir.display().to_string())?;
        found.push(dir.display().to_string());
    }
    if !found.is_empty() {
        notes.push(format!(
            "Slurm submission(s) {} were not in the index: recorded as past; any of their jobs still queued or \
                running is not watched, so check `squeue --me` and cancel them with `scancel` before running this sweep again",
            found.join(", ")
        ));
    }
    Ok(())
}

/// Check the files the index relies on: a damaged `result.json` is set aside and its run is
/// unfinished; a run the index has as done without a result is unfinished; a done run's score is
/// result.json's; damaged checkpoints of unfinished runs are set aside (the worker resumes from
/// the newest whole one). A result another version of tactile wrote is left as it is.
pub(crate) fn check_files(index: &mut Index, paths: &StorePaths, notes: &mut Vec<String>) -> Result<()> {
    for row in index.runs()? {
        let run = paths.run(&row.run_id);
        let result = files::read_result(&run);
        let finished = matches!(&result, Ok(Some(_))) || matches!(&result, Err(d) if d.other_version);
        if !finished {
            for damage in files::damaged_checkpoints(&run, Depth::Structure) {
                let kept = fsutil::set_aside(&damage.path, DAMAGED)?;
                notes.push(format!(
                    "{damage}: set aside as {}; the run resumes from the checkpoint before it",
                    kept.display()
                ));
            }
        }
        let resume = format!("unfinished: {}", resumes(files::resume_epoch(&run)));
        let done = row.status == RunStatus::Done;
        match result {
            Err(damage) if damage.other_version => {
                if !done && row.status != RunStatus::Failed {
                    notes.push(format!(
                        "{}: {}",
                        run.root().display(),
                        keep_finished_elsewhere(index, &row.run_id, &damage)?
                    ));
                }
            }
            Err(damage) => {
                let kept = fsutil::set_aside(&damage.path, DAMAGED)?;
                let decision = format!("{damage}: set aside as {}; the run is {resume}", kept.display());
                if done {
                    index.set_status(&row.run_id, RunStatus::Pending, Some(&decision))?;
                }
                notes.push(decision);
            }
            Ok(None) if done => {
                let why = if run.root().exists() { "has no result.json" } else { "is missing" };
                let decision = format!(
                    "{}: the index has the run as done but its folder {why}: the run is {resume}",
                    run.root().display()
                );
                index.set_status(&row.run_id, RunStatus::Pending, Some(&decision))?;
                notes.push(decision);
            }
            Ok(Some(r)) if done && row.score != Some(r.score) => {
                index.mark_done(&row.run_id, &r)?;
                notes.push(format!(
                    "{}: the index's score was not its result.json's ({:.3}): recorded result.json's",
                    run.root().display(),
                    r.score
                ));
            }
            Ok(_) => {}
        }
    }
    Ok(())
}

/// One line on a rebuilt index: what it holds now.
pub(crate) fn summary(index: &Index) -> Result<String> {
    let runs = index.runs()?;
    let count = |s: RunStatus| runs.iter().filter(|r| r.status == s).count();
    let attempts: i64 = runs.iter().map(|r| r.attempts).sum();
    Ok(format!(
        "rebuilt {DB_FILE} from the run folders: {} run(s) ({} done, {} failed, {} to run), {} plan revision(s), \
            {attempts} attempt(s); no finished run runs again",
        runs.len(),
        count(RunStatus::Done),
        count(RunStatus::Failed),
        count(RunStatus::Pending) + count(RunStatus::Running),
        index.plan_revisions()?.len(),
    ))
}

#[cfg(test)]
mod tests {
    use crate::{RunStatus, Store, verify};
    use std::path::Path;
    use tactile_core::plan::Plan;
    use tactile_core::results::{RESULT_SCHEMA_VERSION, RunResult, Versions};
    use tactile_core::spec::RunSpec;

    const PLAN: &str = "[sweep]\nname = \"unit\"\nseeds = [0]\n[budget]\nepochs = 4\nnum_envs = 2\n[[object]]\nname = \
        \"golf\"\n[[config]]\nregions = []\n[[config]]\nregions = [\"THdis\"]\n[[config]]\nregions = \
        [\"FFdis\"]\n[[config]]\nregions = [\"MFdis\"]\n";
    const CHECKPOINT: &[u8] = include_bytes!("../testdata/torch-checkpoint.pt");

    fn result(spec: &RunSpec, score: f64) -> String {
        let r = RunResult {
            schema_version: RESULT_SCHEMA_VERSION,
            run_id: spec.run_id.clone(),
            config: spec.config.clone(),
            object: spec.object.name.clone(),
            seed: spec.seed,
            epochs: spec.budget.epochs,
            env_steps: spec.budget.total_steps(),
            wall_s: 1.0,
            score,
            score_kind: None,
            smoothing_window: 50,
            final_consecutive_successes: score,
            smoothed_final: score,
            auc_per_epoch: score,
            scene_hash: "h".into(),
            versions: Versions::default(),
        };
        serde_json::to_string(&r).unwrap()
    }

    fn line(event: &str) -> String {
        format!("{{\"v\": 1, {event}}}\n")
    }

    /// A store of four runs as workers leave them: done, interrupted with checkpoints, rejected
    /// as bad input, not started.
    fn store(dir: &Path) -> Vec<RunSpec> {
        let plan = Plan::parse(Path::new("p.toml"), PLAN).unwrap();
        let specs = plan.expand();
        let mut store = Store::open(dir).unwrap();
        store.apply_plan(&plan, &specs).unwrap();
        let run = |i: usize| store.paths().run(&specs[i].run_id);
        let started = line("\"event\": \"started\", \"run_id\": \"x\", \"resumed_from_epoch\": 0, \"pid\": 999999999");
        let epoch = line(
            "\"event\": \"epoch\", \"epoch\": 2, \"env_steps\": 32, \"steps_per_s\": 800.0, \
                \"consecutive_successes\": 0.25, \"episode_return\": null",
        );
        std::fs::create_dir_all(run(0).logs()).unwrap();
        std::fs::write(
            run(0).attempt_events(1),
            format!("{started}{epoch}{}", line("\"event\": \"finished\", \"score\": 0.5, \"epochs\": 4")),
        )
        .unwrap();
        std::fs::write(run(0).result(), result(&specs[0], 0.5)).unwrap();
        std::fs::create_dir_all(run(1).checkpoints()).unwrap();
        std::fs::create_dir_all(run(1).logs()).unwrap();
        for e in [1, 2] {
            std::fs::write(run(1).checkpoints().join(format!("epoch-{e:05}.pt")), CHECKPOINT).unwrap();
        }
        std::fs::write(
            run(1).attempt_events(1),
            format!(
                "{started}{}",
                line("\"event\": \"error\", \"message\": \"interrupted\", \"kind\": \"interrupted\"")
            ),
        )
        .unwrap();
        std::fs::write(run(1).attempt_events(2), format!("{started}{epoch}")).unwrap();
        std::fs::write(run(1).attempt_stderr(2), "").unwrap();
        std::fs::create_dir_all(run(2).logs()).unwrap();
        std::fs::write(
            run(2).attempt_events(1),
            format!(
                "{started}{}",
                line("\"event\": \"error\", \"message\": \"unknown task key\", \"kind\": \"bad_input\"")
            ),
        )
        .unwrap();
        specs
    }

    fn remove_index(dir: &Path) {
        for name in ["index.sqlite", "index.sqlite-wal", "index.sqlite-shm"] {
            let _ = std::fs::remove_file(dir.join(name));
        }
    }

    #[test]
    fn a_lost_index_is_rebuilt_from_the_run_folders() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        remove_index(dir.path());
        let mut store = Store::open(dir.path()).unwrap();
        let notes = store.take_notes();
        assert!(notes[0].contains("index.sqlite is missing: rebuilding it from the 4 run folder(s)"), "{notes:#?}");
        assert!(
            notes.last().unwrap().contains("4 run(s) (1 done, 1 failed, 2 to run), 1 plan revision(s), 4 attempt(s)"),
            "{notes:#?}"
        );
        let row = |i: usize| store.index().run(&specs[i].run_id).unwrap().unwrap();
        assert_eq!(
            (row(0).status, row(0).score, row(0).attempts, row(0).failed_attempts),
            (RunStatus::Done, Some(0.5), 1, 0)
        );
        assert_eq!(row(0).consecutive_successes, Some(0.25), "progress from the last epoch line");
        assert_eq!(
            (row(1).status, row(1).attempts, row(1).epochs_done),
            (RunStatus::Pending, 2, 2),
            "resumes at its checkpoint"
        );
        assert_eq!((row(2).status, row(2).error.as_deref()), (RunStatus::Failed, Some("unknown task key")));
        assert_eq!((row(3).status, row(3).attempts), (RunStatus::Pending, 0));
        assert_eq!(store.index().next_attempt(&specs[1].run_id).unwrap(), 3, "no log is overwritten");
        assert_eq!(store.index().latest_plan().unwrap().map(|(r, _)| r), Some(1));
        assert_eq!(store.index().meta("sweep").unwrap().as_deref(), Some("unit"));
        // The same plan again: the plan is not "changed", nothing is added.
        let plan = Plan::parse(Path::new("p.toml"), PLAN).unwrap();
        let change = store.apply_plan(&plan, &specs).unwrap();
        assert_eq!((change.revision, change.changed, change.added.len()), (1, false, 0));
        drop(store);
        let v = verify::verify(dir.path()).unwrap();
        assert!(v.ok(), "{v:#?}");
        assert_eq!((v.runs_in_index, v.run_folders, v.checkpoints), (4, 4, 2));
    }

    #[test]
    fn a_rebuilt_index_keeps_the_plans_queue_order() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        let planned: Vec<String> = specs.iter().map(|s| s.run_id.clone()).collect();
        let mut sorted = planned.clone();
        sorted.sort();
        assert_ne!(planned, sorted, "the plan's order is not the ids' order, or the test proves nothing");
        remove_index(dir.path());
        let store = Store::open(dir.path()).unwrap();
        let rebuilt: Vec<String> = store.index().runs_in_plan().unwrap().into_iter().map(|r| r.run_id).collect();
        assert_eq!(rebuilt, planned);
    }

    #[test]
    fn an_unreadable_index_is_set_aside_and_rebuilt() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        let db = dir.path().join("index.sqlite");
        let len = std::fs::metadata(&db).unwrap().len();
        remove_index(dir.path());
        std::fs::write(&db, vec![b'x'; len as usize]).unwrap();
        assert!(Store::open_read_only(dir.path()).err().unwrap().to_string().contains("is unreadable"));
        assert!(!verify::verify(dir.path()).unwrap().ok());
        let mut store = Store::open(dir.path()).unwrap();
        let notes = store.take_notes();
        assert!(notes[0].contains("is unreadable (file is not a database): set aside as"), "{notes:#?}");
        assert!(dir.path().join("index.sqlite.damaged").exists());
        assert_eq!(store.index().run(&specs[0].run_id).unwrap().unwrap().status, RunStatus::Done);
    }

    #[test]
    fn a_damaged_result_puts_its_run_back_in_the_queue() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        let mut store = Store::open(dir.path()).unwrap();
        assert_eq!(store.reconcile().unwrap(), vec![specs[0].run_id.clone()]);
        let run = store.paths().run(&specs[0].run_id);
        let text = std::fs::read_to_string(run.result()).unwrap();
        std::fs::write(run.result(), &text[..text.len() / 2]).unwrap();
        drop(store);
        let v = verify::verify(dir.path()).unwrap();
        assert_eq!(v.problems.len(), 1, "{v:#?}");
        assert_eq!(v.problems[0].path, run.result());
        let mut store = Store::open(dir.path()).unwrap();
        let notes = store.take_notes();
        assert!(
            notes.iter().any(|n| n.contains("result.json is damaged (EOF") && n.contains("set aside as")),
            "{notes:#?}"
        );
        assert_eq!(store.index().run(&specs[0].run_id).unwrap().unwrap().status, RunStatus::Pending);
        assert!(run.root().join("result.json.damaged").exists() && !run.result().exists());
    }

    #[test]
    fn a_torn_checkpoint_is_set_aside_and_the_run_resumes_from_the_one_before() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        let run = Store::open(dir.path()).unwrap().paths().run(&specs[1].run_id);
        let newest = run.checkpoints().join("epoch-00002.pt");
        std::fs::write(&newest, &CHECKPOINT[..CHECKPOINT.len() / 2]).unwrap();
        let v = verify::verify(dir.path()).unwrap();
        assert_eq!(v.problems.iter().map(|p| p.path.clone()).collect::<Vec<_>>(), vec![newest.clone()], "{v:#?}");
        let mut store = Store::open(dir.path()).unwrap();
        let notes = store.take_notes();
        assert!(notes.iter().any(|n| n.contains("epoch-00002.pt is damaged") && n.contains("resumes from the checkpoint before it")), "{notes:#?}");
        assert_eq!(run.checkpoint_files().iter().map(|(e, _)| *e).collect::<Vec<_>>(), vec![1]);
        assert!(run.checkpoints().join("epoch-00002.pt.damaged").exists());
        drop(store);
        let v = verify::verify(dir.path()).unwrap();
        assert!(v.ok() && v.notes.iter().any(|n| n.path == run.checkpoints().join("epoch-00002.pt.damaged")), "{v:#?}");
    }

    #[test]
    fn a_run_folder_the_index_lacks_is_added_and_a_missing_one_reruns() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        let mut store = Store::open(dir.path()).unwrap();
        store.reconcile().unwrap();
        let moved = dir.path().join("elsewhere");
        std::fs::rename(store.paths().run(&specs[0].run_id).root(), &moved).unwrap();
        drop(store);
        let mut store = Store::open(dir.path()).unwrap();
        let notes = store.take_notes();
        assert!(notes.iter().any(|n| n.contains("has the run as done but its folder is missing")), "{notes:#?}");
        assert_eq!(store.index().run(&specs[0].run_id).unwrap().unwrap().status, RunStatus::Pending);
        drop(store);
        // Back again, and the index forgot it meanwhile: the folder's result makes it done.
        std::fs::rename(&moved, dir.path().join("runs").join(&specs[0].run_id)).unwrap();
        let mut store = Store::open(dir.path()).unwrap();
        store.take_notes();
        store.reconcile().unwrap();
        assert!(store.take_notes().iter().any(|n| n.contains("recorded as done")));
        assert_eq!(store.index().run(&specs[0].run_id).unwrap().unwrap().status, RunStatus::Done);
    }

    #[test]
    fn files_of_another_version_are_left_as_they_are() {
        let dir = tempfile::tempdir().unwrap();
        let specs = store(dir.path());
        let mut store = Store::open(dir.path()).unwrap();
        store.reconcile().unwrap();
        let run = store.paths().run(&specs[0].run_id);
        let newer = r#"{"schema_version": 2, "run_id": "from a newer tactile", "score": 0.5}"#;
        std::fs::write(run.result(), newer).unwrap();
        drop(store);
        let v = verify::verify(dir.path()).unwrap();
        assert!(
            v.ok() && v.notes.iter().any(|n| n.path == run.result() && n.problem.contains("another version")),
            "{v:#?}"
        );
        let mut store = Store::open(dir.path()).unwrap();
        assert!(store.take_notes().is_empty(), "a finished run stays finished");
        assert_eq!(store.index().run(&specs[0].run_id).unwrap().unwrap().status, RunStatus::Done);
        drop(store);
        remove_index(dir.path());
        let mut store = Store::open(dir.path()).unwrap();
        let notes = store.take_notes();
        assert!(
            notes.iter().any(|n| n.contains("kept as failed") && n.contains("written by another version of tactile")),
            "{notes:#?}"
        );
        assert_eq!(store.index().run(&specs[0].run_id).unwrap().unwrap().status, RunStatus::Failed, "not run again");
        assert_eq!(std::fs::read_to_string(run.result()).unwrap(), newer, "never moved or rewritten");
    }

    #[test]
    fn a_full_disk_says_what_to_do() {
        let e = crate::StoreError::Io {
            path: "results/s/index.sqlite".into(),
            source: std::io::ErrorKind::StorageFull.into(),
        };
        assert!(e.to_string().contains("free some space and run the same command again"), "{e}");
    }
}
