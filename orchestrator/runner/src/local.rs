//! The local backend: one worker process per slot, fed from an ordered queue, with retries,
//! silence timeouts and a clean stop on request.

use crate::worker::{self, Pipe, Worker, WorkerCommand};
use crate::{sys, Observer, RunnerError, StopSignal, SweepEvent, SweepOutcome};
use std::collections::{HashMap, VecDeque};
use std::io::Write;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tactile_core::protocol::{self, WorkerEvent, EXIT_BAD_INPUT, EXIT_INTERRUPTED};
use tactile_store::{AttemptOutcome, RunStatus, Store};

/// Settings of a local sweep.
#[derive(Debug, Clone)]
pub struct LocalOptions {
    /// Workers at once.
    pub jobs: usize,
    /// Attempts that may fail before a run is marked failed.
    pub max_attempts: u32,
    /// Kill a worker that says nothing for this long.
    pub silence_timeout: Duration,
    /// After SIGTERM, wait this long before SIGKILL.
    pub stop_grace: Duration,
    /// The worker command.
    pub command: WorkerCommand,
}

/// How long a worker killed for silence gets between SIGTERM and SIGKILL.
const SILENT_GRACE: Duration = Duration::from_secs(5);

struct Slot {
    run_id: String,
    attempt: i64,
    epochs: u64,
    worker: Worker,
    events: std::fs::File,
    error_message: Option<String>,
    finished_seen: bool,
}

/// Run `queue` (run ids, in order) to completion, or until a stop is requested.
pub fn run(store: &mut Store, queue: Vec<String>, options: &LocalOptions, observer: &mut dyn Observer, stop: &StopSignal) -> Result<SweepOutcome, RunnerError> {
    let mut queue: VecDeque<String> = queue.into();
    let (tx, rx) = mpsc::channel::<(usize, Pipe)>();
    let mut slots: HashMap<usize, Slot> = HashMap::new();
    let mut next_slot = 0usize;
    let mut outcome = SweepOutcome::default();
    let mut stop_level = 0usize;
    let mut last_tick = Instant::now();
    let mut freed_at: Option<Instant> = None;
    let jobs = options.jobs.max(1);

    loop {
        // Stop requests: first asks workers to checkpoint, second kills them.
        let requests = stop.requests();
        if requests > stop_level {
            stop_level = requests;
            observer.event(&SweepEvent::Stopping { forced: stop_level >= 2 });
            for s in slots.values_mut() {
                if stop_level >= 2 {
                    s.worker.kill();
                } else {
                    s.worker.request_stop();
                }
            }
        }

        // Start workers while there is room.
        while stop_level == 0 && slots.len() < jobs {
            let Some(run_id) = queue.pop_front() else { break };
            let paths = store.paths().run(&run_id);
            let Some(row) = store.index().run(&run_id)? else { continue };
            if row.status == RunStatus::Done {
                continue;
            }
            let attempt = store.index().next_attempt(&run_id)?;
            let slot = next_slot;
            next_slot += 1;
            let worker = Worker::spawn(&options.command, paths.root(), &paths.attempt_stderr(attempt), slot, tx.clone())?;
            if let Some(t) = freed_at.take() {
                outcome.handoffs.push(t.elapsed());
            }
            store.index_mut().start_attempt(&run_id, attempt, worker.pid)?;
            let events = std::fs::File::create(paths.attempt_events(attempt))
                .map_err(|e| RunnerError::Io { context: format!("creating {}", paths.attempt_events(attempt).display()), source: e })?;
            observer.event(&SweepEvent::Started { run_id: run_id.clone(), attempt, resumed_from_epoch: None });
            slots.insert(slot, Slot { run_id, attempt, epochs: row.epochs_total, worker, events, error_message: None, finished_seen: false });
        }

        if slots.is_empty() && (queue.is_empty() || stop_level > 0) {
            outcome.interrupted = stop_level > 0;
            break;
        }

        // Lines and exits from workers.
        let mut exited: Vec<(usize, Option<i32>)> = Vec::new();
        let first = rx.recv_timeout(Duration::from_millis(200)).ok();
        for (slot, msg) in first.into_iter().chain(std::iter::from_fn(|| rx.try_recv().ok())) {
            match msg {
                Pipe::Exited(code) => exited.push((slot, code)),
                Pipe::Line(line) => handle_line(store, &mut slots, slot, &line, observer)?,
            }
        }

        // Silence and stop escalation.
        let now = Instant::now();
        for s in slots.values_mut() {
            // A silent worker is probably stuck: it gets a short grace, not the checkpoint grace.
            let grace = if s.worker.timed_out { options.stop_grace.min(SILENT_GRACE) } else { options.stop_grace };
            if let Some(sent) = s.worker.stop_sent
                && now.duration_since(sent) > grace
            {
                s.worker.kill();
            }
            if s.worker.stop_sent.is_none() && now.duration_since(s.worker.last_heard) > options.silence_timeout {
                s.worker.timed_out = true;
                s.worker.request_stop();
            }
        }

        // Exits.
        for (id, code) in exited {
            let Some(s) = slots.remove(&id) else { continue };
            // Anything else left in the group (children of the worker) goes too.
            sys::signal_group(s.worker.pid, sys::SIGKILL);
            finish_attempt(store, s, code, options, stop_level > 0, &mut queue, &mut outcome, observer)?;
            freed_at = Some(Instant::now());
        }

        if last_tick.elapsed() > Duration::from_millis(200) {
            observer.tick(slots.len(), queue.len());
            last_tick = Instant::now();
        }
    }
    Ok(outcome)
}

fn handle_line(store: &mut Store, slots: &mut HashMap<usize, Slot>, slot: usize, line: &str, observer: &mut dyn Observer) -> Result<(), RunnerError> {
    let Some(s) = slots.get_mut(&slot) else { return Ok(()) };
    s.worker.last_heard = Instant::now();
    let _ = writeln!(s.events, "{line}");
    match protocol::parse_line(line) {
        Ok(WorkerEvent::Started { resumed_from_epoch, .. }) => {
            observer.event(&SweepEvent::Started { run_id: s.run_id.clone(), attempt: s.attempt, resumed_from_epoch: Some(resumed_from_epoch) });
        }
        Ok(WorkerEvent::Epoch { epoch, env_steps, steps_per_s, consecutive_successes, .. }) => {
            store.index().progress(&s.run_id, epoch, env_steps, consecutive_successes, steps_per_s)?;
            observer.event(&SweepEvent::Progress { run_id: s.run_id.clone(), epoch, epochs: s.epochs, steps_per_s, consecutive_successes });
        }
        Ok(WorkerEvent::Finished { .. }) => s.finished_seen = true,
        Ok(WorkerEvent::Error { message, .. }) => s.error_message = Some(message),
        Ok(WorkerEvent::Checkpoint { .. } | WorkerEvent::Episode { .. }) => {}
        Err(e) => observer.event(&SweepEvent::Warning { run_id: s.run_id.clone(), message: e.to_string() }),
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn finish_attempt(
    store: &mut Store,
    s: Slot,
    code: Option<i32>,
    options: &LocalOptions,
    stopping: bool,
    queue: &mut VecDeque<String>,
    outcome: &mut SweepOutcome,
    observer: &mut dyn Observer,
) -> Result<(), RunnerError> {
    let paths = store.paths().run(&s.run_id);
    let stderr_tail = worker::tail(&paths.attempt_stderr(s.attempt), 4000);
    let index = store.index();
    // The run folder is the final word: a valid result.json means done, whatever the exit said.
    if let Some(result) = store.read_result(&s.run_id) {
        index.end_attempt(&s.run_id, s.attempt, AttemptOutcome::Finished, code, None, None)?;
        index.mark_done(&s.run_id, &result)?;
        outcome.finished += 1;
        observer.event(&SweepEvent::Finished { run_id: s.run_id, score: result.score });
        return Ok(());
    }
    let kind = if s.worker.timed_out {
        AttemptOutcome::Timeout
    } else {
        match code {
            Some(EXIT_INTERRUPTED) => AttemptOutcome::Interrupted,
            Some(EXIT_BAD_INPUT) => AttemptOutcome::BadInput,
            _ => AttemptOutcome::Crashed,
        }
    };
    let exit = match code {
        Some(c) => format!("exit code {c}"),
        None => "killed by a signal".to_string(),
    };
    let message = match (kind, &s.error_message) {
        (AttemptOutcome::Timeout, _) => format!("no output for {} s; killed", options.silence_timeout.as_secs()),
        (_, Some(m)) => format!("{exit}: {m}"),
        (AttemptOutcome::Crashed, None) if s.finished_seen => format!("{exit} after `finished` but without a valid result.json"),
        (_, None) => {
            let last = stderr_tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim().to_string();
            if last.is_empty() { exit } else { format!("{exit}: {last}") }
        }
    };
    index.end_attempt(&s.run_id, s.attempt, kind, code, Some(&message), Some(&stderr_tail))?;
    let failed_attempts = index.run(&s.run_id)?.map_or(0, |r| r.failed_attempts);
    let log = paths.attempt_stderr(s.attempt);
    if kind == AttemptOutcome::Interrupted && stopping {
        index.set_status(&s.run_id, RunStatus::Pending, None)?;
    } else if kind == AttemptOutcome::BadInput || failed_attempts >= i64::from(options.max_attempts) {
        let why = if kind == AttemptOutcome::BadInput {
            message.clone()
        } else {
            format!("{message} (gave up after {failed_attempts} failed attempts; stderr in {})", log.display())
        };
        index.set_status(&s.run_id, RunStatus::Failed, Some(&why))?;
        outcome.failed += 1;
        observer.event(&SweepEvent::Failed { run_id: s.run_id, message: why });
    } else {
        index.set_status(&s.run_id, RunStatus::Pending, Some(&message))?;
        observer.event(&SweepEvent::Retry { run_id: s.run_id.clone(), message: format!("{message} (stderr in {})", log.display()) });
        if !stopping {
            queue.push_back(s.run_id);
        }
    }
    Ok(())
}
