//! The files of a run folder as the orchestrator reads them, each checked before it is trusted:
//! `spec.json` and `result.json` (JSON that parses, the schema version, the run id of the
//! folder), checkpoints (whole zip archives, see [`crate::zipcheck`]), `metrics.jsonl` (one JSON
//! object a line) and the attempt logs (protocol lines, read for what they can tell).

use crate::index::AttemptOutcome;
use crate::paths::RunPaths;
use crate::zipcheck::{self, Depth};
use serde::Serialize;
use std::path::{Path, PathBuf};
use tactile_core::protocol::{self, WorkerEvent};
use tactile_core::results::{RESULT_SCHEMA_VERSION, RunResult};
use tactile_core::spec::{RunSpec, SPEC_SCHEMA_VERSION};

/// A file that is there but cannot be used: its path and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Damage {
    /// The file.
    pub path: PathBuf,
    /// What is wrong, in a few words.
    pub problem: String,
    /// The file is whole but was written by another version of tactile (another
    /// `schema_version`): nothing is wrong with it, this build just cannot read it, so it is
    /// kept as it is rather than treated as damaged.
    pub other_version: bool,
    /// A `spec.json` that parses but does not hash to its run id: edited after it was written,
    /// so what was made under it is not the plan's run.
    pub edited: bool,
}

impl Damage {
    fn new(path: &Path, problem: impl Into<String>) -> Damage {
        Damage { path: path.to_path_buf(), problem: problem.into(), other_version: false, edited: false }
    }
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.other_version {
            write!(f, "{} was written by another version of tactile ({})", self.path.display(), self.problem)
        } else {
            write!(f, "{} is damaged ({})", self.path.display(), self.problem)
        }
    }
}

/// The text of `path`: `None` when there is no such file.
fn read_text(path: &Path) -> Result<Option<String>, Damage> {
    match std::fs::read(path) {
        Ok(bytes) => String::from_utf8(bytes).map(Some).map_err(|_| Damage::new(path, "not UTF-8 text")),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Damage::new(path, e.to_string())),
    }
}

/// A checker's message without the file name it starts with (`result.json: ...`): the damage
/// names the whole path.
fn problem(path: &Path, message: String) -> Damage {
    let name = path.file_name().map(|n| format!("{}: ", n.to_string_lossy())).unwrap_or_default();
    Damage::new(path, message.strip_prefix(&name).map(str::to_string).unwrap_or(message))
}

/// `text` is JSON, and its `schema_version` (when it has one) is `ours`; another version is
/// [`Damage::other_version`].
fn check_version(path: &Path, text: &str, ours: u32) -> Result<(), Damage> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| Damage::new(path, e.to_string()))?;
    match value.get("schema_version").and_then(serde_json::Value::as_u64) {
        Some(v) if v != u64::from(ours) => Err(Damage {
            other_version: true,
            ..Damage::new(path, format!("schema_version {v}; this build reads {ours}"))
        }),
        _ => Ok(()),
    }
}

/// The run's `spec.json`: `None` when there is none.
pub fn read_spec(run: &RunPaths) -> Result<Option<RunSpec>, Damage> {
    let path = run.spec();
    let Some(text) = read_text(&path)? else { return Ok(None) };
    check_version(&path, &text, SPEC_SCHEMA_VERSION)?;
    let spec = RunSpec::from_json(&text)
        .map_err(|e| Damage { edited: e.starts_with(tactile_core::spec::EDITED_SPEC), ..problem(&path, e) })?;
    if spec.run_id != run.run_id() {
        return Err(Damage::new(&path, format!("its run_id `{}` is not this folder's run", spec.run_id)));
    }
    Ok(Some(spec))
}

/// The run's `result.json`: `None` when the run has not written one.
pub fn read_result(run: &RunPaths) -> Result<Option<RunResult>, Damage> {
    let path = run.result();
    let Some(text) = read_text(&path)? else { return Ok(None) };
    check_version(&path, &text, RESULT_SCHEMA_VERSION)?;
    RunResult::from_json_for(&text, &run.run_id()).map(Some).map_err(|e| problem(&path, e))
}

/// Is the checkpoint at `path` a whole archive?
pub fn check_checkpoint(path: &Path, depth: Depth) -> Result<(), Damage> {
    zipcheck::check(path, depth).map_err(|problem| Damage::new(path, problem))
}

/// The run's checkpoints that are damaged, newest first.
pub fn damaged_checkpoints(run: &RunPaths, depth: Depth) -> Vec<Damage> {
    run.checkpoint_files().iter().rev().filter_map(|(_, p)| check_checkpoint(p, depth).err()).collect()
}

/// The epoch of the newest checkpoint that passes a structure check (0: none).
pub fn resume_epoch(run: &RunPaths) -> u64 {
    run.checkpoint_files()
        .iter()
        .rev()
        .find(|(_, p)| check_checkpoint(p, Depth::Structure).is_ok())
        .map_or(0, |(e, _)| *e)
}

/// Every line of `metrics.jsonl` but a torn last one is a JSON object (the report reads the
/// curves from it); `Ok` when there is no file. Returns the number of a torn last line: what a
/// worker killed while writing leaves, which the report leaves out of the curve (the one rule
/// `--verify` and the report share: [`torn_last_line`]).
pub fn check_metrics(run: &RunPaths) -> Result<Option<usize>, Damage> {
    let path = run.metrics();
    let Some(text) = read_text(&path)? else { return Ok(None) };
    let torn = torn_last_line(&text);
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        if Some(i + 1) != torn && !serde_json::from_str::<serde_json::Value>(line).is_ok_and(|v| v.is_object()) {
            return Err(Damage::new(&path, format!("line {} is not a JSON object", i + 1)));
        }
    }
    Ok(torn)
}

/// The 1-based number of the last line of a JSON-lines text when it is not a JSON object (torn
/// by a writer that was killed), else `None`.
pub fn torn_last_line(text: &str) -> Option<usize> {
    let (i, last) = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).last()?;
    (!serde_json::from_str::<serde_json::Value>(last).is_ok_and(|v| v.is_object())).then_some(i + 1)
}

/// What an attempt's protocol log (`logs/attempt-N.events.jsonl`) tells about it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AttemptLog {
    /// The worker's pid, from its `started` line.
    pub pid: Option<u32>,
    /// How it ended, when it said so (`finished`, or an `error` line and its kind); `None` when
    /// the log stops without an ending (the worker was killed or still runs).
    pub outcome: Option<AttemptOutcome>,
    /// The message of its `error` line.
    pub message: Option<String>,
    /// Its last epoch line: `(consecutive successes, steps per second)`.
    pub last_epoch: Option<(f64, f64)>,
    /// When the log was last written (seconds since the epoch; 0 if unknown).
    pub modified: f64,
}

/// Read what attempt `n`'s log tells; lines that are not protocol are skipped.
pub fn read_attempt_log(run: &RunPaths, n: i64) -> AttemptLog {
    let mut log = AttemptLog::default();
    for path in [run.attempt_events(n), run.attempt_stderr(n)] {
        let modified = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
        let secs = modified.and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok()).map_or(0.0, |d| d.as_secs_f64());
        log.modified = log.modified.max(secs);
    }
    let text = std::fs::read_to_string(run.attempt_events(n)).unwrap_or_default();
    for event in text.lines().filter_map(|l| protocol::parse_line(l).ok()) {
        match event {
            WorkerEvent::Started { pid, .. } => log.pid = Some(pid),
            WorkerEvent::Epoch { consecutive_successes, steps_per_s, .. } => {
                log.last_epoch = Some((consecutive_successes, steps_per_s))
            }
            WorkerEvent::Finished { .. } => log.outcome = Some(AttemptOutcome::Finished),
            WorkerEvent::Error { message, kind } => {
                log.outcome = Some(match kind.as_str() {
                    "interrupted" => AttemptOutcome::Interrupted,
                    "bad_input" => AttemptOutcome::BadInput,
                    _ => AttemptOutcome::Crashed,
                });
                log.message = Some(message);
            }
            WorkerEvent::Checkpoint { .. } | WorkerEvent::Episode { .. } => {}
        }
    }
    log
}

/// Is process `pid` alive and a worker on run `run_id` (its command line has `--run-dir` and the
/// run's folder)? Reads `/proc`; elsewhere it answers no.
pub fn worker_alive(pid: u32, run_id: &str) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
        let line = String::from_utf8_lossy(&c);
        line.contains("--run-dir") && line.contains(run_id)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(dir: &Path) -> RunPaths {
        let p = RunPaths::new(&dir.join("runs/r1"));
        std::fs::create_dir_all(p.logs()).expect("mkdir");
        p
    }

    #[test]
    fn results_are_checked_against_their_folder() {
        let dir = tempfile::tempdir().expect("tmp");
        let r = run(dir.path());
        assert_eq!(read_result(&r), Ok(None));
        std::fs::write(r.result(), r#"{"schema_version": 1, "run_id": "r1", "sco"#).expect("write");
        let e = read_result(&r).unwrap_err();
        assert!(e.problem.contains("EOF") && e.path == r.result(), "{e}");
        assert!(e.to_string().starts_with(&format!("{} is damaged (", r.result().display())), "{e}");
        assert!(!e.other_version);
        std::fs::write(r.result(), r#"{"schema_version": 99, "run_id": "r1", "something": "new"}"#).expect("write");
        let e = read_result(&r).unwrap_err();
        assert!(
            e.other_version
                && e.to_string().contains("another version of tactile (schema_version 99; this build reads 1)"),
            "{e}"
        );
    }

    #[test]
    fn metrics_lines_must_be_objects() {
        let dir = tempfile::tempdir().expect("tmp");
        let r = run(dir.path());
        check_metrics(&r).expect("no file is fine");
        std::fs::write(r.metrics(), "{\"epoch\": 1}\n{\"epoch\": 2}\n{\"epo").expect("write");
        assert_eq!(check_metrics(&r).expect("a torn last line is what a killed writer leaves"), Some(3));
        std::fs::write(r.metrics(), "{\"epoch\": 1}\n{\"epo\n{\"epoch\": 3}\n").expect("write");
        assert_eq!(check_metrics(&r).unwrap_err().problem, "line 2 is not a JSON object");
    }

    #[test]
    fn attempt_logs_say_how_attempts_ended() {
        let dir = tempfile::tempdir().expect("tmp");
        let r = run(dir.path());
        let lines = [
            r#"{"v": 1, "event": "started", "run_id": "r1", "resumed_from_epoch": 0, "pid": 4242}"#,
            "not protocol",
            r#"{"v": 1, "event": "epoch", "epoch": 1, "env_steps": 16, "steps_per_s": 900.0, "consecutive_successes": 0.5, "episode_return": null}"#,
        ];
        std::fs::write(r.attempt_events(1), lines.join("\n")).expect("write");
        let log = read_attempt_log(&r, 1);
        assert_eq!((log.pid, log.outcome, log.last_epoch), (Some(4242), None, Some((0.5, 900.0))));
        let ended = format!(
            "{}\n{}",
            lines.join("\n"),
            r#"{"v": 1, "event": "error", "message": "unknown task key", "kind": "bad_input"}"#
        );
        std::fs::write(r.attempt_events(2), ended).expect("write");
        let log = read_attempt_log(&r, 2);
        assert_eq!((log.outcome, log.message.as_deref()), (Some(AttemptOutcome::BadInput), Some("unknown task key")));
        assert!(!worker_alive(std::process::id(), "r1"), "this test is not a worker");
    }
}
