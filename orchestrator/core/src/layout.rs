//! The layout of a run folder: the names of the files the orchestrator and the worker share.
//! The store's `RunPaths` and the worker's `RunPaths` both read them from here.

/// The run spec, written by the orchestrator.
pub const SPEC: &str = "spec.json";
/// The outcome of a finished run, written by the worker last.
pub const RESULT: &str = "result.json";
/// Per-epoch metrics (JSON lines).
pub const METRICS: &str = "metrics.jsonl";
/// Checkpoints.
pub const CHECKPOINTS: &str = "checkpoints";
/// Recorded evaluation episodes (MCAP).
pub const EPISODES: &str = "episodes";
/// Evaluation summaries (JSON lines).
pub const EVALS: &str = "eval.jsonl";
/// The compiled scene (MJCF).
pub const SCENE: &str = "scene.xml";
/// Per-attempt logs of the orchestrator.
pub const LOGS: &str = "logs";

/// Every name, by role.
pub const RUN_FILES: [(&str, &str); 8] = [
    ("spec", SPEC),
    ("result", RESULT),
    ("metrics", METRICS),
    ("checkpoints", CHECKPOINTS),
    ("episodes", EPISODES),
    ("evals", EVALS),
    ("scene", SCENE),
    ("logs", LOGS),
];
