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
    use tactile_analysis::{curve, importance as imp, report as rep, scores_csv, sweep};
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

    /// The names of a run folder's files, by role (`spec`, `result`, `metrics`, ...).
    #[pyfunction]
    fn run_layout() -> std::collections::BTreeMap<&'static str, &'static str> {
        tactile_core::layout::RUN_FILES.into_iter().collect()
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

    /// The whole analysis of a sweep store (or a folder of stores) as JSON: what `tactile report`
    /// writes as `report.json`. `options_json` as in `tactile.analysis`; raises `ValueError`.
    #[pyfunction]
    fn analysis_report_json(path: &str, options_json: &str) -> PyResult<String> {
        let opts = rep::options_from_json(options_json).map_err(value_error)?;
        let exps = sweep::load(std::path::Path::new(path)).map_err(value_error)?;
        rep::analyze(&exps, &opts).map(|r| json(&r)).map_err(value_error)
    }

    /// Both importance estimators and the configuration scores of runs given as JSON
    /// `[{"regions": [...], "seed": 0, "score": 1.0}, ...]`, as JSON; raises `ValueError`.
    #[pyfunction]
    fn analysis_importance_json(runs_json: &str, options_json: &str) -> PyResult<String> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Run {
            regions: Vec<String>,
            #[serde(default)]
            seed: u64,
            score: f64,
        }
        let opts = rep::options_from_json(options_json).map_err(value_error)?;
        let runs: Vec<Run> = serde_json::from_str(runs_json).map_err(|e| value_error(format!("runs: {e}")))?;
        let mut obs = Vec::new();
        for (i, r) in runs.iter().enumerate() {
            let mut idx = Vec::new();
            for n in &r.regions {
                idx.extend(plan::resolve_region_name(n).map_err(|e| value_error(format!("run {i}: {e}")))?);
            }
            obs.push(imp::Observation { config: TactileConfig::from_indices(idx), seed: r.seed, score: r.score });
        }
        let result = imp::importance(&obs, &opts.importance).map_err(value_error)?;
        Ok(json(&serde_json::json!({"importance": result, "configs": imp::config_scores(&obs)})))
    }

    /// The rows of a scores CSV (`config,object,seed,score`) as JSON
    /// `[{"line", "regions", "object", "seed", "score"}]`; raises `ValueError` naming the line.
    #[pyfunction]
    fn analysis_read_scores_csv(path: &str) -> PyResult<String> {
        let text = std::fs::read_to_string(path).map_err(|e| value_error(format!("{path}: {e}")))?;
        let rows = scores_csv::parse(path, &text).map_err(value_error)?;
        let out: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| serde_json::json!({"line": r.line, "regions": r.obs.config.names(), "object": r.object, "seed": r.obs.seed, "score": r.obs.score}))
            .collect();
        Ok(json(&out))
    }

    /// Trailing moving average of a curve (the window clipped at the start).
    #[pyfunction]
    fn analysis_smooth(values: Vec<f64>, window: usize) -> Vec<f64> {
        curve::moving_average(&values, window)
    }

    /// A curve's score: `kind` is `mean` (the study's), `final` or `auc`; `None` for an empty curve.
    #[pyfunction]
    fn analysis_score(values: Vec<f64>, window: usize, kind: &str) -> PyResult<Option<f64>> {
        let k = curve::ScoreKind::parse(kind).ok_or_else(|| value_error(format!("kind must be `mean`, `final` or `auc`, found `{kind}`")))?;
        Ok(curve::score(&values, window, k))
    }
}
