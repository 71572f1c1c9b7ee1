//! Runs the runs of a sweep. A [`Backend`] is where they run: [`local`] (a worker process per
//! core, silence timeouts, clean stops) or [`slurm`] (job arrays on a cluster). Both watch each
//! attempt the same way and end it the same way (`attempt`: recorded in the index, retried or
//! given up); [`worker`] starts and signals one worker process; [`Observer`] receives what
//! happens so the CLI can draw progress without the runner knowing about terminals.
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod attempt;
pub mod local;
pub mod slurm;
pub mod sys;
pub mod worker;

pub use attempt::PROGRESS_EVERY;
pub use local::{GpuShare, LocalBackend, LocalOptions};
pub use slurm::{SlurmBackend, SlurmOptions};

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use tactile_core::spec::RunSpec;
use tactile_store::Store;

/// Runner errors (a run's own failure is not an error: it is recorded and the sweep goes on).
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// The store failed.
    #[error(transparent)]
    Store(#[from] tactile_store::StoreError),
    /// The Slurm backend failed.
    #[error(transparent)]
    Slurm(#[from] slurm::SlurmError),
    /// The store cannot be run by this backend as it is (what to do is in the message).
    #[error("{0}")]
    Refused(String),
    /// The worker program could not be started at all.
    #[error(
        "could not start the worker `{program}`: {source}; check the program exists and is executable \
            (`TACTILE_WORKER`, or `tactile setup` for the worker environment)"
    )]
    Spawn {
        /// The program.
        program: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Another I/O failure (logs, pipes).
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The cause.
        source: std::io::Error,
    },
}

impl RunnerError {
    /// Is this the user's to fix (a missing program, a refused submission, a store held by
    /// the other backend) rather than a failure of the machine?
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            RunnerError::Refused(_)
                | RunnerError::Slurm(slurm::SlurmError::NotFound { .. } | slurm::SlurmError::Rejected { .. })
        ) || matches!(self, RunnerError::Spawn { source, .. } if matches!(source.kind(), std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied))
    }
}

/// Where the runs of a sweep run. `tactile run` picks one from the plan and drives it the same
/// way whichever it is.
pub trait Backend {
    /// Added to the sweep's first line (`, Slurm backend`); empty for the local backend.
    fn label(&self) -> &'static str;

    /// How many runs it runs at once at most (the local backend's jobs, the Slurm array throttle;
    /// `usize::MAX` when the cluster decides), for the ETA.
    fn parallelism(&self) -> usize;

    /// Make an open store ready for this backend before the plan goes in (the local backend
    /// waits for workers of a killed orchestrator and brings the index in line with the run
    /// folders; the Slurm backend checks that Slurm's tools are there).
    fn open(&mut self, store: &mut Store, observer: &mut dyn Observer) -> Result<(), RunnerError>;

    /// Run `queue` (run ids, in order) until every run is done or failed, or a stop is requested.
    fn run(
        &mut self,
        store: &mut Store,
        queue: Vec<String>,
        observer: &mut dyn Observer,
        stop: &StopSignal,
    ) -> Result<SweepOutcome, RunnerError>;

    /// What to tell the user after an interrupted sweep of `plan` in `store` (`stopped`: by
    /// the user's Ctrl-C).
    fn resume_hint(&self, stopped: bool, plan: &Path, store: &Path) -> String;

    /// `tactile run --dry-run`: what this backend would submit for the runs `specs` of sweep
    /// `sweep`, from the state of the store at `store_root` if there is one; writes nothing.
    /// `retry_failed` counts runs that failed earlier in. Notes go to `observer`.
    fn dry_run(
        &self,
        store_root: &Path,
        sweep: &str,
        specs: &[RunSpec],
        retry_failed: bool,
        observer: &mut dyn Observer,
    ) -> Result<String, RunnerError>;
}

/// A stop request counter shared with a signal handler: 1 asks workers to checkpoint and stop,
/// 2 or more kills them. A running sweep sleeps until something happens, so a request also
/// calls the waker it set ([`StopSignal::on_request`]).
#[derive(Clone, Default)]
pub struct StopSignal(Arc<StopInner>);

/// A function called on every stop request.
type Waker = Box<dyn Fn() + Send>;

#[derive(Default)]
struct StopInner {
    requests: AtomicUsize,
    waker: Mutex<Option<Waker>>,
}

impl std::fmt::Debug for StopSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StopSignal").field("requests", &self.requests()).finish()
    }
}

impl StopSignal {
    /// Ask for a stop (called from the signal handler's thread), and wake the sweep.
    pub fn request(&self) {
        self.0.requests.fetch_add(1, Ordering::SeqCst);
        if let Ok(waker) = self.0.waker.lock()
            && let Some(wake) = waker.as_ref()
        {
            wake();
        }
    }

    /// Stop requests so far.
    pub fn requests(&self) -> usize {
        self.0.requests.load(Ordering::SeqCst)
    }

    /// Call `wake` on every request from now on, instead of the waker set before (one sweep
    /// runs at a time).
    pub fn on_request(&self, wake: impl Fn() + Send + 'static) {
        if let Ok(mut waker) = self.0.waker.lock() {
            *waker = Some(Box::new(wake));
        }
    }
}

/// What the runner reports while a sweep runs.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepEvent {
    /// A worker started on a run.
    Started {
        /// Run id.
        run_id: String,
        /// Attempt number.
        attempt: i64,
        /// Epoch it resumes after, once the worker said so.
        resumed_from_epoch: Option<u64>,
    },
    /// An epoch report.
    Progress {
        /// Run id.
        run_id: String,
        /// Epoch.
        epoch: u64,
        /// Epochs of the budget.
        epochs: u64,
        /// Env steps per second.
        steps_per_s: f64,
        /// Consecutive successes.
        consecutive_successes: f64,
    },
    /// A run is done.
    Finished {
        /// Run id.
        run_id: String,
        /// Its score.
        score: f64,
    },
    /// An attempt failed and the run goes back into the queue.
    Retry {
        /// Run id.
        run_id: String,
        /// Why.
        message: String,
    },
    /// A run gave up.
    Failed {
        /// Run id.
        run_id: String,
        /// Why.
        message: String,
    },
    /// A worker said something outside the protocol (kept in the attempt's log).
    Warning {
        /// Run id.
        run_id: String,
        /// What.
        message: String,
    },
    /// Stopping: workers were asked to checkpoint and exit.
    Stopping {
        /// True on the second request: workers are killed.
        forced: bool,
    },
}

/// Receives sweep events.
pub trait Observer {
    /// Called on the runner's thread for every event.
    fn event(&mut self, event: &SweepEvent);
    /// A line for the user about what the backend does beyond the runs' own events
    /// (submissions, reattachment, waiting for workers).
    fn note(&mut self, text: &str);
    /// Called about once per [`Observer::tick_every`] while the sweep runs, so the observer can
    /// redraw.
    fn tick(&mut self, running: usize, queued: usize) {
        let _ = (running, queued);
    }
    /// How often the observer wants [`Observer::tick`]; `None` (the default) for never, so a
    /// waiting orchestrator sleeps until a worker speaks or exits, a stop is requested or a
    /// deadline (a silence timeout, a stop's grace) comes.
    fn tick_every(&self) -> Option<std::time::Duration> {
        None
    }
}

/// How a sweep ended.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SweepOutcome {
    /// Time from a worker's exit to the start of the next one, for each such hand-off.
    pub handoffs: Vec<std::time::Duration>,
    /// Runs finished by this invocation.
    pub finished: usize,
    /// Runs that gave up.
    pub failed: usize,
    /// Runs cancelled outside tactile while the sweep ran (they wait for the next `tactile run`).
    pub cancelled: usize,
    /// The sweep was stopped before the queue was empty.
    pub interrupted: bool,
}
