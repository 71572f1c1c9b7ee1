//! The run spec: everything one worker run needs, written by the orchestrator as `spec.json`.

use crate::config::ConfigRecord;
use crate::objects::{ObjectKind, ObjectShape};
use crate::settings;
use serde::{Deserialize, Serialize};

/// The start of the error of a `spec.json` whose content does not hash to its run id (edited
/// after it was written), as opposed to one that does not parse.
pub const EDITED_SPEC: &str = "spec.json: its content does not hash to its run_id";

/// Version of the `spec.json` schema. Bump on any incompatible change.
pub const SPEC_SCHEMA_VERSION: u32 = 2;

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
    /// Thin-shell inertia (default false).
    #[serde(default)]
    pub shell: bool,
    /// Sliding friction (default 1).
    #[serde(default = "unit_friction")]
    pub friction: f64,
    /// Offset of the centre of mass from the geometric centre, in the object frame (m; default 0).
    #[serde(default)]
    pub com_offset: [f64; 3],
    /// Where the object rests on the hand (the catalog's `hold_region`; default the resting
    /// point alone).
    #[serde(default)]
    pub hold_region: [[f64; 2]; 3],
}

fn unit_friction() -> f64 {
    1.0
}

/// A value of an [`ObjectSpec`] out of bounds.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("object.{field} {message}")]
pub struct ObjectError {
    /// The field.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

impl ObjectSpec {
    /// Check every value against its bounds (the plan parser and `spec.json` reading both do).
    pub fn validate(&self) -> Result<(), ObjectError> {
        let err = |field, message: &str| Err(ObjectError { field, message: message.into() });
        let need = if self.shape == ObjectShape::Sphere { 1 } else { 3 };
        if self.size.iter().take(need).any(|x| !(*x > 0.0 && *x <= 0.2)) {
            return Err(ObjectError {
                field: "size",
                message: format!("for a {:?} needs {need} positive value(s) up to 0.2 m", self.shape),
            });
        }
        if !(self.mass > 0.0 && self.mass < 5.0) {
            return err("mass", "must be between 0 and 5 kg");
        }
        if self.com_offset.iter().any(|x| x.is_nan() || x.abs() > 0.05) {
            return err("com_offset", "needs 3 values within ±0.05 m");
        }
        if !(self.friction > 0.0 && self.friction <= 5.0) {
            return err("friction", "must be in (0, 5]");
        }
        if self.hold_region.iter().any(|[lo, hi]| !(lo <= hi && lo.abs() <= 0.2 && hi.abs() <= 0.2)) {
            return err("hold_region", "needs [lo, hi] with lo <= hi within ±0.2 m per axis");
        }
        Ok(())
    }

    /// The catalog object as it is (its centre of mass at [`DEFAULT_COM_OFFSET`]).
    pub fn from_kind(kind: &ObjectKind) -> Self {
        ObjectSpec {
            name: kind.name.clone(),
            shape: kind.shape,
            size: kind.size,
            mass: kind.mass,
            shell: kind.shell,
            friction: kind.friction,
            com_offset: DEFAULT_COM_OFFSET,
            hold_region: kind.hold_region,
        }
    }
}

/// The offset of an object's centre of mass from its geometric centre when the plan gives none, m.
pub const DEFAULT_COM_OFFSET: [f64; 3] = [0.0; 3];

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

/// The budget of a plan that sets only `epochs` (the defaults `[budget]` documents).
pub const DEFAULT_BUDGET: Budget =
    Budget { epochs: 1, num_envs: 64, horizon: 16, checkpoint_every: 10, eval_every: 0, eval_episodes: 1 };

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
    /// Every task setting ([`crate::settings::TASK`]), resolved.
    pub task: serde_json::Map<String, serde_json::Value>,
    /// Every learner setting ([`crate::settings::LEARNER`]), resolved.
    pub learner: serde_json::Map<String, serde_json::Value>,
    /// The plan's `[[regime]]` this run belongs to (absent in plans without regimes). Not part of
    /// the id: the regime's settings are in `task`, and two regimes of a plan never set the same.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub regime: Option<String>,
    /// The plan's `[[sensing]]` model this run belongs to (absent in plans without them, and for
    /// configurations without touch). Not part of the id, for the reason `regime` is not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensing: Option<String>,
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

/// The parts of a run a caller chooses, for runs made outside a plan (the worker's tests and
/// benchmarks): missing budget fields take [`DEFAULT_BUDGET`]'s, the object is a catalog name with
/// optional overrides, settings are overrides of the defaults.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecRequest {
    /// Sweep name.
    #[serde(default = "default_sweep")]
    pub sweep: String,
    /// Region or group names.
    pub regions: Vec<String>,
    /// Label (default: the region names).
    #[serde(default)]
    pub label: Option<String>,
    /// Tactile slots (default: the number of regions).
    #[serde(default)]
    pub tactile_slots: Option<usize>,
    /// `{"name": catalog name, ...overrides}`.
    pub object: serde_json::Map<String, serde_json::Value>,
    /// Seed.
    #[serde(default)]
    pub seed: u64,
    /// Budget fields.
    #[serde(default)]
    pub budget: serde_json::Map<String, serde_json::Value>,
    /// Task setting overrides.
    #[serde(default)]
    pub task: serde_json::Map<String, serde_json::Value>,
    /// Learner setting overrides.
    #[serde(default)]
    pub learner: serde_json::Map<String, serde_json::Value>,
}

fn default_sweep() -> String {
    "adhoc".into()
}

impl RunSpec {
    /// A run with its content id.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sweep: &str,
        config: ConfigRecord,
        tactile_slots: usize,
        object: ObjectSpec,
        seed: u64,
        budget: Budget,
        task: serde_json::Map<String, serde_json::Value>,
        learner: serde_json::Map<String, serde_json::Value>,
    ) -> RunSpec {
        let mut spec = RunSpec {
            schema_version: SPEC_SCHEMA_VERSION,
            run_id: String::new(),
            sweep: sweep.into(),
            config,
            tactile_slots,
            object,
            seed,
            budget,
            task,
            learner,
            regime: None,
            sensing: None,
        };
        spec.run_id = spec.content_id();
        spec
    }

    /// The run a [`SpecRequest`] describes, checked like a `spec.json`.
    pub fn from_request(req: SpecRequest) -> Result<RunSpec, String> {
        let mut idx = Vec::new();
        for n in &req.regions {
            idx.extend(crate::regions::resolve_name(n)?);
        }
        let config = crate::config::TactileConfig::from_indices(idx);
        let name = req.object.get("name").and_then(|v| v.as_str()).ok_or("object needs a `name`")?;
        let kind = crate::objects::find(name).ok_or_else(|| format!("unknown object `{name}`"))?;
        let mut object = serde_json::to_value(ObjectSpec::from_kind(kind)).map_err(|e| e.to_string())?;
        let mut budget = serde_json::to_value(DEFAULT_BUDGET).map_err(|e| e.to_string())?;
        for (target, patch) in [(&mut object, &req.object), (&mut budget, &req.budget)] {
            if let Some(m) = target.as_object_mut() {
                m.extend(patch.clone());
            }
        }
        let object: ObjectSpec = serde_json::from_value(object).map_err(|e| format!("object: {e}"))?;
        let budget: Budget = serde_json::from_value(budget).map_err(|e| format!("budget: {e}"))?;
        let task = settings::TASK.resolve(&req.task).map_err(|e| e.to_string())?;
        let learner = settings::LEARNER.resolve(&req.learner).map_err(|e| e.to_string())?;
        let slots = req.tactile_slots.unwrap_or(config.len());
        let spec = RunSpec::new(
            &req.sweep,
            ConfigRecord::new(config, req.label.as_deref()),
            slots,
            object,
            req.seed,
            budget,
            task,
            learner,
        );
        RunSpec::from_json(&spec.to_json())
    }

    /// The id the content determines: `<config id>-<object>-s<seed>-<hash>`, where the hash covers
    /// every setting that changes what the run computes (not the sweep's name; a [`settings::Schema::added`]
    /// setting only away from its default).
    pub fn content_id(&self) -> String {
        let hash = crate::hash::content_hash(&IdContent {
            config: &self.config.id,
            tactile_slots: self.tactile_slots,
            object: &self.object,
            seed: self.seed,
            budget: &self.budget,
            task: &settings::TASK.id_values(&self.task),
            learner: &settings::LEARNER.id_values(&self.learner),
        });
        format!("{}-{}-s{}-{}", self.config.id, self.object.name, self.seed, &hash[..10])
    }

    /// Parse and check a `spec.json` text: schema version, configuration and id.
    pub fn from_json(text: &str) -> Result<RunSpec, String> {
        let mut spec: RunSpec = serde_json::from_str(text).map_err(|e| format!("spec.json: {e}"))?;
        settings::TASK.complete_added(&mut spec.task);
        settings::LEARNER.complete_added(&mut spec.learner);
        if spec.schema_version != SPEC_SCHEMA_VERSION {
            return Err(format!(
                "spec.json: schema_version {} is not supported (this build reads {SPEC_SCHEMA_VERSION}); rerun `tactile run` to rewrite it",
                spec.schema_version
            ));
        }
        spec.object.validate().map_err(|e| format!("spec.json: {e}"))?;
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
        for (schema, values) in [(settings::TASK, &spec.task), (settings::LEARNER, &spec.learner)] {
            schema.check_complete(values).map_err(|e| format!("spec.json: {e}"))?;
        }
        settings::check_budget(&spec.learner, spec.budget.num_envs, spec.budget.horizon)
            .map_err(|e| format!("spec.json: {e}"))?;
        let id = spec.content_id();
        if spec.run_id != id {
            return Err(format!(
                "{EDITED_SPEC} `{}` (it hashes to `{id}`): it was edited after `tactile run` wrote it; `tactile run` on the plan writes the plan's spec again",
                spec.run_id
            ));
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
            budget: Budget {
                epochs: 4,
                num_envs: 8,
                horizon: 16,
                checkpoint_every: 2,
                eval_every: 0,
                eval_episodes: 1,
            },
            task: settings::TASK.defaults(),
            learner: settings::LEARNER.defaults(),
            regime: None,
            sensing: None,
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
        // An edited spec (fewer epochs) no longer hashes to its id.
        let mut edited: serde_json::Value = serde_json::from_str(&spec.to_json()).expect("json");
        edited["budget"]["epochs"] = 2.into();
        let e = RunSpec::from_json(&edited.to_string()).unwrap_err();
        assert!(e.contains("does not hash to its run_id") && e.contains("edited"), "{e}");
    }

    #[test]
    fn the_sensing_model_is_part_of_the_id_and_earlier_specs_keep_theirs() {
        let a = sample();
        let mut b = a.clone();
        b.task.insert("tactile_encoding".into(), "binary".into());
        assert_ne!(a.content_id(), b.content_id(), "two sensing models are two runs");
        for (key, value) in [("tactile_range", 5.0), ("tactile_resolution", 0.05), ("tactile_threshold", 0.2)] {
            let mut c = a.clone();
            c.task.insert(key.into(), value.into());
            assert_ne!(a.content_id(), c.content_id(), "{key}");
        }
        let mut d = a.clone();
        d.task.insert("tactile_latency".into(), 2.into());
        assert_ne!(a.content_id(), d.content_id());
        // A spec written before the sensing settings existed reads with their defaults and its id.
        let mut old: serde_json::Value = serde_json::from_str(&a.to_json()).expect("json");
        for key in settings::SENSING_KEYS {
            old["task"].as_object_mut().expect("task").remove(*key);
        }
        let back = RunSpec::from_json(&old.to_string()).expect("an earlier spec reads");
        assert_eq!(back, a);
        assert_eq!(back.task["tactile_encoding"], "wrench6");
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
        b = a.clone();
        b.regime = Some("blind".into());
        assert_eq!(a.content_id(), b.content_id(), "a regime is told apart by its task settings, not its label");
        let text = b.to_json();
        assert!(text.contains("\"regime\": \"blind\""), "{text}");
        assert_eq!(RunSpec::from_json(&text).expect("valid").regime.as_deref(), Some("blind"));
        assert!(!a.to_json().contains("regime"), "specs of plans without regimes keep their form");
    }
}
