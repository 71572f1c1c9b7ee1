//! Task and learner settings: every key with its type, bounds, default, unit and source, declared
//! once.
//!
//! The plan parser checks `[task]` and `[learner]` against these schemas (unknown keys, wrong
//! types and values out of bounds are errors with the place and a did-you-mean), `docs/plan.md`
//! lists them, a run spec carries the resolved values (every key), and the Python worker reads the
//! same schemas through `tactile._core` (`settings_schema_json`, `resolve_settings`), so it never
//! declares a setting itself.
//!
//! Citations: "study" = Almeida et al., ICNSC 2025; "IGE" = IsaacGymEnvs, the study's code base
//! (§1.2: `cfg/task/ShadowHandOpenAI_FF.yaml`; §1.3 observations, §1.4 reward, §1.5/§1.6 resets,
//! §1.7 actions, all in `tasks/shadow_hand.py`; §1.8: `task.randomization_params`; the learner:
//! `cfg/train/ShadowHandPPOAsymmLSTM.yaml`); "OpenAI T." = the tables of OpenAI et al.,
//! "Learning Dexterous In-Hand Manipulation" (2018); "GR" = Gymnasium-Robotics'
//! `shadow_dexterous_hand/manipulate.py`.

use crate::suggest;
use serde::Serialize;
use serde_json::{Map, Value};

/// Version of the settings contract between the core and the worker (the JSON of
/// [`Schema::to_json`] and of resolved settings). Bump on any incompatible change.
pub const SETTINGS_VERSION: u32 = 1;

/// What values a setting takes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Kind {
    /// `true` or `false`.
    Bool,
    /// An integer in `[min, max]`.
    Int {
        /// Smallest value.
        min: i64,
        /// Largest value.
        max: i64,
    },
    /// A finite number in `[min, max]`, or `(min, max]` when `min_open`.
    Float {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// The lower bound itself is excluded.
        min_open: bool,
    },
    /// One of the listed strings.
    Choice {
        /// The accepted values.
        choices: &'static [&'static str],
    },
    /// `[lo, hi]` with `min <= lo <= hi <= max`.
    Range {
        /// Lower bound of `lo`.
        min: f64,
        /// Upper bound of `hi`.
        max: f64,
    },
    /// A non-zero vector `[x, y, z]` (a direction; the worker normalises it).
    Vec3,
    /// Three `[lo, hi]` ranges (x, y, z) within `[-bound, bound]`, or unset.
    Box3 {
        /// Largest absolute value.
        bound: f64,
    },
    /// A table of any plain values (passed on as it is).
    Table,
}

/// A setting's default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Default {
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A number.
    Float(f64),
    /// A string.
    Str(&'static str),
    /// `[lo, hi]`.
    Range(f64, f64),
    /// `[x, y, z]`.
    Vec3([f64; 3]),
    /// No value (`null` in JSON): the documented fallback applies.
    Unset,
    /// An empty table.
    EmptyTable,
}

impl Default {
    fn to_json(self) -> Value {
        match self {
            Default::Bool(b) => Value::Bool(b),
            Default::Int(i) => Value::from(i),
            Default::Float(x) => Value::from(x),
            Default::Str(s) => Value::from(s),
            Default::Range(a, b) => Value::from(vec![a, b]),
            Default::Vec3(v) => Value::from(v.to_vec()),
            Default::Unset => Value::Null,
            Default::EmptyTable => Value::Object(Map::new()),
        }
    }

    fn to_toml(self) -> String {
        match self {
            Default::Bool(b) => b.to_string(),
            Default::Int(i) => i.to_string(),
            Default::Float(x) => format_float(x),
            Default::Str(s) => format!("\"{s}\""),
            Default::Range(a, b) => format!("[{}, {}]", format_float(a), format_float(b)),
            Default::Vec3([x, y, z]) => format!("[{}, {}, {}]", format_float(x), format_float(y), format_float(z)),
            Default::Unset => "unset".into(),
            Default::EmptyTable => "{}".into(),
        }
    }
}

fn format_float(x: f64) -> String {
    if x == x.trunc() && x.abs() < 1e15 { format!("{x:.1}") } else { format!("{}", (x * 1e6).round() / 1e6) }
}

/// One documented setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    /// Key in `[task]` or `[learner]`.
    pub key: &'static str,
    /// Values it takes.
    pub kind: Kind,
    /// Default.
    pub default: Default,
    /// Heading it is listed under.
    pub group: &'static str,
    /// Meaning, unit and source.
    pub doc: &'static str,
}

/// A problem with one setting of a plan or spec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct SettingError {
    /// The key.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

/// The settings of one table.
#[derive(Debug, Clone, Copy)]
pub struct Schema {
    /// `task` or `learner`.
    pub section: &'static str,
    /// Every setting, in documentation order.
    pub settings: &'static [Setting],
    /// Settings added after run specs were first written, whose defaults compute what every run
    /// computed before they existed: a spec may lack them (they read as their defaults), and a run's
    /// id covers them only away from their defaults, so that the runs of earlier specs keep their
    /// ids and published stores still read.
    pub added: &'static [&'static str],
}

impl Schema {
    /// The setting called `key`.
    pub fn find(&self, key: &str) -> Option<&'static Setting> {
        self.settings.iter().find(|s| s.key == key)
    }

    /// The value of `key` checked and normalised (integers are accepted for numbers).
    pub fn check(&self, key: &str, value: &Value) -> Result<Value, SettingError> {
        let Some(s) = self.find(key) else {
            let hint = suggest::hint(key, self.settings.iter().map(|s| s.key));
            return Err(SettingError {
                key: key.into(),
                message: format!(
                    "unknown {} setting `{key}`{hint}; `tactile plan reference` lists them all",
                    self.section
                ),
            });
        };
        check_value(s, value)
            .map_err(|m| SettingError { key: key.into(), message: format!("{}.{key}: {m}", self.section) })
    }

    /// Every setting at its default.
    pub fn defaults(&self) -> Map<String, Value> {
        self.settings.iter().map(|s| (s.key.to_string(), s.default.to_json())).collect()
    }

    /// Defaults with `overrides` applied, every value checked; the result has every key.
    pub fn resolve(&self, overrides: &Map<String, Value>) -> Result<Map<String, Value>, SettingError> {
        let mut out = self.defaults();
        for (k, v) in overrides {
            out.insert(k.clone(), self.check(k, v)?);
        }
        cross_check(self.section, &out)?;
        Ok(out)
    }

    /// A complete set of values (as a run spec holds them): every key present, every value valid.
    pub fn check_complete(&self, values: &Map<String, Value>) -> Result<(), SettingError> {
        for (k, v) in values {
            if self.check(k, v)? != *v {
                return Err(SettingError {
                    key: k.clone(),
                    message: format!("{}.{k} is not in its normal form", self.section),
                });
            }
        }
        if let Some(s) = self.settings.iter().find(|s| !values.contains_key(s.key) && !self.added.contains(&s.key)) {
            return Err(SettingError { key: s.key.into(), message: format!("{}.{} is missing", self.section, s.key) });
        }
        cross_check(self.section, values)
    }

    /// `values` with the [`Schema::added`] settings it lacks at their defaults.
    pub fn complete_added(&self, values: &mut Map<String, Value>) {
        for key in self.added {
            if let (false, Some(s)) = (values.contains_key(*key), self.find(key)) {
                values.insert(s.key.into(), s.default.to_json());
            }
        }
    }

    /// `values` without the [`Schema::added`] settings that are at their defaults: what a run's
    /// id covers.
    pub fn id_values(&self, values: &Map<String, Value>) -> Map<String, Value> {
        let at_default =
            |k: &str, v: &Value| self.added.contains(&k) && self.find(k).is_some_and(|s| s.default.to_json() == *v);
        values.iter().filter(|(k, v)| !at_default(k, v)).map(|(k, v)| (k.clone(), v.clone())).collect()
    }

    /// The schema as JSON: `{"version", "section", "settings": [{"key", "kind", "default", "group",
    /// "doc"}]}`, what the worker reads.
    pub fn to_json(&self) -> Value {
        let settings: Vec<Value> = self
            .settings
            .iter()
            .map(|s| {
                serde_json::json!({
                    "key": s.key,
                    "kind": s.kind,
                    "default": s.default.to_json(),
                    "group": s.group,
                    "doc": s.doc,
                })
            })
            .collect();
        serde_json::json!({"version": SETTINGS_VERSION, "section": self.section, "settings": settings})
    }
}

/// The schema of `section` (`task` or `learner`).
pub fn schema(section: &str) -> Option<Schema> {
    match section {
        "task" => Some(TASK),
        "learner" => Some(LEARNER),
        _ => None,
    }
}

fn check_value(s: &Setting, v: &Value) -> Result<Value, String> {
    match s.kind {
        Kind::Bool => v.as_bool().map(Value::Bool).ok_or_else(|| format!("expects true or false, found {v}")),
        Kind::Int { min, max } => {
            let i = v
                .as_i64()
                .filter(|_| v.is_i64() || v.is_u64())
                .ok_or_else(|| format!("expects an integer, found {v}"))?;
            if i < min || i > max {
                return Err(format!("must be between {min} and {max}, found {i}"));
            }
            Ok(Value::from(i))
        }
        Kind::Float { min, max, min_open } => float_in(v, min, max, min_open).map(Value::from),
        Kind::Choice { choices } => {
            let t = v.as_str().ok_or_else(|| format!("expects one of {}, found {v}", quoted(choices)))?;
            if !choices.contains(&t) {
                return Err(format!(
                    "`{t}` is not one of {}{}",
                    quoted(choices),
                    suggest::hint(t, choices.iter().copied())
                ));
            }
            Ok(Value::from(t))
        }
        Kind::Range { min, max } => {
            let [lo, hi] = pair(v, min, max)?;
            Ok(Value::from(vec![lo, hi]))
        }
        Kind::Vec3 => {
            let a = v.as_array().filter(|a| a.len() == 3).ok_or_else(|| format!("expects [x, y, z], found {v}"))?;
            let xyz: Result<Vec<f64>, String> = a.iter().map(|x| float_in(x, -1e3, 1e3, false)).collect();
            let xyz = xyz?;
            if xyz.iter().all(|x| *x == 0.0) {
                return Err("expects a non-zero direction, found [0, 0, 0]".into());
            }
            Ok(Value::from(xyz))
        }
        Kind::Box3 { bound } => {
            if v.is_null() {
                return Ok(Value::Null);
            }
            let rows = v
                .as_array()
                .filter(|a| a.len() == 3)
                .ok_or_else(|| format!("expects three [lo, hi] ranges (x, y, z), found {v}"))?;
            let out: Result<Vec<Value>, String> =
                rows.iter().map(|r| pair(r, -bound, bound).map(|p| Value::from(p.to_vec()))).collect();
            Ok(Value::Array(out?))
        }
        Kind::Table => {
            v.as_object().map(|m| Value::Object(m.clone())).ok_or_else(|| format!("expects a table, found {v}"))
        }
    }
}

fn float_in(v: &Value, min: f64, max: f64, min_open: bool) -> Result<f64, String> {
    let x = v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| format!("expects a number, found {v}"))?;
    let low_ok = if min_open { x > min } else { x >= min };
    if !low_ok || x > max {
        let lower = if min_open { "above" } else { "at least" };
        let upper = if max.is_finite() { format!(" and at most {max}") } else { String::new() };
        return Err(format!("must be {lower} {min}{upper}, found {x}"));
    }
    Ok(x)
}

fn pair(v: &Value, min: f64, max: f64) -> Result<[f64; 2], String> {
    let a = v.as_array().filter(|a| a.len() == 2).ok_or_else(|| format!("expects [lo, hi], found {v}"))?;
    let lo = float_in(&a[0], min, max, false)?;
    let hi = float_in(&a[1], min, max, false)?;
    if lo > hi {
        return Err(format!("[lo, hi] needs lo <= hi, found [{lo}, {hi}]"));
    }
    Ok([lo, hi])
}

fn quoted(choices: &[&str]) -> String {
    choices.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", ")
}

/// Rules between settings of one table.
fn cross_check(section: &str, values: &Map<String, Value>) -> Result<(), SettingError> {
    let f = |k: &str| values.get(k).and_then(Value::as_f64).unwrap_or(0.0);
    if section == "task" {
        let dt = f("physics_dt");
        let substeps = f("control_dt") / dt;
        if (substeps - substeps.round()).abs() > 1e-6 || substeps.round() < 1.0 {
            return Err(SettingError {
                key: "control_dt".into(),
                message: format!(
                    "task.control_dt = {} must be a whole multiple of the model timestep (task.physics_dt = {dt} s)",
                    f("control_dt")
                ),
            });
        }
        let text = |k: &str| values.get(k).and_then(Value::as_str).unwrap_or("");
        if text("physics") == "warp" && text("touch") == "object" {
            return Err(SettingError {
                key: "touch".into(),
                message: "task.touch = \"object\" reads MuJoCo's contact list on the host and needs task.physics = \"mujoco\"; with \"warp\" use \"skin\" or \"object_native\"".into(),
            });
        }
    }
    Ok(())
}

/// Physics timestep of the Gymnasium-Robotics Shadow Hand XML (`<option timestep="0.002">`), the
/// default of `task.physics_dt`.
pub const MODEL_TIMESTEP: f64 = 0.002;

/// The learner's split of a rollout of `num_envs × horizon` transitions into minibatches of whole
/// BPTT sequences, for the resolved `learner` settings.
pub fn check_budget(learner: &Map<String, Value>, num_envs: u64, horizon: u64) -> Result<(), SettingError> {
    let get = |k: &str| learner.get(k).and_then(Value::as_u64).unwrap_or(1).max(1);
    let (seq, mbs) = (get("seq_length"), get("num_minibatches"));
    let batch = num_envs * horizon;
    let err = |key: &str, message: String| Err(SettingError { key: key.into(), message });
    if !horizon.is_multiple_of(seq) {
        return err(
            "seq_length",
            format!("budget.horizon = {horizon} must be a multiple of learner.seq_length = {seq}"),
        );
    }
    if !batch.is_multiple_of(mbs) || !(batch / mbs).is_multiple_of(seq) {
        return err(
            "num_minibatches",
            format!(
                "num_envs x horizon = {batch} must split into learner.num_minibatches = {mbs} minibatches of whole learner.seq_length = {seq} sequences"
            ),
        );
    }
    if learner.get("asymmetric_critic").and_then(Value::as_bool).unwrap_or(false) {
        let cmb = get("critic_minibatches");
        if !batch.is_multiple_of(cmb) || !(batch / cmb).is_multiple_of(seq) {
            return err(
                "critic_minibatches",
                format!(
                    "num_envs x horizon = {batch} must split into learner.critic_minibatches = {cmb} minibatches of whole learner.seq_length = {seq} sequences"
                ),
            );
        }
    }
    Ok(())
}

/// The settings as Markdown tables, one per group (for `docs/plan.md`).
pub fn reference_markdown(schema: &Schema) -> String {
    let mut out = String::new();
    let mut group = "";
    for s in schema.settings {
        if s.group != group {
            group = s.group;
            out.push_str(&format!("\n### {group}\n\n| key | type | default | meaning |\n|---|---|---|---|\n"));
        }
        let cell = |t: String| t.replace('|', "\\|");
        out.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            s.key,
            type_text(&s.kind),
            cell(s.default.to_toml()),
            cell(s.doc.to_string())
        ));
    }
    out
}

fn type_text(kind: &Kind) -> String {
    match kind {
        Kind::Bool => "boolean".into(),
        Kind::Int { min, max } if *max == i64::MAX => format!("integer >= {min}"),
        Kind::Int { min, max } => format!("integer in [{min}, {max}]"),
        Kind::Float { min, max, min_open } => {
            let lo = if *min_open { format!("> {min}") } else { format!(">= {min}") };
            if max.is_finite() { format!("float {lo}, <= {max}") } else { format!("float {lo}") }
        }
        Kind::Choice { choices } => format!("one of {}", quoted(choices)),
        Kind::Range { min, max } => format!("[lo, hi] within [{min}, {max}]"),
        Kind::Vec3 => "[x, y, z], non-zero".into(),
        Kind::Box3 { bound } => format!("[[lo, hi] x 3] within ±{bound}, or unset"),
        Kind::Table => "table".into(),
    }
}

// ---------------------------------------------------------------------------------------------
// The schemas.

const INF: f64 = f64::INFINITY;
const PI: f64 = std::f64::consts::PI;

const fn b(key: &'static str, default: bool, group: &'static str, doc: &'static str) -> Setting {
    Setting { key, kind: Kind::Bool, default: Default::Bool(default), group, doc }
}
const fn int(key: &'static str, min: i64, default: i64, group: &'static str, doc: &'static str) -> Setting {
    Setting { key, kind: Kind::Int { min, max: i64::MAX }, default: Default::Int(default), group, doc }
}
const fn num(key: &'static str, min: f64, max: f64, default: f64, group: &'static str, doc: &'static str) -> Setting {
    Setting { key, kind: Kind::Float { min, max, min_open: false }, default: Default::Float(default), group, doc }
}
const fn pos(key: &'static str, default: f64, group: &'static str, doc: &'static str) -> Setting {
    Setting {
        key,
        kind: Kind::Float { min: 0.0, max: INF, min_open: true },
        default: Default::Float(default),
        group,
        doc,
    }
}
const fn choice(
    key: &'static str,
    choices: &'static [&'static str],
    default: &'static str,
    group: &'static str,
    doc: &'static str,
) -> Setting {
    Setting { key, kind: Kind::Choice { choices }, default: Default::Str(default), group, doc }
}
const fn range(
    key: &'static str,
    min: f64,
    max: f64,
    lo: f64,
    hi: f64,
    group: &'static str,
    doc: &'static str,
) -> Setting {
    Setting { key, kind: Kind::Range { min, max }, default: Default::Range(lo, hi), group, doc }
}

/// Base observation spaces (`task.obs_space`).
pub const OBS_SPACES: &[&str] = &["study", "study_joints", "openai", "blind"];
/// What a region feels (`task.touch`).
pub const TOUCH_MODES: &[&str] = &["skin", "object", "object_native"];
/// The physics engine of a run (`task.physics`).
pub const PHYSICS_BACKENDS: &[&str] = &["mujoco", "warp"];
/// MuJoCo integrators a run may use (`task.integrator`).
pub const INTEGRATORS: &[&str] = &["euler", "implicitfast"];
/// Where a run computes (`task.device`).
pub const DEVICES: &[&str] = &["cpu", "cuda"];
/// What a region's sensor reports (`task.tactile_encoding`).
pub const TACTILE_ENCODINGS: &[&str] = &["wrench6", "force3", "normal", "magnitude", "binary"];
/// The sensing-model settings (`docs/environment.md`, "Sensing models"), added after the first specs.
pub const SENSING_KEYS: &[&str] =
    &["tactile_encoding", "tactile_threshold", "tactile_range", "tactile_resolution", "tactile_latency"];
/// Which five points the position block of the observation holds (`task.position_points`).
pub const POSITION_POINTS: &[&str] = &["fingertips", "tip_sites", "distal", "middle", "proximal", "palm"];

const TIMING: &str = "Timing";
const SUCCESS: &str = "Success and failure";
const REWARD: &str = "Reward R = -α·d - β·r - γ·|a|² + S - F (study eq. 1)";
const ACTIONS: &str = "Actions";
const RESET: &str = "Start and targets";
const OBS: &str = "Observation and touch";
const SENSE: &str = "Sensing model (docs/environment.md, \"Sensing models\")";
const DR: &str = "Domain randomisation (per episode unless stated)";
const ENGINE: &str = "Physics engine and device";

/// The task (`[task]`). Units: metres, radians, seconds, newtons.
pub const TASK: Schema = Schema {
    section: "task",
    added: SENSING_KEYS,
    settings: &[
        num(
            "control_dt",
            0.002,
            1.0,
            0.05,
            TIMING,
            "Seconds per env step: 20 Hz control (IGE §1.2: controlFrequencyInv 3 at sim dt 1/60); a whole multiple of `physics_dt` (0.002 s: 25 physics steps).",
        ),
        pos(
            "goal_timeout_s",
            8.0,
            TIMING,
            "Per-goal time limit, s; the episode is truncated when a goal is not reached in time (IGE §1.2 resetTime 8 s with the timer reset on each success, §1.5; OpenAI 8 s).",
        ),
        int(
            "max_consecutive_successes",
            0,
            50,
            TIMING,
            "The episode ends (terminated) after this many goals; 0 = no limit (IGE §1.2, OpenAI §5.1).",
        ),
        Setting {
            key: "success_tolerance",
            kind: Kind::Float { min: 0.0, max: PI, min_open: true },
            default: Default::Float(0.1),
            group: SUCCESS,
            doc: "Rotation error below which a goal is reached, rad (study: 0.1 rad; IGE §1.4: success is the rotation alone, base ShadowHand.yaml 0.1).",
        },
        num(
            "position_tolerance",
            0.0,
            1.0,
            0.0,
            SUCCESS,
            "Position error below which the goal position also counts, m; 0 = position is not part of success (IGE §1.4; position enters the reward as -α·d). Gymnasium-Robotics uses 0.01.",
        ),
        pos(
            "fall_distance",
            0.24,
            SUCCESS,
            "Drop when the object is this far from the target position, m (IGE §1.2 fallDistance).",
        ),
        num(
            "drop_below_palm",
            0.0,
            1.0,
            0.05,
            SUCCESS,
            "Drop when the object centre falls this far below the palm surface, m (ours: with the hand facing up a ball that rolls off falls below the palm long before it is 0.24 m away).",
        ),
        num("dist_reward_scale", 0.0, INF, 10.0, REWARD, "α (IGE §1.2 distRewardScale -10)."),
        num("rot_reward_scale", 0.0, INF, 1.0, REWARD, "β (IGE §1.2 rotRewardScale 1.0)."),
        choice(
            "dist_reward_form",
            &["linear", "progress"],
            "linear",
            REWARD,
            "`linear`: -α·d every step (the study's and IGE §1.4's); `progress`: α·(d_prev - d), the position error the step removed (potential-based, as the `progress` rotation term: holding still costs nothing, so that a held ball is worth more than a dropped one under a progress rotation reward; docs/environment.md, \"What the reward pays for\").",
        ),
        choice(
            "rot_reward_form",
            &["linear", "inverse", "progress"],
            "inverse",
            REWARD,
            "`inverse`: IGE §1.4's +β / (|r| + rot_eps), what the study's code base (IsaacGymEnvs) computes; `linear`: the study's equation as printed, -β·r, under which dropping the ball at once is worth more than holding it (unlearnable at the study's scales; docs/environment.md); `progress`: β·(r_prev - r), the rotation error the step removed (OpenAI 2018's d_t - d_t+1, potential-based).",
        ),
        pos("rot_eps", 0.1, REWARD, "ε of the inverse form (IGE §1.2 rotEps)."),
        num("action_penalty_scale", 0.0, INF, 0.0002, REWARD, "γ (IGE §1.2 actionPenaltyScale -0.0002)."),
        num(
            "success_bonus",
            0.0,
            INF,
            250.0,
            REWARD,
            "S, added at the step a goal is reached (IGE §1.2 reachGoalBonus).",
        ),
        num("fall_penalty", 0.0, INF, 50.0, REWARD, "F, subtracted at a drop (IGE §1.2 fallPenalty -50)."),
        num(
            "timeout_penalty",
            0.0,
            INF,
            25.0,
            REWARD,
            "Subtracted when a goal times out (IGE §1.4: 0.5 × fall penalty when max successes > 0).",
        ),
        pos(
            "action_scale",
            1.0 / 3.0,
            ACTIONS,
            "Relative control: target += action_scale × a rad per step, a in [-1, 1], then clipped to the actuator range (IGE §1.7 relative mode: dofSpeedScale 20 × dt 1/60 = 0.333 rad per step; the study: 'desired joint angles relative to the current ones').",
        ),
        Setting {
            key: "action_ema",
            kind: Kind::Float { min: 0.0, max: 1.0, min_open: true },
            default: Default::Float(1.0),
            group: ACTIONS,
            doc: "Moving average of actions, a_s = ema·a + (1 - ema)·a_s,prev; 1 = off (IGE §1.2 uses 0.3 on absolute targets).",
        },
        num(
            "hand_pose_noise",
            0.0,
            1.0,
            0.2,
            RESET,
            "Initial hand joints = the open pose + this fraction of U(lower, upper) per joint, clipped to the limits (IGE §1.2 resetDofPosRandomInterval 0.2, §1.6).",
        ),
        num(
            "hand_mcp_flex",
            0.0,
            1.571,
            0.3,
            RESET,
            "Flexion of the four fingers' MCP joints (J2) in the open pose, rad (ours: on the flat hand a 10 cm ball rolls off over the fingers in 29 of 32 drops within 5 s; 0.3 rad, a slightly cupped open hand, keeps it; docs/environment.md).",
        ),
        num(
            "object_pos_noise",
            0.0,
            0.1,
            0.01,
            RESET,
            "Uniform noise on the object's spawn position per axis, m (IGE §1.2 resetPositionNoise).",
        ),
        num(
            "spawn_clearance",
            0.0,
            0.2,
            0.01,
            RESET,
            "Height of the object's lowest point above the palm surface at spawn, m (the study: 'dropped slightly above it').",
        ),
        b(
            "random_object_rotation",
            true,
            RESET,
            "Initial object orientation uniform on SO(3) (IGE §1.6 uses rotations about x then y).",
        ),
        Setting {
            key: "goal_pos_range",
            kind: Kind::Box3 { bound: 0.2 },
            default: Default::Unset,
            group: RESET,
            doc: "Target position = the object's nominal resting point + U(range) per world axis, m; unset = the object's measured hold region (`hold_region` in `mjcf/objects.toml`: where it comes to rest on the hand under the reset distribution). GR §2.4 uses [[-0.04, 0.04], [-0.06, 0.02], [0, 0.06]] for the egg, out of reach of a resting ball.",
        },
        choice(
            "goal_rotation",
            &["uniform", "near", "axis"],
            "uniform",
            RESET,
            "`uniform`: target orientations uniform on SO(3) (the study: 'randomly sampled'; IGE §1.6). `near`: the object's current orientation turned by an angle U(`goal_angle_range`) about a uniformly random axis; `axis`: the same about the fixed world axis `goal_axis`, always the same way round (easier rungs of the learning ladder, docs/training.md).",
        ),
        range(
            "goal_angle_range",
            0.0,
            PI,
            0.0,
            PI,
            RESET,
            "Angle of `near` and `axis` targets from the object's orientation when they are drawn, rad.",
        ),
        Setting {
            key: "goal_axis",
            kind: Kind::Vec3,
            default: Default::Vec3([0.0, 0.0, 1.0]),
            group: RESET,
            doc: "World axis of `axis` targets (normalised; +z is up, out of the palm).",
        },
        choice(
            "obs_space",
            OBS_SPACES,
            "study",
            OBS,
            "Base observation: `study` (52: fingertips 15, object position 3 and orientation 4, target position 3, object - target 3, relative orientation 4, last action 20; our decomposition of the study's '52-dimensional' space), `study_joints` (100: + 24 joint angles + 24 joint velocities × `joint_vel_scale`), `openai` (42, IGE §1.3), `blind` (38: fingertips 15, target position 3, last action 20; no object position or orientation at all, the poorest vision: only touch and the hand's own state tell the policy where the object is).",
        ),
        choice(
            "position_points",
            POSITION_POINTS,
            "fingertips",
            OBS,
            "The five points of the position block: `fingertips` = origins of the distal body frames (IGE §1.3), `tip_sites` = OpenAI's `robot0:S_*tip` marker sites (2.6 cm further out), or a row of region centres (`distal`, `middle`, `proximal`, `palm`), which the latitude design sets per configuration so that positions move with the touch sensors, as the study did.",
        ),
        choice(
            "touch",
            TOUCH_MODES,
            "skin",
            OBS,
            "What a region feels: `skin` = every contact on the link's skin, finger on finger included (as a real skin does); `object` = the link's own contacts with the object only (from MuJoCo's contact list, about 15 % slower per env step); `object_native` = native sensors with `body2 = object`, fast but a contact where the boxes of neighbouring links overlap counts twice. With an exploring policy most of the skin's force is self-contact (docs/environment.md).",
        ),
        pos(
            "tactile_force_scale",
            0.2,
            OBS,
            "Observation = force (N) × this (ours: with `clip_obs` 10 the observation holds forces up to 50 N; under the study's initial policy region forces reach about 25 N, so 1 would clip them at 10 N; `python_worker/benchmarks/resting_signal.py`, docs/environment.md. IGE §1.3 scales fingertip force-torque by 10 and clips at 5, which would saturate at 0.5 N).",
        ),
        pos(
            "tactile_torque_scale",
            20.0,
            OBS,
            "Observation = torque about the region centre (N·m) × this (1 N at 1 cm → 0.2, as the force).",
        ),
        num(
            "tactile_noise_force",
            0.0,
            INF,
            0.01,
            OBS,
            "Zero-mean Gaussian noise on each region force component, N (the study adds zero-mean Gaussian noise without a value; ours: 0.01 N, below the resting readings of every catalog object, the 4 cm golf ball's included (median 0.05 N per touching region); `resting_signal.py`, docs/environment.md).",
        ),
        num(
            "tactile_noise_torque",
            0.0,
            INF,
            0.0001,
            OBS,
            "Zero-mean Gaussian noise on each region torque component, N·m (0.01 N at 1 cm).",
        ),
        b(
            "tactile_average",
            false,
            OBS,
            "Average region wrenches over the control step's physics steps instead of the last one's (about 20 % slower per env step).",
        ),
        pos(
            "joint_vel_scale",
            0.2,
            OBS,
            "Joint and object angular velocities in observations and the critic's state (IGE §1.3 vel_obs_scale 0.2).",
        ),
        num(
            "clip_obs",
            0.0,
            INF,
            10.0,
            OBS,
            "Observations are clipped to ±clip_obs; 0 = off (IGE §1.2 clipObservations 5.0).",
        ),
        choice(
            "tactile_encoding",
            TACTILE_ENCODINGS,
            "wrench6",
            SENSE,
            "What each region's sensor reports in its 6 observation slots (unused slots 0, so every encoding trains the same network): `wrench6` = force and torque in the site frame (a six-axis load cell); `force3` = the force, torques 0 (a three-axis force sensor); `normal` = the pressing force along the region's inward surface normal (+y of the site frame, +x on THdis and THprox), at least 0, in slot 0 (a pressure sensor, FSR); `magnitude` = |F| in slot 0; `binary` = 1 in slot 0 when |F| > `tactile_threshold`, else 0, unscaled (a contact switch).",
        ),
        pos(
            "tactile_threshold",
            0.1,
            SENSE,
            "Force above which a `binary` sensor reads 1, N (ours: about twice the golf ball's median resting reading per region, 0.057 N, and ten deviations of the default noise).",
        ),
        num(
            "tactile_range",
            0.0,
            INF,
            0.0,
            SENSE,
            "Saturation, N: force readings are clipped to ±range (`normal` and `magnitude` to [0, range]); torques and `binary` are not; 0 = none.",
        ),
        num(
            "tactile_resolution",
            0.0,
            INF,
            0.0,
            SENSE,
            "Quantisation step of force readings, N (round to the nearest multiple, after saturation); torques and `binary` are not quantised; 0 = none.",
        ),
        Setting {
            key: "tactile_latency",
            kind: Kind::Int { min: 0, max: 20 },
            default: Default::Int(0),
            group: SENSE,
            doc: "Delay of the tactile observation in control steps: the policy sees the reading of k steps ago (of the episode's first step while the episode is younger than k); 0 = none.",
        },
        b("randomize_mass", true, DR, "Randomise the object's mass."),
        range("mass_range", 0.01, 100.0, 0.5, 1.5, DR, "Object mass × U(range) (OpenAI T.1, IGE §1.8)."),
        b("randomize_com", true, DR, "Randomise the object's centre of mass."),
        num(
            "com_range",
            0.0,
            0.05,
            0.005,
            DR,
            "Object centre of mass + U(±com_range) per axis on top of the object's `com_offset`, m (Playground cube ±5 mm; the study: 'non-uniform mass distributions').",
        ),
        b("randomize_friction", true, DR, "Randomise the object's friction."),
        range(
            "friction_range",
            0.01,
            100.0,
            0.7,
            1.3,
            DR,
            "Object sliding friction × U(range) (OpenAI T.1, IGE §1.8).",
        ),
        b("randomize_damping", true, DR, "Randomise the hand's joint damping."),
        range(
            "damping_range",
            0.01,
            100.0,
            0.3,
            3.0,
            DR,
            "Hand joint damping × logU(range), per joint (OpenAI T.1, IGE §1.8).",
        ),
        b("action_noise", true, DR, "Add noise to the actions."),
        choice(
            "action_noise_mode",
            &["target", "integrated"],
            "target",
            DR,
            "Where the action noise enters under relative control: `target` = the joint targets sent to the actuators this step are the commanded targets + action_scale × (noise + offset), clipped, and the noise is not integrated into the commanded targets (the hand jitters about where the policy put it); `integrated` = the noise is added to the action before it is integrated (IGE §1.8's noise, made for absolute targets: under relative control it random-walks the targets, 0.45 rad rms after 150 zero-action steps; docs/environment.md).",
        ),
        num(
            "action_noise_std",
            0.0,
            INF,
            0.05,
            DR,
            "Gaussian action noise per step, in action units (IGE §1.8 uncorrelated 0.05).",
        ),
        num(
            "action_noise_corr_std",
            0.0,
            INF,
            0.015,
            DR,
            "Gaussian action offset drawn per episode, in action units (IGE §1.8 correlated 0.015).",
        ),
        b("gravity_noise", true, DR, "Perturb gravity per episode."),
        num("gravity_noise_std", 0.0, INF, 0.4, DR, "Gravity + N(0, std) per axis, m/s² (OpenAI T.1, IGE §1.8)."),
        b("random_forces", true, DR, "Push the object at random."),
        range(
            "force_prob_range",
            0.0,
            1.0,
            0.001,
            0.1,
            DR,
            "Per-step probability of a new random push, drawn logU(range) per episode (IGE §1.2).",
        ),
        num(
            "force_scale",
            0.0,
            INF,
            1.0,
            DR,
            "Push = N(0, 1) × object mass × force_scale per world axis, N (IGE §1.7; OpenAI 1 m/s² × mass).",
        ),
        Setting {
            key: "force_decay",
            kind: Kind::Float { min: 0.0, max: 1.0, min_open: true },
            default: Default::Float(0.99),
            group: DR,
            doc: "The push decays by this factor per `force_decay_interval` (IGE §1.2, OpenAI 0.99 per 80 ms).",
        },
        pos("force_decay_interval", 0.08, DR, "Seconds per decay step of the push (IGE §1.2)."),
        b(
            "obs_noise",
            true,
            DR,
            "Add noise to the observed fingertip and object positions (the study: 'Gaussian noise in the object and fingertip position').",
        ),
        num(
            "fingertip_noise_std",
            0.0,
            INF,
            0.002,
            DR,
            "Fingertip position noise per step, m (OpenAI T.7 uncorrelated).",
        ),
        num(
            "fingertip_noise_corr_std",
            0.0,
            INF,
            0.001,
            DR,
            "Fingertip position offset per episode, m (OpenAI T.7 correlated).",
        ),
        num(
            "object_pos_noise_std",
            0.0,
            INF,
            0.001,
            DR,
            "Object position noise per step, m (OpenAI T.7 uncorrelated).",
        ),
        num(
            "object_pos_noise_corr_std",
            0.0,
            INF,
            0.005,
            DR,
            "Object position offset per episode, m (OpenAI T.7 correlated).",
        ),
        Setting {
            key: "physics_dt",
            kind: Kind::Float { min: 0.0, max: 0.01, min_open: true },
            default: Default::Float(MODEL_TIMESTEP),
            group: ENGINE,
            doc: "Seconds per physics step (the scene's `<option timestep>`; Gymnasium-Robotics' 0.002); `control_dt` must be a whole multiple. `python_worker/benchmarks/step_cost.py` compares other steps with this one; docs/gpu.md has what was checked.",
        },
        choice(
            "integrator",
            INTEGRATORS,
            "euler",
            ENGINE,
            "MuJoCo's integrator (`<option integrator>`): `euler` (Gymnasium-Robotics') or `implicitfast` (implicit in the velocity-dependent forces, for longer physics steps).",
        ),
        choice(
            "physics",
            PHYSICS_BACKENDS,
            "mujoco",
            ENGINE,
            "The physics engine: `mujoco` = MuJoCo's C engine, one `MjData` per env on the CPU (float64, bit-exact resume); `warp` = MuJoCo Warp, every env in one batched model on `device` (float32; on a GPU not bit-deterministic). Same scene and sensors; `touch = \"object\"` needs `mujoco` (docs/gpu.md).",
        ),
        choice(
            "device",
            DEVICES,
            "cpu",
            ENGINE,
            "Where the learner's networks and, with `physics = \"warp\"`, the physics run: `cpu` or `cuda` (the first GPU the run is given; Slurm and the local backend hand each run its own, docs/gpu.md).",
        ),
    ],
};

const NET: &str = "Network";
const PPO: &str = "PPO";
const NORM: &str = "Normalisation and scaling";
const RUN: &str = "Execution";

/// The study's network (OpenAI 2018's): `learner.dense_units` of the Dense+ReLU layer.
pub const STUDY_DENSE_UNITS: i64 = 1024;
/// The study's network: `learner.lstm_units`.
pub const STUDY_LSTM_UNITS: i64 = 512;

/// The learner (`[learner]`): rl_games' recurrent PPO. Defaults follow IsaacGymEnvs'
/// `ShadowHandPPOAsymmLSTM.yaml` except the network, which follows the study (docs/training.md has
/// the table of every setting against the recipe).
pub const LEARNER: Schema = Schema {
    section: "learner",
    added: &[],
    settings: &[
        int(
            "dense_units",
            1,
            256,
            NET,
            "Units of the Dense+ReLU layer between the normalised input and the LSTM (the study: 'an additional hidden layer (ReLU) after the inputs', 1024 as in OpenAI 2018; 256 is the CPU default).",
        ),
        int("lstm_units", 1, 256, NET, "LSTM units (the study's OpenAI network: 512; 256 is the CPU default)."),
        int("lstm_layers", 1, 1, NET, "Stacked LSTM layers (IGE 1)."),
        b(
            "lstm_layer_norm",
            false,
            NET,
            "LayerNorm on the LSTM output (IGE `rnn.layer_norm: True` with its LSTM-first network; the study's dense-then-LSTM network does not name it).",
        ),
        b(
            "asymmetric_critic",
            true,
            NET,
            "A separate value network (same sizes) on the privileged state, the same for every configuration of a sweep, instead of a value head on the policy's trunk (IGE `central_value_config`; docs/training.md lists what it sees).",
        ),
        int("seq_length", 1, 4, PPO, "Truncated-BPTT window in steps (IGE `seq_length: 4`)."),
        num("gamma", 0.0, 1.0, 0.998, PPO, "Discount (IGE 0.998)."),
        num("tau", 0.0, 1.0, 0.95, PPO, "GAE λ (IGE 0.95)."),
        pos("learning_rate", 1e-4, PPO, "Initial Adam learning rate, policy and value network (IGE 1e-4 both)."),
        choice(
            "lr_schedule",
            &["adaptive", "linear", "constant"],
            "adaptive",
            PPO,
            "`adaptive`: divide by 1.5 when the KL exceeds 2 × `kl_threshold`, multiply by 1.5 below half of it (IGE `lr_schedule: adaptive`); `linear` or `constant`.",
        ),
        pos("kl_threshold", 0.016, PPO, "Target KL of the adaptive schedule (IGE 0.016)."),
        choice(
            "lr_update",
            &["standard", "legacy"],
            "standard",
            PPO,
            "When the adaptive schedule acts (rl_games `schedule_type`): `standard` after every mini-epoch on its mean KL (IGE `schedule_type: standard`), `legacy` after every minibatch (rl_games' default).",
        ),
        int(
            "num_minibatches",
            1,
            4,
            PPO,
            "Policy minibatches per mini-epoch; minibatch = horizon × num_envs / this (IGE 16384 of 65536 transitions = 4).",
        ),
        int(
            "critic_minibatches",
            1,
            2,
            PPO,
            "Value-network minibatches per mini-epoch (IGE `central_value_config.minibatch_size` 32768 of 65536 = 2).",
        ),
        int("mini_epochs", 1, 4, PPO, "Passes over the rollout per epoch, both networks (IGE 4)."),
        pos("e_clip", 0.2, PPO, "PPO ratio clip (IGE 0.2)."),
        b("clip_value", true, PPO, "Clip the value update like the ratio (IGE True)."),
        num("entropy_coef", 0.0, INF, 0.0, PPO, "Entropy bonus (IGE 0.0)."),
        num("critic_coef", 0.0, INF, 4.0, PPO, "Value-loss weight (IGE 4; rl_games multiplies it by 0.5)."),
        pos("grad_norm", 1.0, PPO, "Gradient-norm clip (IGE 1.0)."),
        b("truncate_grads", true, PPO, "Clip gradients to `grad_norm` (IGE True)."),
        num("bounds_loss_coef", 0.0, INF, 1e-4, PPO, "Penalty on action means beyond ±1.1 (IGE 0.0001)."),
        b(
            "normalize_input",
            true,
            NORM,
            "Running mean/std normalisation of observations and of the critic's state (IGE True).",
        ),
        b("normalize_value", true, NORM, "Running mean/std normalisation of value targets (IGE True)."),
        b("normalize_advantage", true, NORM, "Per-batch advantage normalisation (IGE True)."),
        b(
            "value_bootstrap",
            true,
            NORM,
            "Bootstrap the value at time-outs (rl_games default True; IGE does not set it).",
        ),
        pos(
            "reward_scale",
            0.01,
            NORM,
            "Reward multiplier seen by the learner (IGE `reward_shaper.scale_value` 0.01); reported returns are unscaled.",
        ),
        num(
            "sigma_init",
            -20.0,
            20.0,
            0.0,
            NORM,
            "Initial log standard deviation of the state-independent Gaussian policy (IGE `fixed_sigma: True`, `sigma_init` const 0, so std 1).",
        ),
        int(
            "torch_threads",
            1,
            1,
            RUN,
            "Torch intra-op threads; 1 on shared machines (2 threads collapse under contention, notes in docs/training.md).",
        ),
        Setting {
            key: "extra",
            kind: Kind::Table,
            default: Default::EmptyTable,
            group: RUN,
            doc: "Raw rl_games `config` keys merged last (an escape hatch, e.g. `{ zero_rnn_on_done = false }`); not checked.",
        },
    ],
};

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn map(v: Value) -> Map<String, Value> {
        v.as_object().cloned().unwrap_or_default()
    }

    #[test]
    fn warp_physics_refuses_host_contact_touch() {
        let e = TASK.resolve(&map(json!({"physics": "warp", "touch": "object"}))).unwrap_err();
        assert_eq!(e.key, "touch");
        assert!(e.message.contains("needs task.physics = \"mujoco\""), "{}", e.message);
        assert!(TASK.resolve(&map(json!({"physics": "warp", "touch": "skin", "device": "cuda"}))).is_ok());
        assert!(TASK.resolve(&map(json!({"device": "gpu"}))).unwrap_err().message.contains("`cuda`"));
    }

    #[test]
    fn defaults_are_valid_and_complete() {
        for schema in [TASK, LEARNER] {
            let d = schema.resolve(&Map::new()).expect("defaults resolve");
            assert_eq!(d.len(), schema.settings.len());
            schema.check_complete(&d).expect("complete");
            for s in schema.settings {
                assert!(s.doc.ends_with('.'), "{}: {}", s.key, s.doc);
            }
        }
    }

    #[test]
    fn unknown_keys_wrong_types_and_bounds_are_named() {
        let e = TASK.resolve(&map(json!({"control_hz": 20}))).unwrap_err();
        assert!(e.message.contains("unknown task setting `control_hz`"), "{e}");
        let e = TASK.resolve(&map(json!({"succes_tolerance": 0.2}))).unwrap_err();
        assert!(e.message.contains("did you mean `success_tolerance`"), "{e}");
        let e = TASK.resolve(&map(json!({"success_tolerance": "big"}))).unwrap_err();
        assert!(e.message.contains("expects a number"), "{e}");
        let e = TASK.resolve(&map(json!({"hand_pose_noise": 2.0}))).unwrap_err();
        assert!(e.message.contains("at most 1"), "{e}");
        let e = TASK.resolve(&map(json!({"touch": "skn"}))).unwrap_err();
        assert!(e.message.contains("did you mean `skin`"), "{e}");
        let e = TASK.resolve(&map(json!({"tactile_encoding": "binry"}))).unwrap_err();
        assert!(e.message.contains("did you mean `binary`"), "{e}");
        let e = TASK.resolve(&map(json!({"tactile_latency": 1.5}))).unwrap_err();
        assert!(e.message.contains("expects an integer"), "{e}");
        assert!(TASK.resolve(&map(json!({"tactile_range": -1.0}))).unwrap_err().message.contains("at least 0"));
        let e = TASK.resolve(&map(json!({"control_dt": 0.003}))).unwrap_err();
        assert!(e.message.contains("multiple of the model timestep"), "{e}");
        let e = TASK.resolve(&map(json!({"physics_dt": 0.004}))).unwrap_err();
        assert!(e.message.contains("task.physics_dt = 0.004"), "{e}");
        assert!(TASK.resolve(&map(json!({"physics_dt": 0.005, "integrator": "implicitfast"}))).is_ok());
        let e = TASK.resolve(&map(json!({"goal_angle_range": [0.8, 0.4]}))).unwrap_err();
        assert!(e.message.contains("lo <= hi"), "{e}");
        let e = LEARNER.resolve(&map(json!({"lstm_units": 2.5}))).unwrap_err();
        assert!(e.message.contains("expects an integer"), "{e}");
    }

    #[test]
    fn integers_are_numbers_and_boxes_can_be_unset() {
        let r = TASK
            .resolve(&map(json!({"success_bonus": 100, "goal_pos_range": [[0, 0], [-0.01, 0.01], [0, 0]]})))
            .expect("valid");
        assert_eq!(r["success_bonus"], json!(100.0));
        assert_eq!(r["goal_pos_range"], json!([[0.0, 0.0], [-0.01, 0.01], [0.0, 0.0]]));
        assert_eq!(TASK.defaults()["goal_pos_range"], Value::Null);
        let mut incomplete = r.clone();
        incomplete.remove("touch");
        assert!(TASK.check_complete(&incomplete).unwrap_err().message.contains("task.touch is missing"));
    }

    #[test]
    fn budget_split_is_checked() {
        let l = LEARNER.defaults();
        check_budget(&l, 64, 16).expect("the CPU default splits");
        let mut three = l.clone();
        three.insert("num_minibatches".into(), json!(3));
        assert!(check_budget(&three, 64, 16).unwrap_err().message.contains("num_minibatches"));
        assert!(check_budget(&l, 64, 6).unwrap_err().message.contains("seq_length"));
        let mut one = l.clone();
        one.insert("critic_minibatches".into(), json!(3));
        assert!(check_budget(&one, 64, 16).unwrap_err().message.contains("critic_minibatches"));
    }

    #[test]
    fn reference_lists_every_key() {
        for schema in [TASK, LEARNER] {
            let md = reference_markdown(&schema);
            for s in schema.settings {
                assert!(md.contains(&format!("| `{}` |", s.key)), "{}", s.key);
            }
        }
    }
}
