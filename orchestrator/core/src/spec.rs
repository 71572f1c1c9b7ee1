//! The run spec: everything one worker run needs, written by the orchestrator as `spec.json`.

use crate::config::ConfigRecord;
use crate::objects::{ObjectKind, ObjectShape};
use serde::{Deserialize, Serialize};

/// Version of the `spec.json` schema. Bump on any incompatible change.
pub const SPEC_SCHEMA_VERSION: u32 = 1;

/// The object of a run: a catalog entry with the plan's overrides applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Catalog name.
    pub name: String,
    /// Geom type.
    pub shape: ObjectShape,
    /// MuJoCo size (m).
    pub size: [f64; 3],
    /// Nominal mass (kg), before per-episode randomisation.
    pub mass: f64,
    /// Thin-shell inertia.
    pub shell: bool,
    /// Sliding friction.
    pub friction: f64,
    /// Offset of the centre of mass from the geometric centre, in the object frame (m).
    pub com_offset: [f64; 3],
}

impl ObjectSpec {
    /// The catalog object as it is.
    pub fn from_kind(kind: &ObjectKind) -> Self {
        ObjectSpec {
            name: kind.name.clone(),
            shape: kind.shape,
            size: kind.size,
            mass: kind.mass,
            shell: kind.shell,
            friction: kind.friction,
            com_offset: [0.0; 3],
        }
    }
}

/// How long a run trains and how often it checkpoints and evaluates.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// Epochs: one rollout of `horizon × num_envs` env steps plus its PPO updates.
    pub epochs: u64,
    /// Environments stepped together by one worker.
    pub num_envs: u64,
    /// Steps per environment in one rollout (rl_games `horizon_length`).
    pub horizon: u64,
    /// Write a checkpoint every this many epochs (and always at the end).
    pub checkpoint_every: u64,
    /// Record evaluation episodes every this many epochs (0: only at the end).
    pub eval_every: u64,
    /// Evaluation episodes recorded each time.
    pub eval_episodes: u64,
}

impl Budget {
    /// Env steps of one epoch.
    pub fn steps_per_epoch(&self) -> u64 {
        self.horizon * self.num_envs
    }

    /// Env steps of the whole run.
    pub fn total_steps(&self) -> u64 {
        self.epochs * self.steps_per_epoch()
    }
}

/// One run: a configuration, an object and a seed, with the sweep's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// [`SPEC_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Stable id derived from the content (see [`RunSpec::content_id`]).
    pub run_id: String,
    /// Sweep name.
    pub sweep: String,
    /// The tactile configuration.
    pub config: ConfigRecord,
    /// Tactile slots in the observation (6 values each); unused slots are zeros, so every
    /// configuration of a sweep trains the same network size.
    pub tactile_slots: usize,
    /// The object.
    pub object: ObjectSpec,
    /// Seed of the run.
    pub seed: u64,
    /// Budget.
    pub budget: Budget,
    /// Overrides of the task configuration (keys of the worker's `TaskConfig`).
    pub task: serde_json::Map<String, serde_json::Value>,
    /// Overrides of the learner configuration (keys of the worker's `LearnerConfig`).
    pub learner: serde_json::Map<String, serde_json::Value>,
}

#[derive(Serialize)]
struct IdContent<'a> {
    config: &'a str,
    tactile_slots: usize,
    object: &'a ObjectSpec,
    seed: u64,
    budget: &'a Budget,
    task: &'a serde_json::Map<String, serde_json::Value>,
    learner: &'a serde_json::Map<String, serde_json::Value>,
}

impl RunSpec {
    /// The id the content determines: `<config id>-<object>-s<seed>-<hash>`, where the hash covers
    /// every setting that changes what the run computes (not the sweep's name).
    pub fn content_id(&self) -> String {
        let hash = crate::hash::content_hash(&IdContent {
            config: &self.config.id,
            tactile_slots: self.tactile_slots,
            object: &self.object,
            seed: self.seed,
            budget: &self.budget,
            task: &self.task,
            learner: &self.learner,
        });
        format!("{}-{}-s{}-{}", self.config.id, self.object.name, self.seed, &hash[..10])
    }

    /// Parse and check a `spec.json` text: schema version, configuration and id.
    pub fn from_json(text: &str) -> Result<RunSpec, String> {
        let spec: RunSpec = serde_json::from_str(text).map_err(|e| format!("spec.json: {e}"))?;
        if spec.schema_version != SPEC_SCHEMA_VERSION {
            return Err(format!(
                "spec.json: schema_version {} is not supported (this build reads {SPEC_SCHEMA_VERSION}); rerun `tactile run` to rewrite it",
                spec.schema_version
            ));
        }
        let config = spec.config.config().map_err(|e| format!("spec.json: config: {e}"))?;
        if config.len() > spec.tactile_slots {
            return Err(format!(
                "spec.json: configuration has {} regions but only {} tactile slots",
                config.len(),
                spec.tactile_slots
            ));
        }
        if spec.budget.epochs == 0 || spec.budget.num_envs == 0 || spec.budget.horizon == 0 {
            return Err("spec.json: budget.epochs, num_envs and horizon must be positive".into());
        }
        Ok(spec)
    }

    /// Pretty JSON for `spec.json`.
    pub fn to_json(&self) -> String {
        // Plain data: serialisation cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::TactileConfig;

    pub(crate) fn sample() -> RunSpec {
        let config = TactileConfig::from_names(["FFdis", "THdis"]).expect("known");
        let mut spec = RunSpec {
            schema_version: SPEC_SCHEMA_VERSION,
            run_id: String::new(),
            sweep: "demo".into(),
            config: ConfigRecord::new(config, None),
            tactile_slots: 5,
            object: ObjectSpec::from_kind(crate::objects::find("tennis").expect("tennis")),
            seed: 3,
            budget: Budget { epochs: 4, num_envs: 8, horizon: 16, checkpoint_every: 2, eval_every: 0, eval_episodes: 1 },
            task: Default::default(),
            learner: Default::default(),
        };
        spec.run_id = spec.content_id();
        spec
    }

    #[test]
    fn round_trips_and_checks() {
        let spec = sample();
        let back = RunSpec::from_json(&spec.to_json()).expect("valid");
        assert_eq!(back, spec);
        let mut bad = spec.clone();
        bad.tactile_slots = 1;
        assert!(RunSpec::from_json(&bad.to_json()).unwrap_err().contains("tactile slots"));
        let mut v: serde_json::Value = serde_json::from_str(&spec.to_json()).expect("json");
        v["surprise"] = 1.into();
        assert!(RunSpec::from_json(&v.to_string()).unwrap_err().contains("surprise"));
    }

    #[test]
    fn id_follows_content_not_name() {
        let a = sample();
        let mut b = a.clone();
        b.sweep = "renamed".into();
        assert_eq!(a.content_id(), b.content_id());
        b.budget.epochs += 1;
        assert_ne!(a.content_id(), b.content_id());
        assert!(a.run_id.starts_with("t"));
        assert!(a.run_id.contains("-tennis-s3-"));
    }
}
