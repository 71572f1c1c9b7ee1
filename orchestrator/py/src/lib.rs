//! `tactile._core`: the shared definitions of `tactile-core`, exposed to the Python worker.
//!
//! Everything crosses as JSON text or plain Python values, so the binding stays thin and the
//! Python side (`python_worker/src/tactile/shared/core.py`) owns the typed wrappers and docstrings.
//! Errors become `ValueError` in exactly one place, `value_error`; a value that cannot be written
//! as JSON (a NaN in a number the analysis serialises, say) is one too, never an empty string.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn value_error(message: String) -> PyErr {
    PyValueError::new_err(message)
}

/// `value` as JSON text; `what` names it in the error when it cannot be written.
fn json<T: serde::Serialize>(value: &T, what: &str) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| value_error(format!("{what} could not be written as JSON: {e}")))
}

/// The Python module.
#[pymodule]
mod _core {
    use super::*;
    use tactile_analysis::{curve, importance as imp, report as rep, scores_csv, sweep};
    use tactile_core::{config::TactileConfig, design, objects, protocol, regions, results, settings, spec};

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

    /// Version of the settings contract (`settings_schema_json`, `resolve_settings`).
    #[pymodule_export]
    const SETTINGS_VERSION: u32 = settings::SETTINGS_VERSION;

    /// The schema of `section` (`task` or `learner`) as JSON: every setting with its kind,
    /// default, group and doc; raises `ValueError` for another section.
    #[pyfunction]
    fn settings_schema_json(section: &str) -> PyResult<String> {
        json(&section_schema(section)?.to_json(), "the settings schema")
    }

    /// Every setting of `section` with the JSON object `overrides_json` applied and checked, as
    /// JSON; raises `ValueError` naming the key (with a did-you-mean) when one is wrong.
    #[pyfunction]
    fn resolve_settings(section: &str, overrides_json: &str) -> PyResult<String> {
        let schema = section_schema(section)?;
        let overrides: serde_json::Map<String, serde_json::Value> =
            serde_json::from_str(overrides_json).map_err(|e| value_error(format!("{section} settings: {e}")))?;
        let resolved = schema.resolve(&overrides).map_err(|e| value_error(e.message))?;
        json(&resolved, "the resolved settings")
    }

    fn section_schema(section: &str) -> PyResult<settings::Schema> {
        settings::schema(section)
            .ok_or_else(|| value_error(format!("no settings section `{section}`; expected `task` or `learner`")))
    }

    /// The region names of each row of `task.position_points` (`distal`, `middle`, `proximal`,
    /// `palm`), five each.
    #[pyfunction]
    fn position_rows() -> std::collections::BTreeMap<&'static str, Vec<&'static str>> {
        design::position_rows().into_iter().map(|(lat, c)| (lat.as_str(), c.names())).collect()
    }

    /// The 19 regions in catalog order, as a JSON list.
    #[pyfunction]
    fn regions_json() -> PyResult<String> {
        json(&regions::regions(), "the region catalog")
    }

    /// The names of a run folder's files, by role (`spec`, `result`, `metrics`, ...).
    #[pyfunction]
    fn run_layout() -> std::collections::BTreeMap<&'static str, &'static str> {
        tactile_core::layout::RUN_FILES.into_iter().collect()
    }

    /// The object catalog, as a JSON list.
    #[pyfunction]
    fn objects_json() -> PyResult<String> {
        json(&objects::objects(), "the object catalog")
    }

    /// The run-spec `object` of a catalog object without overrides, as JSON; raises `ValueError`
    /// for an unknown name.
    #[pyfunction]
    fn object_spec_json(name: &str) -> PyResult<String> {
        let kind = objects::find(name).ok_or_else(|| {
            value_error(format!(
                "unknown object `{name}`; expected one of {}",
                objects::names().collect::<Vec<_>>().join(", ")
            ))
        })?;
        json(&spec::ObjectSpec::from_kind(kind), "the object spec")
    }

    /// Hash of both catalogs, to check that the module matches the orchestrator.
    #[pyfunction]
    fn catalog_hash() -> String {
        tactile_core::hash::catalog_hash()
    }

    /// Number of tactile regions.
    #[pymodule_export]
    const NUM_REGIONS: usize = regions::REGION_COUNT;
    /// Prefix of each region's site, sensor and recorded frame (`region:FFdis`).
    #[pymodule_export]
    const REGION_SITE_PREFIX: &str = regions::SITE_PREFIX;
    /// Prefix of each region's object-only sensor.
    #[pymodule_export]
    const REGION_OBJECT_SENSOR_PREFIX: &str = regions::OBJECT_SENSOR_PREFIX;
    /// The run's default moving-average window of learning curves (epochs).
    #[pymodule_export]
    const SMOOTHING_WINDOW: usize = curve::DEFAULT_WINDOW;

    /// The object a command or an environment uses when none is named.
    #[pymodule_export]
    const DEFAULT_OBJECT: &str = objects::DEFAULT_OBJECT;
    /// The study's network: units of the Dense+ReLU layer (`learner.dense_units`).
    #[pymodule_export]
    const STUDY_DENSE_UNITS: i64 = settings::STUDY_DENSE_UNITS;
    /// The study's network: LSTM units (`learner.lstm_units`).
    #[pymodule_export]
    const STUDY_LSTM_UNITS: i64 = settings::STUDY_LSTM_UNITS;
    /// Recorded episodes in a run's `episodes/` end with this (`.mcap`).
    #[pymodule_export]
    const EPISODE_SUFFIX: &str = tactile_core::layout::EPISODE_SUFFIX;

    /// The checkpoint file of `epoch` in a run's `checkpoints/` (`epoch-00012.pt`).
    #[pyfunction]
    fn checkpoint_file(epoch: u64) -> String {
        tactile_core::layout::checkpoint_file(epoch)
    }

    /// The epoch of a checkpoint file name, or `None` when it is not one (temporary files, files
    /// set aside).
    #[pyfunction]
    fn checkpoint_epoch(name: &str) -> Option<u64> {
        tactile_core::layout::checkpoint_epoch(name)
    }

    /// Object shapes (MuJoCo geom types) the catalog and plans use.
    #[pyfunction]
    fn object_shapes() -> Vec<String> {
        tactile_core::ObjectShape::ALL.iter().map(|s| s.as_str().to_string()).collect()
    }

    /// The file name of evaluation episode `episode` of `epoch` in a run's `episodes/`.
    #[pyfunction]
    fn episode_file(epoch: u64, episode: u64) -> String {
        tactile_core::layout::episode_file(epoch, episode)
    }

    /// `(epoch, episode)` of an episode file name, or `None` when it is not one.
    #[pyfunction]
    fn parse_episode_file(name: &str) -> Option<(u64, u64)> {
        tactile_core::layout::parse_episode_file(name)
    }

    /// A run spec's `object` checked (shape, sizes, mass, friction, centre of mass); returns its
    /// canonical JSON or raises `ValueError`.
    #[pyfunction]
    fn validate_object_spec(text: &str) -> PyResult<String> {
        let o: spec::ObjectSpec = serde_json::from_str(text).map_err(|e| value_error(format!("object: {e}")))?;
        o.validate().map_err(|e| value_error(e.to_string()))?;
        json(&o, "the object spec")
    }

    /// Region or group names → region names in catalog order; raises `ValueError` for unknown names.
    #[pyfunction]
    fn resolve_regions(names: Vec<String>) -> PyResult<Vec<String>> {
        let mut idx = Vec::new();
        for n in &names {
            idx.extend(regions::resolve_name(n).map_err(value_error)?);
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

    /// A run spec built from a request (`{"regions", "object": {"name", ...}, "seed", "budget",
    /// "task", "learner", ...}`, see `tactile_core::spec::SpecRequest`) as the orchestrator would
    /// write it, as JSON; raises `ValueError`.
    #[pyfunction]
    fn build_spec_json(request_json: &str) -> PyResult<String> {
        let req: spec::SpecRequest =
            serde_json::from_str(request_json).map_err(|e| value_error(format!("spec request: {e}")))?;
        spec::RunSpec::from_request(req).map(|s| s.to_json()).map_err(value_error)
    }

    /// Validate a `spec.json` text; returns its canonical JSON or raises `ValueError`.
    #[pyfunction]
    fn validate_spec(text: &str) -> PyResult<String> {
        json(&spec::RunSpec::from_json(text).map_err(value_error)?, "the run spec")
    }

    /// Validate a `result.json` text; returns its canonical JSON or raises `ValueError`.
    #[pyfunction]
    fn validate_result(text: &str) -> PyResult<String> {
        json(&results::RunResult::from_json(text).map_err(value_error)?, "the run result")
    }

    /// Encode one worker event (a JSON object with an `event` tag) as a protocol line;
    /// raises `ValueError` if it is not a valid event.
    #[pyfunction]
    fn encode_event(event_json: &str) -> PyResult<String> {
        let event: protocol::WorkerEvent =
            serde_json::from_str(event_json).map_err(|e| value_error(format!("not a worker event: {e}")))?;
        Ok(protocol::encode(&event))
    }

    /// The whole analysis of a sweep store (or a folder of stores) as JSON: what `tactile report`
    /// writes as `report.json`. `options_json` as in `tactile.analysis`; raises `ValueError`.
    #[pyfunction]
    fn analysis_report_json(path: &str, options_json: &str) -> PyResult<String> {
        let opts = rep::options_from_json(options_json).map_err(value_error)?;
        let exps = sweep::load(std::path::Path::new(path)).map_err(value_error)?;
        json(&rep::analyze(&exps, &opts).map_err(value_error)?, "the report")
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
                idx.extend(regions::resolve_name(n).map_err(|e| value_error(format!("run {i}: {e}")))?);
            }
            obs.push(imp::Observation { config: TactileConfig::from_indices(idx), seed: r.seed, score: r.score });
        }
        let result = imp::importance(&obs, &opts.importance).map_err(value_error)?;
        json(&serde_json::json!({"importance": result, "configs": imp::config_scores(&obs)}), "the importance")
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
        json(&out, "the scores")
    }

    /// The `result.json` summary of a consecutive-successes curve (the default score and its
    /// kind, window, final and smoothed values) with the default window, as JSON.
    #[pyfunction]
    fn curve_summary_json(values: Vec<f64>) -> PyResult<String> {
        json(&curve::summarize(&values, curve::DEFAULT_WINDOW), "the curve summary")
    }

    /// Trailing moving average of a curve (the window clipped at the start).
    #[pyfunction]
    fn analysis_smooth(values: Vec<f64>, window: usize) -> Vec<f64> {
        curve::moving_average(&values, window)
    }

    /// A curve's score: `kind` is `tail` (the default: mean over the last quarter), `mean` (the
    /// study's), `final` or `auc`; `None` for an empty curve.
    #[pyfunction]
    #[pyo3(signature = (values, window, kind=None))]
    fn analysis_score(values: Vec<f64>, window: usize, kind: Option<&str>) -> PyResult<Option<f64>> {
        let k = match kind {
            None => curve::ScoreKind::default(),
            Some(kind) => curve::ScoreKind::parse(kind)
                .ok_or_else(|| value_error(format!("kind must be {}, found `{kind}`", curve::ScoreKind::names())))?,
        };
        Ok(curve::score(&values, window, k))
    }
}
