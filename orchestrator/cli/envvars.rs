//! Every environment variable `tactile` reads, in one place (also listed in the README).

/// Project root (holds `python_worker/`, `mjcf/`); default: where this binary was built from.
pub const ROOT: &str = "TACTILE_ROOT";
/// Worker virtual environment; default `<root>/.tactile/venv`.
pub const VENV: &str = "TACTILE_VENV";
/// Python used to create the environment; default `python3.11`, then `python3`, on the PATH.
pub const PYTHON: &str = "TACTILE_PYTHON";
/// Replace the worker command (whitespace-separated; `--run-dir DIR` is appended). Used by the
/// tests' fault-injection worker; with it set, `tactile run` does not set up Python.
pub const WORKER: &str = "TACTILE_WORKER";

/// The value of `name`, if set and not empty.
pub fn get(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.trim().is_empty())
}
