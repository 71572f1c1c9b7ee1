//! The values a plan gets for keys it leaves out, declared once: the parser fills them in and
//! the plan reference ([`super::reference::REFERENCE`]) shows them.

/// `sweep.results_dir`.
pub const RESULTS_DIR: &str = "results";
/// `sweep.backend`.
pub const BACKEND: &str = "local";
/// `sweep.jobs` (0: one worker per core).
pub const JOBS: i64 = 0;
/// `sweep.runs_per_gpu`.
pub const RUNS_PER_GPU: i64 = 1;
/// `sweep.seeds`.
pub const SEEDS: [u64; 1] = [0];
/// `sweep.max_attempts`.
pub const MAX_ATTEMPTS: i64 = 3;
/// `sweep.silence_timeout_s`.
pub const SILENCE_TIMEOUT_S: i64 = 900;
/// `sweep.tactile_slots` (0: as many as the largest configuration has regions).
pub const TACTILE_SLOTS: i64 = 0;
/// `config.baseline`.
pub const BASELINE: bool = false;
/// `slurm.cpus_per_task`.
pub const CPUS_PER_TASK: i64 = 1;
/// `slurm.array_throttle` (0: no limit).
pub const ARRAY_THROTTLE: i64 = 0;
/// `slurm.report_after`.
pub const REPORT_AFTER: bool = false;
/// `slurm.stop_before_limit_s`.
pub const STOP_BEFORE_LIMIT_S: i64 = 120;
/// `slurm.poll_s`.
pub const POLL_S: i64 = 10;

/// A default as the plan reference shows it: a TOML value.
pub(super) fn toml_value(v: impl serde::Serialize) -> String {
    toml::Value::try_from(v).map_or_else(|e| format!("({e})"), |v| v.to_string())
}
