//! Runs the runs of a sweep. [`worker`] starts and signals one worker process; [`local`] is the
//! local backend (a worker per core, retries, silence timeouts, clean stops); [`Observer`]
//! receives what happens so the CLI can draw progress without the runner knowing about terminals.
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod local;
pub mod slurm;
pub mod sys;
pub mod worker;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runner errors (a run's own failure is not an error: it is recorded and the sweep goes on).
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// The store failed.
    #[error(transparent)]
    Store(#[from] tactile_store::StoreError),
    /// The worker program could not be started at all.
    #[error("could not start the worker `{program}`: {source}")]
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

/// A stop request counter shared with a signal handler: 1 asks workers to checkpoint and stop,
/// 2 or more kills them.
#[derive(Debug, Clone, Default)]
pub struct StopSignal(Arc<AtomicUsize>);

impl StopSignal {
    /// Ask for a stop (called from the signal handler).
    pub fn request(&self) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }

    /// Stop requests so far.
    pub fn requests(&self) -> usize {
        self.0.load(Ordering::SeqCst)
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
    /// Called about five times a second so the observer can redraw.
    fn tick(&mut self, running: usize, queued: usize) {
        let _ = (running, queued);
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
    /// The sweep was stopped before the queue was empty.
    pub interrupted: bool,
}
