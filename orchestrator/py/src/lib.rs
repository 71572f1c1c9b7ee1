//! `tactile._core`: the shared definitions of `tactile-core`, exposed to the Python worker.
//!
//! Everything crosses as JSON text or plain Python values, so the binding stays thin and the
//! Python side (`python_worker/src/tactile/core.py`) owns the typed wrappers and docstrings.
//! Errors become `ValueError` in exactly one place, [`value_error`].

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn value_error(message: String) -> PyErr {
    PyValueError::new_err(message)
}

fn json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_default()
}

/// The Python module.
#[pymodule]
mod _core {
    use super::*;
    use tactile_core::{config::TactileConfig, objects, plan, protocol, regions, results, spec};

    /// Version of the tactile crates this module was built from.
    #[pymodule_export]
    const VERSION: &str = env!("CARGO_PKG_VERSION");
    /// Worker protocol version.
    #[pymodule_export]
    const PROTOCOL_VERSION: u32 = protocol::PROTOCOL_VERSION;
    /// Exit code of a finished run.
    #[pymodule_export]
    const EXIT_FINISHED: i32 = protocol::EXIT_FINISHED;
    /// Exit code for bad input.
    #[pymodule_export]
    const EXIT_BAD_INPUT: i32 = protocol::EXIT_BAD_INPUT;
    /// Exit code after a checkpointed interruption.
    #[pymodule_export]
    const EXIT_INTERRUPTED: i32 = protocol::EXIT_INTERRUPTED;
    /// `spec.json` schema version.
    #[pymodule_export]
    const SPEC_SCHEMA_VERSION: u32 = spec::SPEC_SCHEMA_VERSION;
    /// `result.json` schema version.
    #[pymodule_export]
    const RESULT_SCHEMA_VERSION: u32 = results::RESULT_SCHEMA_VERSION;

    /// The 19 regions in catalog order, as a JSON list.
    #[pyfunction]
    fn regions_json() -> String {
        json(&regions::regions())
    }

    /// The object catalog, as a JSON list.
    #[pyfunction]
    fn objects_json() -> String {
        json(&objects::objects())
    }

    /// Hash of both catalogs, to check that the module matches the orchestrator.
    #[pyfunction]
    fn catalog_hash() -> String {
        tactile_core::hash::sha256_hex(format!("{}{}", regions::REGIONS_TOML, objects::OBJECTS_TOML).as_bytes())
    }

    /// Region or group names → region names in catalog order; raises `ValueError` for unknown names.
    #[pyfunction]
    fn resolve_regions(names: Vec<String>) -> PyResult<Vec<String>> {
        let mut idx = Vec::new();
        for n in &names {
            idx.extend(plan::resolve_region_name(n).map_err(value_error)?);
        }
        Ok(TactileConfig::from_indices(idx).names().into_iter().map(str::to_string).collect())
    }

    /// Canonical configuration id of a list of region names.
    #[pyfunction]
    fn config_id(names: Vec<String>) -> PyResult<String> {
        TactileConfig::from_names(names.iter().map(String::as_str))
            .map(TactileConfig::id)
            .map_err(|n| value_error(format!("unknown region `{n}`")))
    }

    /// Validate a `spec.json` text; returns its canonical JSON or raises `ValueError`.
    #[pyfunction]
    fn validate_spec(text: &str) -> PyResult<String> {
        spec::RunSpec::from_json(text).map(|s| json(&s)).map_err(value_error)
    }

    /// Validate a `result.json` text; returns its canonical JSON or raises `ValueError`.
    #[pyfunction]
    fn validate_result(text: &str) -> PyResult<String> {
        results::RunResult::from_json(text).map(|r| json(&r)).map_err(value_error)
    }

    /// Encode one worker event (a JSON object with an `event` tag) as a protocol line;
    /// raises `ValueError` if it is not a valid event.
    #[pyfunction]
    fn encode_event(event_json: &str) -> PyResult<String> {
        let event: protocol::WorkerEvent = serde_json::from_str(event_json).map_err(|e| value_error(format!("not a worker event: {e}")))?;
        Ok(protocol::encode(&event))
    }
}
