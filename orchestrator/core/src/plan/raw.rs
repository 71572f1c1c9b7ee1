//! The raw layer of a plan: exactly the TOML, with spans. The fields are documented in
//! [`super::reference::REFERENCE`].

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

/// A `[task]` or `[learner]` table with the place of every key and value.
pub(super) type RawSettings = BTreeMap<Spanned<String>, Spanned<toml::Value>>;

/// `[sweep]`: what the sweep is called, where it is stored and how it runs.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSweep {
    pub(super) name: Spanned<String>,
    pub(super) results_dir: Option<String>,
    pub(super) backend: Option<Spanned<String>>,
    pub(super) jobs: Option<Spanned<i64>>,
    pub(super) runs_per_gpu: Option<Spanned<i64>>,
    pub(super) seeds: Option<Spanned<Vec<i64>>>,
    pub(super) max_attempts: Option<Spanned<i64>>,
    pub(super) silence_timeout_s: Option<Spanned<i64>>,
    pub(super) tactile_slots: Option<Spanned<i64>>,
}

/// `[budget]`: how long each run trains.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBudget {
    pub(super) epochs: Spanned<i64>,
    pub(super) num_envs: Option<Spanned<i64>>,
    pub(super) horizon: Option<Spanned<i64>>,
    pub(super) checkpoint_every: Option<Spanned<i64>>,
    pub(super) eval_every: Option<Spanned<i64>>,
    pub(super) eval_episodes: Option<Spanned<i64>>,
}

/// `[[object]]`: an object from the catalog, with optional overrides.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawObject {
    pub(super) name: Spanned<String>,
    pub(super) size: Option<Spanned<Vec<f64>>>,
    pub(super) mass: Option<Spanned<f64>>,
    pub(super) com_offset: Option<Spanned<Vec<f64>>>,
    pub(super) friction: Option<Spanned<f64>>,
}

/// `[[config]]`: one tactile configuration listed explicitly.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawConfig {
    pub(super) label: Option<String>,
    pub(super) regions: Vec<Spanned<String>>,
    pub(super) baseline: Option<bool>,
}

/// `[[regime]]`: one observation regime (task settings over `[task]`) every configuration runs
/// under.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRegime {
    pub(super) label: Spanned<String>,
    pub(super) task: Option<RawSettings>,
}

/// `[[sensing]]`: one sensing model (what every region's sensor reports, and what it costs) that
/// every configuration with touch runs under.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSensing {
    pub(super) label: Option<Spanned<String>>,
    pub(super) encoding: Spanned<toml::Value>,
    pub(super) threshold: Option<Spanned<toml::Value>>,
    pub(super) range: Option<Spanned<toml::Value>>,
    pub(super) resolution: Option<Spanned<toml::Value>>,
    pub(super) latency: Option<Spanned<toml::Value>>,
    pub(super) noise_force: Option<Spanned<toml::Value>>,
    pub(super) noise_torque: Option<Spanned<toml::Value>>,
    pub(super) cost: Option<Spanned<toml::Value>>,
    pub(super) region_cost: Option<BTreeMap<Spanned<String>, Spanned<toml::Value>>>,
}

/// `[[design]]`: a design's `kind` and parameters with the place of every key and value; what
/// each kind takes is checked by [`crate::design::DesignConfig::from_table`].
pub(super) type RawDesign = BTreeMap<Spanned<String>, Spanned<toml::Value>>;

/// `[slurm]`: resources and settings of the Slurm backend.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSlurm {
    pub(super) partition: Option<Spanned<String>>,
    pub(super) account: Option<Spanned<String>>,
    pub(super) cpus_per_task: Option<Spanned<i64>>,
    pub(super) mem: Option<Spanned<String>>,
    pub(super) time: Option<Spanned<String>>,
    pub(super) array_throttle: Option<Spanned<i64>>,
    pub(super) gres: Option<Spanned<String>>,
    pub(super) extra_sbatch: Option<Vec<Spanned<String>>>,
    pub(super) setup: Option<Vec<Spanned<String>>>,
    pub(super) python: Option<Spanned<String>>,
    pub(super) report_after: Option<bool>,
    pub(super) stop_before_limit_s: Option<Spanned<i64>>,
    pub(super) poll_s: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlan {
    pub(super) sweep: RawSweep,
    pub(super) slurm: Option<RawSlurm>,
    pub(super) budget: RawBudget,
    pub(super) task: Option<RawSettings>,
    pub(super) learner: Option<RawSettings>,
    pub(super) object: Option<Vec<RawObject>>,
    pub(super) config: Option<Vec<RawConfig>>,
    pub(super) regime: Option<Vec<RawRegime>>,
    pub(super) sensing: Option<Vec<RawSensing>>,
    pub(super) design: Option<Vec<Spanned<RawDesign>>>,
}
