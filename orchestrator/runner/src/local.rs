//! The local backend: one worker process per slot, fed from an ordered queue, with silence
//! timeouts and a clean stop on request. How an attempt ends is the `attempt` module's.
//!
//! While workers run the orchestrator sleeps: it wakes when a worker writes a line or exits, when
//! a stop is requested, at the earliest deadline (a worker's silence timeout, the end of a stop's
//! grace), and as often as the observer asks to redraw; so its CPU time per run does not grow
//! with the run's length.

use crate::attempt::{Attempt, Ending, Next, Then};
use crate::worker::{Pipe, Worker, WorkerCommand};
use crate::{Backend, Observer, RunnerError, StopSignal, SweepEvent, SweepOutcome, sys};
use std::collections::{HashMap, VecDeque};
use std::io::Write;
use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tactile_core::spec::RunSpec;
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
    /// GPUs handed to the workers (empty: none are assigned, the workers see what the
    /// orchestrator sees).
    pub gpus: GpuShare,
}

/// GPUs shared by the workers of a sweep whose runs train on `task.device = "cuda"`: each worker
/// gets one GPU in `CUDA_VISIBLE_DEVICES`, and a GPU takes at most `runs_per_gpu` workers at once.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct GpuShare {
    /// The GPU ids as `CUDA_VISIBLE_DEVICES` names them (indices or UUIDs).
    pub ids: Vec<String>,
    /// Workers per GPU at once.
    pub runs_per_gpu: usize,
}

impl GpuShare {
    /// Workers the GPUs take at once (0 when no GPUs are assigned).
    pub fn capacity(&self) -> usize {
        self.ids.len() * self.runs_per_gpu.max(1)
    }
}

/// Which GPU each running worker holds.
#[derive(Debug)]
struct GpuSlots {
    share: GpuShare,
    used: Vec<usize>,
}

impl GpuSlots {
    fn new(share: GpuShare) -> GpuSlots {
        let used = vec![0; share.ids.len()];
        GpuSlots { share, used }
    }

    /// The least-used GPU with room, taken; `None` when all are full.
    fn take(&mut self) -> Option<usize> {
        let k = (0..self.used.len())
            .filter(|&k| self.used[k] < self.share.runs_per_gpu.max(1))
            .min_by_key(|&k| self.used[k])?;
        self.used[k] += 1;
        Some(k)
    }

    fn give(&mut self, k: usize) {
        self.used[k] = self.used[k].saturating_sub(1);
    }
}

/// How long a worker killed for silence gets between SIGTERM and SIGKILL.
const SILENT_GRACE: Duration = Duration::from_secs(5);

/// How long to wait for the workers of a killed orchestrator to checkpoint and exit.
const ORPHAN_WAIT: Duration = Duration::from_secs(120);

/// The local backend.
#[derive(Debug, Clone)]
pub struct LocalBackend {
    options: LocalOptions,
}

impl LocalBackend {
    /// A backend that runs workers on this machine.
    pub fn new(options: LocalOptions) -> LocalBackend {
        LocalBackend { options }
    }
}

impl Backend for LocalBackend {
    fn label(&self) -> &'static str {
        ""
    }

    fn parallelism(&self) -> usize {
        self.options.jobs.max(1)
    }

    fn open(&mut self, store: &mut Store, observer: &mut dyn Observer) -> Result<(), RunnerError> {
        if !store.index().slurm_open_tasks()?.is_empty() {
            return Err(RunnerError::Refused(format!(
                "{} has runs queued or running in Slurm from an earlier `backend = \"slurm\"` sweep; `tactile cancel \
                    {0}` first, or keep the plan's backend at \"slurm\"",
                store.paths().root().display()
            )));
        }
        wait_for_orphans(store, observer)?;
        store.reconcile()?;
        Ok(())
    }

    fn run(
        &mut self,
        store: &mut Store,
        queue: Vec<String>,
        observer: &mut dyn Observer,
        stop: &StopSignal,
    ) -> Result<SweepOutcome, RunnerError> {
        run(store, queue, &self.options, observer, stop)
    }

    fn resume_hint(&self, _stopped: bool, _plan: &Path, _store: &Path) -> String {
        "stopped; run the same command again to resume".to_string()
    }

    fn dry_run(
        &self,
        _store_root: &Path,
        _sweep: &str,
        _specs: &[RunSpec],
        _retry_failed: bool,
        _observer: &mut dyn Observer,
    ) -> Result<String, RunnerError> {
        Err(RunnerError::Refused(
            "--dry-run prints the sbatch scripts of the Slurm backend, and this plan runs locally (backend = \
                \"local\"); `tactile plan check` lists its runs"
                .into(),
        ))
    }
}

/// Workers of a killed orchestrator get SIGTERM and write a checkpoint; wait for them before
/// starting anything on their runs, and kill those still there after [`ORPHAN_WAIT`].
fn wait_for_orphans(store: &Store, observer: &mut dyn Observer) -> Result<(), RunnerError> {
    let pids = store.index().open_attempt_pids()?;
    let deadline = Instant::now() + ORPHAN_WAIT;
    let alive = |pids: &[u32]| pids.iter().copied().filter(|p| sys::alive(*p) && is_worker(*p)).collect::<Vec<_>>();
    let mut left = alive(&pids);
    if !left.is_empty() {
        observer
            .note(&format!("waiting for {} worker(s) of an earlier orchestrator to checkpoint and exit", left.len()));
    }
    while !left.is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(200));
        left = alive(&left);
    }
    for p in left {
        sys::signal_group(p, sys::SIGKILL);
    }
    Ok(())
}

/// Is `pid` a worker (its command line has `--run-dir`) rather than a reused pid?
fn is_worker(pid: u32) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| String::from_utf8_lossy(&c).contains("--run-dir"))
}

/// How long `worker`, asked to stop, gets before it is killed. A silent worker is probably
/// stuck: it gets a short grace, not the checkpoint grace.
fn grace(options: &LocalOptions, worker: &Worker) -> Duration {
    if worker.timed_out { options.stop_grace.min(SILENT_GRACE) } else { options.stop_grace }
}

/// What wakes a sleeping local sweep.
enum Wake {
    /// A worker's line or exit.
    Worker(usize, Pipe),
    /// A stop was requested.
    Stop,
}

/// A worker on an attempt.
struct Slot {
    attempt: Attempt,
    worker: Worker,
    events: std::fs::File,
    /// The GPU (index into the share) the worker holds.
    gpu: Option<usize>,
}

/// The state of a local sweep.
struct Sweep<'a> {
    options: &'a LocalOptions,
    queue: VecDeque<String>,
    slots: HashMap<usize, Slot>,
    gpus: GpuSlots,
    next_slot: usize,
    tx: mpsc::Sender<Wake>,
    outcome: SweepOutcome,
    stop_level: usize,
    freed_at: Option<Instant>,
}

/// Run `queue` (run ids, in order) to completion, or until a stop is requested.
pub fn run(
    store: &mut Store,
    queue: Vec<String>,
    options: &LocalOptions,
    observer: &mut dyn Observer,
    stop: &StopSignal,
) -> Result<SweepOutcome, RunnerError> {
    let (tx, rx) = mpsc::channel::<Wake>();
    let wake = tx.clone();
    stop.on_request(move || {
        let _ = wake.send(Wake::Stop);
    });
    let mut sweep = Sweep {
        options,
        queue: queue.into(),
        slots: HashMap::new(),
        gpus: GpuSlots::new(options.gpus.clone()),
        next_slot: 0,
        tx,
        outcome: SweepOutcome::default(),
        stop_level: 0,
        freed_at: None,
    };
    let tick_every = observer.tick_every();
    let mut next_tick = tick_every.map(|d| Instant::now() + d);
    loop {
        sweep.stop_requests(stop.requests(), observer);
        sweep.start_workers(store, observer)?;
        if sweep.slots.is_empty() && (sweep.queue.is_empty() || sweep.stop_level > 0) {
            sweep.outcome.interrupted = sweep.stop_level > 0;
            break;
        }

        // Sleep until something happens, then take everything that did.
        let until = sweep.next_deadline().into_iter().chain(next_tick).min();
        let first = match until {
            Some(t) => rx.recv_timeout(t.saturating_duration_since(Instant::now())).ok(),
            None => rx.recv().ok(),
        };
        let mut exited: Vec<(usize, Option<i32>)> = Vec::new();
        for wake in first.into_iter().chain(std::iter::from_fn(|| rx.try_recv().ok())) {
            match wake {
                Wake::Worker(slot, Pipe::Exited(code)) => exited.push((slot, code)),
                Wake::Worker(slot, Pipe::Line(line)) => sweep.line(store, slot, &line, observer)?,
                // Read at the top of the loop.
                Wake::Stop => {}
            }
        }
        sweep.escalate();
        for (slot, code) in exited {
            sweep.exited(store, slot, code, observer)?;
        }

        if let (Some(every), Some(t)) = (tick_every, next_tick)
            && Instant::now() >= t
        {
            observer.tick(sweep.slots.len(), sweep.queue.len());
            next_tick = Some(Instant::now() + every);
        }
    }
    Ok(sweep.outcome)
}

impl Sweep<'_> {
    /// Stop requests: the first asks workers to checkpoint, the second kills them.
    fn stop_requests(&mut self, requests: usize, observer: &mut dyn Observer) {
        if requests <= self.stop_level {
            return;
        }
        self.stop_level = requests;
        observer.event(&SweepEvent::Stopping { forced: self.stop_level >= 2 });
        for s in self.slots.values_mut() {
            if self.stop_level >= 2 {
                s.worker.kill();
            } else {
                s.worker.request_stop();
            }
        }
    }

    /// Start workers while there is room.
    fn start_workers(&mut self, store: &mut Store, observer: &mut dyn Observer) -> Result<(), RunnerError> {
        let gpu_limit = if self.options.gpus.ids.is_empty() { usize::MAX } else { self.options.gpus.capacity() };
        while self.stop_level == 0 && self.slots.len() < self.options.jobs.max(1).min(gpu_limit) {
            let Some(run_id) = self.queue.pop_front() else { break };
            let paths = store.paths().run(&run_id);
            let Some(row) = store.index().run(&run_id)? else { continue };
            if row.status == RunStatus::Done {
                continue;
            }
            // One more than any attempt the index or the run's logs know: no log is overwritten.
            let attempt = store.index().next_attempt(&run_id)?.max(paths.logged_attempts().last().map_or(1, |n| n + 1));
            let slot = self.next_slot;
            self.next_slot += 1;
            let tx = self.tx.clone();
            let send = move |pipe| {
                let _ = tx.send(Wake::Worker(slot, pipe));
            };
            let gpu = if self.options.gpus.ids.is_empty() { None } else { self.gpus.take() };
            let mut command = self.options.command.clone();
            if let Some(k) = gpu {
                command.env.push(("CUDA_VISIBLE_DEVICES".into(), self.options.gpus.ids[k].clone()));
            }
            let worker = match Worker::spawn(&command, paths.root(), &paths.attempt_stderr(attempt), send) {
                Ok(w) => w,
                Err(e) => {
                    if let Some(k) = gpu {
                        self.gpus.give(k);
                    }
                    return Err(e);
                }
            };
            if let Some(t) = self.freed_at.take() {
                self.outcome.handoffs.push(t.elapsed());
            }
            store.index_mut().start_attempt(&run_id, attempt, worker.pid)?;
            let events = std::fs::File::create(paths.attempt_events(attempt)).map_err(|e| RunnerError::Io {
                context: format!("creating {}", paths.attempt_events(attempt).display()),
                source: e,
            })?;
            observer.event(&SweepEvent::Started { run_id: run_id.clone(), attempt, resumed_from_epoch: None });
            self.slots.insert(
                slot,
                Slot { attempt: Attempt::new(run_id, attempt, row.epochs_total, paths), worker, events, gpu },
            );
        }
        Ok(())
    }

    /// A stdout line of the worker in `slot`: kept in the attempt's events file, then read.
    fn line(&mut self, store: &Store, slot: usize, line: &str, observer: &mut dyn Observer) -> Result<(), RunnerError> {
        let Some(s) = self.slots.get_mut(&slot) else { return Ok(()) };
        s.worker.last_heard = Instant::now();
        let _ = writeln!(s.events, "{line}");
        s.attempt.line(store.index(), line, observer)?;
        Ok(())
    }

    /// Silence and stop escalation: a silent worker is asked to stop, one that does not stop
    /// within its grace is killed.
    fn escalate(&mut self) {
        let now = Instant::now();
        let options = self.options;
        for s in self.slots.values_mut() {
            if let Some(sent) = s.worker.stop_sent
                && now >= sent + grace(options, &s.worker)
            {
                s.worker.kill();
            }
            if s.worker.stop_sent.is_none() && now >= s.worker.last_heard + options.silence_timeout {
                s.worker.timed_out = true;
                s.worker.request_stop();
            }
        }
    }

    /// The earliest moment [`Sweep::escalate`] has something to do: a worker's silence timeout,
    /// or the end of the grace of one asked to stop (a killed worker's exit wakes the sweep).
    fn next_deadline(&self) -> Option<Instant> {
        self.slots
            .values()
            .filter(|s| !s.worker.killed)
            .map(|s| match s.worker.stop_sent {
                Some(sent) => sent + grace(self.options, &s.worker),
                None => s.worker.last_heard + self.options.silence_timeout,
            })
            .min()
    }

    /// The worker in `slot` exited with `code`: end its attempt.
    fn exited(
        &mut self,
        store: &Store,
        slot: usize,
        code: Option<i32>,
        observer: &mut dyn Observer,
    ) -> Result<(), RunnerError> {
        let Some(s) = self.slots.remove(&slot) else { return Ok(()) };
        if let Some(k) = s.gpu {
            self.gpus.give(k);
        }
        // Anything else left in the group (children of the worker) goes too.
        sys::signal_group(s.worker.pid, sys::SIGKILL);
        let stopping = self.stop_level > 0;
        let (silence, timed_out) = (self.options.silence_timeout, s.worker.timed_out);
        let ending = |a: &Attempt| {
            if timed_out {
                return Ending::Failed {
                    kind: AttemptOutcome::Timeout,
                    message: format!("no output for {} s; killed", silence.as_secs()),
                };
            }
            let exit = code.map_or_else(|| "killed by a signal".to_string(), |c| format!("exit code {c}"));
            a.ending_from_exit(code, &exit, if stopping { Then::Wait } else { Then::Resume })
        };
        let run_id = s.attempt.run_id.clone();
        let next = s.attempt.end(store, code, ending, self.options.max_attempts, &mut self.outcome, observer)?;
        if next == Next::Retry && !stopping {
            self.queue.push_back(run_id);
        }
        self.freed_at = Some(Instant::now());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::{GpuShare, GpuSlots};

    #[test]
    fn workers_spread_over_the_gpus_and_never_exceed_the_share() {
        let share = GpuShare { ids: vec!["0".into(), "1".into()], runs_per_gpu: 2 };
        assert_eq!(share.capacity(), 4);
        let mut g = GpuSlots::new(share);
        let taken: Vec<usize> = (0..4).filter_map(|_| g.take()).collect();
        assert_eq!(taken, [0, 1, 0, 1]);
        assert_eq!(g.take(), None);
        g.give(1);
        assert_eq!(g.take(), Some(1));
        assert_eq!(g.take(), None);
    }
}
