//! One attempt of a run as either backend watches it: what its protocol lines say, and how it
//! ends. How an ending is recorded in the index, whether the run is retried or given up and
//! what the observer is told are written here once; a backend only says how its attempt ended.

use crate::{Observer, SweepEvent, SweepOutcome, worker};
use std::time::{Duration, Instant};
use tactile_core::protocol::{self, EXIT_BAD_INPUT, EXIT_INTERRUPTED, WorkerEvent};
use tactile_store::index::Index;
use tactile_store::{AttemptOutcome, RunPaths, RunStatus, Store, StoreError};

/// Bytes of a worker's stderr kept in the index when an attempt does not finish its run.
const STDERR_TAIL: u64 = 4000;

/// The index takes a run's progress at most this often (and at every checkpoint and at the
/// attempt's end): each write is a committed, synced transaction, and a worker reports every
/// epoch. The observer still hears every epoch.
pub const PROGRESS_EVERY: Duration = Duration::from_secs(10);

/// A progress report not yet in the index: epoch, env steps, consecutive successes, steps/s.
type Progress = (u64, u64, f64, f64);

/// An attempt being watched.
#[derive(Debug)]
pub(crate) struct Attempt {
    /// Run id.
    pub run_id: String,
    /// Attempt number.
    pub attempt: i64,
    /// Epochs of the run's budget.
    epochs: u64,
    /// The run's folder.
    pub run: RunPaths,
    /// The worker's last `error` line.
    error_message: Option<String>,
    /// The worker said `finished`.
    finished_seen: bool,
    /// When the index last took this attempt's progress.
    progress_written: Option<Instant>,
    /// The newest progress the index has not taken yet.
    progress_pending: Option<Progress>,
}

/// What happens to a run whose attempt stopped after a checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Then {
    /// The sweep is stopping: the run waits for the next `tactile run`.
    Wait,
    /// Stopped from outside (time limit, preemption, a signal): it runs again now.
    Resume,
    /// Cancelled by a user outside tactile: it waits, and the sweep ends as interrupted.
    Cancelled,
}

/// How an attempt that did not leave a valid `result.json` ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Ending {
    /// Stopped after a checkpoint; does not count against the run's attempts.
    Interrupted {
        /// For the index and the user.
        message: String,
        /// What becomes of the run.
        then: Then,
    },
    /// Failed: counts against the attempts (bad input gives up at once).
    Failed {
        /// How (crashed, timeout, bad input).
        kind: AttemptOutcome,
        /// Why.
        message: String,
    },
}

/// What the backend does with the run next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Next {
    /// Finished.
    Done,
    /// Run it again (unless the sweep is stopping).
    Retry,
    /// Leave it pending for a later `tactile run`.
    Wait,
    /// Marked failed.
    GaveUp,
}

impl Attempt {
    /// Attempt `attempt` of `run_id`, whose budget is `epochs`, in `run`.
    pub fn new(run_id: String, attempt: i64, epochs: u64, run: RunPaths) -> Attempt {
        Attempt {
            run_id,
            attempt,
            epochs,
            run,
            error_message: None,
            finished_seen: false,
            progress_written: None,
            progress_pending: None,
        }
    }

    /// Put the newest progress into the index now, if it has not taken it.
    fn flush_progress(&mut self, index: &Index) -> Result<(), StoreError> {
        if let Some((epoch, env_steps, cs, steps_per_s)) = self.progress_pending.take() {
            index.progress(&self.run_id, epoch, env_steps, cs, steps_per_s)?;
            self.progress_written = Some(Instant::now());
        }
        Ok(())
    }

    /// One protocol line of the worker: progress goes into the index, events to the observer,
    /// and what explains an ending is kept.
    pub fn line(&mut self, index: &Index, line: &str, observer: &mut dyn Observer) -> Result<(), StoreError> {
        let run_id = self.run_id.clone();
        match protocol::parse_line(line) {
            Ok(WorkerEvent::Started { resumed_from_epoch, .. }) => {
                observer.event(&SweepEvent::Started {
                    run_id,
                    attempt: self.attempt,
                    resumed_from_epoch: Some(resumed_from_epoch),
                });
            }
            Ok(WorkerEvent::Epoch { epoch, env_steps, steps_per_s, consecutive_successes, .. }) => {
                self.progress_pending = Some((epoch, env_steps, consecutive_successes, steps_per_s));
                if self.progress_written.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) || epoch >= self.epochs {
                    self.flush_progress(index)?;
                }
                observer.event(&SweepEvent::Progress {
                    run_id,
                    epoch,
                    epochs: self.epochs,
                    steps_per_s,
                    consecutive_successes,
                });
            }
            Ok(WorkerEvent::Finished { .. }) => {
                self.finished_seen = true;
                self.flush_progress(index)?;
            }
            Ok(WorkerEvent::Error { message, .. }) => self.error_message = Some(message),
            Ok(WorkerEvent::Checkpoint { .. }) => self.flush_progress(index)?,
            Ok(WorkerEvent::Episode { .. }) => {}
            Err(e) => observer.event(&SweepEvent::Warning { run_id, message: e.to_string() }),
        }
        Ok(())
    }

    /// `exit` with what explains it: the worker's error message, else the last line of its stderr.
    pub fn detail(&self, exit: &str) -> String {
        if let Some(m) = &self.error_message {
            return format!("{exit}: {m}");
        }
        let tail = self.stderr_tail();
        match tail.lines().rev().map(str::trim).find(|l| !l.is_empty()) {
            Some(last) => format!("{exit}: {last}"),
            None => exit.to_string(),
        }
    }

    /// How the attempt ended, from the worker's exit code alone (`None`: no code; `exit` says
    /// the code or its absence for messages); `interrupted` is what becomes of an interrupted run.
    pub fn ending_from_exit(&self, code: Option<i32>, exit: &str, interrupted: Then) -> Ending {
        match code {
            Some(EXIT_INTERRUPTED) => Ending::Interrupted { message: self.detail(exit), then: interrupted },
            Some(EXIT_BAD_INPUT) => Ending::Failed { kind: AttemptOutcome::BadInput, message: self.detail(exit) },
            _ if self.finished_seen && self.error_message.is_none() => Ending::Failed {
                kind: AttemptOutcome::Crashed,
                message: format!("{exit} after `finished` but without a valid result.json"),
            },
            Some(0) if self.error_message.is_none() => Ending::Failed {
                kind: AttemptOutcome::Crashed,
                message: self.detail(&format!(
                    "{exit} without a result.json: the worker stopped as if done but wrote no result (is \
                        TACTILE_WORKER a program that speaks the worker protocol, or did something in it call exit(0)?)"
                )),
            },
            _ => Ending::Failed { kind: AttemptOutcome::Crashed, message: self.detail(exit) },
        }
    }

    fn stderr_tail(&self) -> String {
        worker::tail(&self.run.attempt_stderr(self.attempt), STDERR_TAIL)
    }

    /// Record how the attempt ended. The run folder is the final word: a valid `result.json`
    /// finishes the run whatever `ending` says (it is only asked for when there is none). A
    /// failure is retried until the run has `max_attempts` failed attempts, bad input never.
    pub fn end(
        mut self,
        store: &Store,
        code: Option<i32>,
        ending: impl FnOnce(&Attempt) -> Ending,
        max_attempts: u32,
        outcome: &mut SweepOutcome,
        observer: &mut dyn Observer,
    ) -> Result<Next, StoreError> {
        let index = store.index();
        self.flush_progress(index)?;
        let run_id = self.run_id.clone();
        if let Some(result) = store.read_result(&run_id) {
            index.end_attempt(&run_id, self.attempt, AttemptOutcome::Finished, code, None, None)?;
            index.mark_done(&run_id, &result)?;
            outcome.finished += 1;
            observer.event(&SweepEvent::Finished { run_id, score: result.score });
            return Ok(Next::Done);
        }
        let ending = ending(&self);
        let tail = self.stderr_tail();
        match ending {
            Ending::Interrupted { message, then } => {
                index.end_attempt(
                    &run_id,
                    self.attempt,
                    AttemptOutcome::Interrupted,
                    code,
                    Some(&message),
                    Some(&tail),
                )?;
                match then {
                    Then::Wait => {
                        index.set_status(&run_id, RunStatus::Pending, None)?;
                        Ok(Next::Wait)
                    }
                    Then::Resume => {
                        index.set_status(&run_id, RunStatus::Pending, Some(&message))?;
                        observer.event(&SweepEvent::Retry { run_id, message });
                        Ok(Next::Retry)
                    }
                    Then::Cancelled => {
                        index.set_status(&run_id, RunStatus::Pending, Some(&message))?;
                        outcome.cancelled += 1;
                        observer.event(&SweepEvent::Warning { run_id, message });
                        Ok(Next::Wait)
                    }
                }
            }
            Ending::Failed { kind, message } => {
                index.end_attempt(&run_id, self.attempt, kind, code, Some(&message), Some(&tail))?;
                let failed_attempts = index.run(&run_id)?.map_or(0, |r| r.failed_attempts);
                let log = self.run.attempt_stderr(self.attempt);
                if kind == AttemptOutcome::BadInput || failed_attempts >= i64::from(max_attempts) {
                    let why = if kind == AttemptOutcome::BadInput {
                        message
                    } else {
                        format!(
                            "{message} (gave up after {failed_attempts} failed attempts; stderr in {})",
                            log.display()
                        )
                    };
                    index.set_status(&run_id, RunStatus::Failed, Some(&why))?;
                    // Beside the attempt's logs, so that an index rebuilt from the folders keeps the
                    // run failed instead of retrying it `max_attempts` more times.
                    let _ = std::fs::create_dir_all(self.run.logs())
                        .and_then(|_| std::fs::write(self.run.attempt_gave_up(self.attempt), &why));
                    outcome.failed += 1;
                    observer.event(&SweepEvent::Failed { run_id, message: why });
                    Ok(Next::GaveUp)
                } else {
                    index.set_status(&run_id, RunStatus::Pending, Some(&message))?;
                    observer.event(&SweepEvent::Retry {
                        run_id,
                        message: format!("{message} (stderr in {})", log.display()),
                    });
                    Ok(Next::Retry)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use tactile_core::Plan;

    /// What an observer was told, one line per event.
    #[derive(Default)]
    struct Said(Vec<String>);

    impl Observer for Said {
        fn event(&mut self, event: &SweepEvent) {
            self.0.push(match event {
                SweepEvent::Finished { .. } => "finished".into(),
                SweepEvent::Retry { message, .. } => format!("retry {message}"),
                SweepEvent::Failed { message, .. } => format!("failed {message}"),
                SweepEvent::Warning { message, .. } => format!("warning {message}"),
                other => format!("{other:?}"),
            });
        }
        fn note(&mut self, text: &str) {
            self.0.push(format!("note {text}"));
        }
    }

    /// A store with one run of a plan that allows `max_attempts` failed attempts.
    fn store() -> (tempfile::TempDir, Store, String) {
        let dir = tempfile::tempdir().unwrap();
        let mut store = Store::open(dir.path()).unwrap();
        let plan = Plan::parse(
            Path::new("p.toml"),
            "[sweep]\nname = \"unit\"\n[budget]\nepochs = 2\nnum_envs = \
            2\n[[object]]\nname = \"golf\"\n[[config]]\nregions = []\n",
        )
        .unwrap();
        let specs = plan.expand();
        store.apply_plan(&plan, &specs).unwrap();
        let id = specs[0].run_id.clone();
        (dir, store, id)
    }

    /// Start the run's next attempt and end it with `ending`.
    fn attempt_ending(
        store: &mut Store,
        id: &str,
        ending: Ending,
        outcome: &mut SweepOutcome,
        said: &mut Said,
    ) -> Next {
        let n = store.index().next_attempt(id).unwrap();
        store.index_mut().start_attempt(id, n, 1).unwrap();
        let a = Attempt::new(id.to_string(), n, 2, store.paths().run(id));
        a.end(store, Some(1), |_| ending, 2, outcome, said).unwrap()
    }

    fn crash() -> Ending {
        Ending::Failed { kind: AttemptOutcome::Crashed, message: "exit code 1: boom".into() }
    }

    #[test]
    fn progress_reaches_the_index_at_most_every_few_seconds_and_at_checkpoints_and_the_end() {
        let (_dir, mut store, id) = store();
        store.index_mut().start_attempt(&id, 1, 1).unwrap();
        let mut a = Attempt::new(id.clone(), 1, 100, store.paths().run(&id));
        let mut said = Said::default();
        let epoch = |n: u64| {
            protocol::encode(&WorkerEvent::Epoch {
                epoch: n,
                env_steps: n * 32,
                steps_per_s: 100.0,
                consecutive_successes: 0.5,
                episode_return: None,
            })
        };
        let done = |store: &Store| store.index().run(&id).unwrap().unwrap().epochs_done;
        for n in 1..=5 {
            a.line(store.index(), &epoch(n), &mut said).unwrap();
        }
        assert_eq!(done(&store), 1, "the first epoch is written, the next ones within {PROGRESS_EVERY:?} wait");
        assert_eq!(said.0.iter().filter(|l| l.starts_with("Progress")).count(), 5, "the observer hears every epoch");
        a.line(
            store.index(),
            &protocol::encode(&WorkerEvent::Checkpoint { epoch: 5, path: "checkpoints/epoch-00005.pt".into() }),
            &mut said,
        )
        .unwrap();
        assert_eq!(done(&store), 5, "a checkpoint writes the newest progress");
        a.line(store.index(), &epoch(6), &mut said).unwrap();
        assert_eq!(done(&store), 5);
        let mut outcome = SweepOutcome::default();
        a.end(&store, Some(1), |_| crash(), 2, &mut outcome, &mut said).unwrap();
        assert_eq!(done(&store), 6, "the attempt's end writes it");
    }

    #[test]
    fn a_failure_is_retried_until_the_limit_then_the_run_gives_up() {
        let (_dir, mut store, id) = store();
        let (mut outcome, mut said) = (SweepOutcome::default(), Said::default());
        assert_eq!(attempt_ending(&mut store, &id, crash(), &mut outcome, &mut said), Next::Retry);
        assert_eq!(store.index().run(&id).unwrap().unwrap().status, RunStatus::Pending);
        assert_eq!(attempt_ending(&mut store, &id, crash(), &mut outcome, &mut said), Next::GaveUp);
        let row = store.index().run(&id).unwrap().unwrap();
        assert_eq!((row.status, row.failed_attempts, outcome.failed), (RunStatus::Failed, 2, 1));
        assert!(row.error.unwrap().contains("gave up after 2 failed attempts; stderr in"));
        assert!(
            said.0[0].starts_with("retry exit code 1: boom (stderr in")
                && said.0[1].starts_with("failed exit code 1: boom (gave up"),
            "{:?}",
            said.0
        );
    }

    #[test]
    fn bad_input_gives_up_at_once_and_interruptions_do_not_count() {
        let (_dir, mut store, id) = store();
        let (mut outcome, mut said) = (SweepOutcome::default(), Said::default());
        let stopped = Ending::Interrupted { message: "exit code 3".into(), then: Then::Wait };
        assert_eq!(attempt_ending(&mut store, &id, stopped, &mut outcome, &mut said), Next::Wait);
        let row = store.index().run(&id).unwrap().unwrap();
        assert_eq!(
            (row.status, row.failed_attempts, row.error),
            (RunStatus::Pending, 0, None),
            "a stop on request says nothing"
        );
        let cancelled = Ending::Interrupted { message: "cancelled in Slurm".into(), then: Then::Cancelled };
        assert_eq!(attempt_ending(&mut store, &id, cancelled, &mut outcome, &mut said), Next::Wait);
        assert_eq!(outcome.cancelled, 1);
        let bad = Ending::Failed { kind: AttemptOutcome::BadInput, message: "exit code 2: unknown task key".into() };
        assert_eq!(attempt_ending(&mut store, &id, bad, &mut outcome, &mut said), Next::GaveUp);
        let row = store.index().run(&id).unwrap().unwrap();
        assert_eq!((row.status, row.error.as_deref()), (RunStatus::Failed, Some("exit code 2: unknown task key")));
        assert_eq!(said.0, ["warning cancelled in Slurm", "failed exit code 2: unknown task key"]);
    }

    #[test]
    fn a_valid_result_finishes_the_run_whatever_the_ending_says() {
        let (_dir, mut store, id) = store();
        let row = store.index().run(&id).unwrap().unwrap();
        let result = format!(
            r#"{{"schema_version": {}, "run_id": "{id}", "config": {{"id": "{}", "label": "{}", "regions": []}}, "object": "golf", "seed": 0, "epochs": 2,
                "env_steps": 64, "wall_s": 1.0, "score": 1.5, "smoothing_window": 50, "final_consecutive_successes": 1.5, "smoothed_final": 1.5,
                "auc_per_epoch": 1.5, "scene_hash": "h", "versions": {{"tactile": "", "mujoco": "", "torch": "", "learner": "", "python": ""}}}}"#,
            tactile_core::results::RESULT_SCHEMA_VERSION,
            row.config_id,
            row.label
        );
        std::fs::write(store.paths().run(&id).result(), result).unwrap();
        let (mut outcome, mut said) = (SweepOutcome::default(), Said::default());
        assert_eq!(attempt_ending(&mut store, &id, crash(), &mut outcome, &mut said), Next::Done);
        assert_eq!((store.index().run(&id).unwrap().unwrap().status, outcome.finished), (RunStatus::Done, 1));
    }

    #[test]
    fn exit_codes_and_protocol_lines_explain_an_ending() {
        let (_dir, store, id) = store();
        let mut a = Attempt::new(id, 1, 2, store.paths().run("x"));
        let mut said = Said::default();
        assert!(matches!(
            a.ending_from_exit(Some(3), "exit code 3", Then::Resume),
            Ending::Interrupted { then: Then::Resume, .. }
        ));
        assert_eq!(
            a.ending_from_exit(Some(1), "exit code 1", Then::Resume),
            Ending::Failed { kind: AttemptOutcome::Crashed, message: "exit code 1".into() }
        );
        a.line(store.index(), r#"{"v": 1, "event": "finished", "score": 1.0, "epochs": 2}"#, &mut said).unwrap();
        assert_eq!(
            a.ending_from_exit(Some(0), "exit code 0", Then::Resume),
            Ending::Failed {
                kind: AttemptOutcome::Crashed,
                message: "exit code 0 after `finished` but without a valid result.json".into()
            }
        );
        a.line(store.index(), "not json", &mut said).unwrap();
        assert!(said.0.last().unwrap().starts_with("warning unreadable worker line"), "{:?}", said.0);
    }
}
