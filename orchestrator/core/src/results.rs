//! The results schema: what a finished worker writes as `result.json`.

use crate::config::ConfigRecord;
use serde::{Deserialize, Serialize};

/// Version of the `result.json` schema.
pub const RESULT_SCHEMA_VERSION: u32 = 1;

/// Versions of what computed a result.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Versions {
    /// The tactile package.
    pub tactile: String,
    /// MuJoCo.
    pub mujoco: String,
    /// PyTorch.
    pub torch: String,
    /// The RL library (`rl_games x.y.z`).
    pub learner: String,
    /// Python.
    pub python: String,
}

/// `result.json`: the outcome of one finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// [`RESULT_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Run id.
    pub run_id: String,
    /// The configuration.
    pub config: ConfigRecord,
    /// Object name.
    pub object: String,
    /// Seed.
    pub seed: u64,
    /// Epochs trained.
    pub epochs: u64,
    /// Env steps trained.
    pub env_steps: u64,
    /// Wall time of training, summed over attempts (s).
    pub wall_s: f64,
    /// The run's score: the mean consecutive successes over the last quarter of training (kind
    /// `tail`; docs/analysis.md, "Scores and speeds of a run"). Results written without
    /// `score_kind` hold the earlier default instead: the mean of the curve smoothed over
    /// `smoothing_window` epochs (kind `mean`, also in `auc_per_epoch`).
    pub score: f64,
    /// Which score `score` is (`tail`, ...); absent in results that hold `mean`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score_kind: Option<String>,
    /// Moving-average window (epochs).
    pub smoothing_window: u64,
    /// Consecutive successes at the last epoch (running average, unsmoothed).
    pub final_consecutive_successes: f64,
    /// Last value of the smoothed curve.
    pub smoothed_final: f64,
    /// Area under the smoothed curve divided by the epochs: the mean of the smoothed curve, the
    /// earlier default score (kind `mean`).
    pub auc_per_epoch: f64,
    /// Hash of the compiled scene XML.
    pub scene_hash: String,
    /// Versions of the software that computed it.
    pub versions: Versions,
}

impl RunResult {
    /// Parse `result.json`.
    pub fn from_json(text: &str) -> Result<RunResult, String> {
        let r: RunResult = serde_json::from_str(text).map_err(|e| format!("result.json: {e}"))?;
        if r.schema_version != RESULT_SCHEMA_VERSION {
            return Err(format!("result.json: schema_version {} is not supported", r.schema_version));
        }
        if !r.score.is_finite() {
            return Err("result.json: score is not a finite number".into());
        }
        Ok(r)
    }

    /// Parse the `result.json` of the run folder named `run_id`: [`RunResult::from_json`], and
    /// the result must be that run's (a file copied from another folder is not).
    pub fn from_json_for(text: &str, run_id: &str) -> Result<RunResult, String> {
        let r = RunResult::from_json(text)?;
        if r.run_id != run_id {
            return Err(format!("result.json: run_id `{}` is not this folder's run `{run_id}`", r.run_id));
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_result_belongs_to_its_run_folder() {
        let text = r#"{"schema_version": 1, "run_id": "r1", "config": {"id": "t0", "label": "B1", "regions": []}, "object": "golf",
            "seed": 0, "epochs": 2, "env_steps": 64, "wall_s": 1.0, "score": 0.5, "smoothing_window": 50,
            "final_consecutive_successes": 0.5, "smoothed_final": 0.5, "auc_per_epoch": 0.5, "scene_hash": "h",
            "versions": {"tactile": "", "mujoco": "", "torch": "", "learner": "", "python": ""}}"#;
        assert_eq!(RunResult::from_json_for(text, "r1").expect("its own").run_id, "r1");
        assert!(RunResult::from_json_for(text, "r2").unwrap_err().contains("not this folder's run `r2`"));
        assert!(RunResult::from_json_for(&text[..40], "r1").unwrap_err().starts_with("result.json: EOF"));
    }
}
