//! The worker protocol: versioned JSON lines a worker prints on stdout, and its exit codes.
//!
//! Every line is one JSON object with `"v": PROTOCOL_VERSION` and an `"event"` tag. Nothing else
//! may appear on stdout; logs go to stderr.

use serde::{Deserialize, Serialize};

/// Version of the line format.
pub const PROTOCOL_VERSION: u32 = 1;

/// Exit code: the run finished and wrote `result.json`.
pub const EXIT_FINISHED: i32 = 0;
/// Exit code: bad input (spec, directory); retrying will not help.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code: stopped by SIGTERM/SIGINT after writing a checkpoint; resuming continues it.
pub const EXIT_INTERRUPTED: i32 = 3;

/// What a worker reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case", deny_unknown_fields)]
pub enum WorkerEvent {
    /// The worker read its spec and starts (or resumes) training.
    Started {
        /// Run id from the spec.
        run_id: String,
        /// Epoch it resumes after (0 for a fresh start).
        resumed_from_epoch: u64,
        /// Process id.
        pid: u32,
    },
    /// One epoch is done.
    Epoch {
        /// Epoch number, from 1.
        epoch: u64,
        /// Env steps so far.
        env_steps: u64,
        /// Env steps per second of this epoch, learning included.
        steps_per_s: f64,
        /// Consecutive successes (IsaacGymEnvs running average over finished episodes).
        consecutive_successes: f64,
        /// Mean episode return of episodes finished in this epoch, if any.
        episode_return: Option<f64>,
    },
    /// A checkpoint was written.
    Checkpoint {
        /// Epoch it holds.
        epoch: u64,
        /// Path relative to the run folder.
        path: String,
    },
    /// An evaluation episode was recorded.
    Episode {
        /// Epoch of the policy.
        epoch: u64,
        /// Path relative to the run folder.
        path: String,
        /// Consecutive successes in that episode.
        consecutive_successes: f64,
    },
    /// The run is complete; `result.json` is written.
    Finished {
        /// The run's score (see `result.json`).
        score: f64,
        /// Epochs trained.
        epochs: u64,
    },
    /// The worker gives up; it exits non-zero after this line.
    Error {
        /// What went wrong, and what to do about it.
        message: String,
        /// `bad_input`, `interrupted` or `crash`.
        kind: String,
    },
}

/// A line as it is written: the version beside the event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Line {
    /// [`PROTOCOL_VERSION`].
    pub v: u32,
    /// The event.
    #[serde(flatten)]
    pub event: WorkerEvent,
}

/// Why a line could not be understood.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineError {
    /// Not JSON or not a known event.
    #[error("unreadable worker line ({reason}): {line}")]
    Unreadable {
        /// The parser's message.
        reason: String,
        /// The line, truncated.
        line: String,
    },
    /// A protocol version this build does not speak.
    #[error(
        "worker speaks protocol v{0}, this orchestrator speaks v{PROTOCOL_VERSION}; rebuild the worker environment with `tactile setup`"
    )]
    Version(u32),
}

/// Parse one stdout line.
pub fn parse_line(line: &str) -> Result<WorkerEvent, LineError> {
    let value: serde_json::Value = serde_json::from_str(line).map_err(|e| unreadable(line, &e.to_string()))?;
    match value.get("v").and_then(serde_json::Value::as_u64) {
        Some(v) if v == u64::from(PROTOCOL_VERSION) => {}
        Some(v) => return Err(LineError::Version(u32::try_from(v).unwrap_or(u32::MAX))),
        None => return Err(unreadable(line, "no protocol version `v`")),
    }
    let line_obj: Line = serde_json::from_value(value).map_err(|e| unreadable(line, &e.to_string()))?;
    Ok(line_obj.event)
}

/// Encode an event as one line (no newline).
pub fn encode(event: &WorkerEvent) -> String {
    serde_json::to_string(&Line { v: PROTOCOL_VERSION, event: event.clone() }).unwrap_or_default()
}

fn unreadable(line: &str, reason: &str) -> LineError {
    let line: String = line.chars().take(200).collect();
    LineError::Unreadable { reason: reason.to_string(), line }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_round_trip() {
        let e = WorkerEvent::Epoch {
            epoch: 3,
            env_steps: 384,
            steps_per_s: 812.5,
            consecutive_successes: 0.25,
            episode_return: None,
        };
        assert_eq!(parse_line(&encode(&e)), Ok(e));
    }

    #[test]
    fn bad_lines_are_distinct_errors() {
        assert!(matches!(parse_line("hello"), Err(LineError::Unreadable { .. })));
        assert!(matches!(parse_line(r#"{"v":1,"event":"dance"}"#), Err(LineError::Unreadable { .. })));
        assert_eq!(parse_line(r#"{"v":9,"event":"finished"}"#), Err(LineError::Version(9)));
        assert!(matches!(
            parse_line(r#"{"v":1,"event":"finished","score":1.0,"epochs":2,"extra":1}"#),
            Err(LineError::Unreadable { .. })
        ));
    }
}
