//! Experiment plans: the TOML a researcher writes, parsed in two stages (a raw layer that rejects
//! unknown keys with their location, `raw`, then a validated [`Plan`]) and expanded into run
//! specs. Every field is documented once in [`reference::REFERENCE`] and the settings schemas
//! ([`crate::settings`]); `docs/plan.md` is generated from both.

pub mod defaults;
mod error;
mod raw;
pub mod reference;
mod sensing;
mod slurm;

pub use error::PlanError;
pub use reference::{FieldDoc, REFERENCE, reference_markdown};
pub use sensing::{SENSING_KEYS, SensingModel, sensor_cost};
pub use slurm::{SLURM_RESERVED_OPTIONS, SlurmSettings};

use crate::config::{ConfigRecord, PlannedConfig, TactileConfig};
use crate::design::{self, DesignConfig};
use crate::objects;
use crate::regions::{self, Group};
use crate::settings::{self, Schema};
use crate::spec::{Budget, DEFAULT_BUDGET, ObjectSpec, RunSpec};
use crate::suggest;
use error::Ctx;
use raw::{RawBudget, RawObject, RawPlan, RawRegime, RawSettings, RawSweep};
use serde_json::{Map, Value};
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Training env steps per second and core at the CPU default network (dense 256, LSTM 256) with the
/// separate value network, 64 envs, used to estimate core-hours. Conservative: measured 330 on the
/// 2-core development machine while two other trainings ran (load average 3.1 to 3.4, 2026-12-15),
/// about twice that on a quiet core.
pub const TRAIN_STEPS_PER_CORE_S: f64 = 400.0;
/// Throughput at the study's network (dense 1024, LSTM 512) relative to the CPU default, measured
/// in the same invocation: 180 against 330 steps/s.
pub const STUDY_NETWORK_FACTOR: f64 = 180.0 / 330.0;
/// Throughput without the separate value network relative to with it, same invocation: 430
/// against 330 steps/s (CPU default network).
pub const NO_CRITIC_FACTOR: f64 = 430.0 / 330.0;

/// Where the runs of a sweep execute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendKind {
    /// Worker processes on this machine.
    Local,
    /// Job arrays on a Slurm cluster.
    Slurm,
}

/// `[sweep]` after validation.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSettings {
    /// Sweep name.
    pub name: String,
    /// Directory holding sweep stores.
    pub results_dir: PathBuf,
    /// Backend.
    pub backend: BackendKind,
    /// Workers at once (0: one per core).
    pub jobs: usize,
    /// Runs that share one GPU at once on the local backend (runs with `task.device = "cuda"`).
    pub runs_per_gpu: usize,
    /// Attempts per run.
    pub max_attempts: u32,
    /// Silence timeout in seconds.
    pub silence_timeout_s: u64,
}

/// An observation regime of a plan (`[[regime]]`): task settings every configuration also runs
/// under.
#[derive(Debug, Clone, PartialEq)]
pub struct Regime {
    /// Label.
    pub label: String,
    /// Task settings over the sweep's (only those the regime sets).
    pub task: Map<String, Value>,
}

/// A validated plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The file it came from.
    pub source: PathBuf,
    /// Its text (copied into the store).
    pub text: String,
    /// SHA-256 of the text.
    pub hash: String,
    /// `[sweep]`.
    pub sweep: SweepSettings,
    /// `[slurm]` (defaults when the plan has none).
    pub slurm: SlurmSettings,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// `[budget]`.
    pub budget: Budget,
    /// The task settings of the sweep: `[task]` over the defaults, every key.
    pub task: Map<String, Value>,
    /// The learner settings: `[learner]` over the defaults, every key.
    pub learner: Map<String, Value>,
    /// Objects.
    pub objects: Vec<ObjectSpec>,
    /// Configurations, explicit ones first, then those of the designs (an adaptive design's
    /// first round; later rounds are added with [`Plan::add_round`]).
    pub configs: Vec<PlannedConfig>,
    /// The adaptive design, if the plan has one.
    pub adaptive: Option<design::AdaptiveParams>,
    /// Observation regimes in plan order (empty: the sweep's `[task]` alone).
    pub regimes: Vec<Regime>,
    /// Sensing models in plan order (empty: the sweep's `[task]` alone); never beside regimes.
    pub sensing: Vec<SensingModel>,
    /// Tactile slots of every run.
    pub tactile_slots: usize,
    /// Whether `sweep.tactile_slots` sets them (else they follow the largest configuration).
    pub tactile_slots_set: bool,
}

pub(crate) fn positive(
    ctx: &Ctx,
    v: &Option<Spanned<i64>>,
    default: i64,
    what: &str,
    min: i64,
) -> Result<u64, PlanError> {
    match v {
        None => Ok(default as u64),
        Some(s) if *s.get_ref() >= min => Ok(*s.get_ref() as u64),
        Some(s) => Err(ctx.at(s, format!("{what} must be at least {min}, found {}", s.get_ref()))),
    }
}

impl Plan {
    /// Read and validate a plan file.
    pub fn load(path: &Path) -> Result<Plan, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlanError {
            file: path.to_path_buf(),
            line: None,
            column: None,
            message: format!("cannot read the plan: {e}"),
            snippet: None,
        })?;
        Plan::parse(path, &text)
    }

    /// Validate a plan text; `file` is only used in messages.
    pub fn parse(file: &Path, text: &str) -> Result<Plan, PlanError> {
        let ctx = Ctx { file, text };
        let raw: RawPlan =
            toml::from_str(text).map_err(|e| ctx.err(e.span(), with_did_you_mean(e.message().trim())))?;
        let (sweep, seeds) = parse_sweep(&ctx, &raw.sweep)?;
        let slurm = slurm::parse_slurm(&ctx, raw.slurm)?;
        let budget = parse_budget(&ctx, &raw.budget)?;
        let task = parse_settings(&ctx, settings::TASK, raw.task.as_ref())?;
        let learner = parse_settings(&ctx, settings::LEARNER, raw.learner.as_ref())?;
        settings::check_budget(&learner, budget.num_envs, budget.horizon).map_err(|e| {
            let at = raw.learner.as_ref().and_then(|t| t.keys().find(|k| k.get_ref() == &e.key)).map(Spanned::span);
            ctx.err(at.or(Some(raw.budget.epochs.span())), e.message)
        })?;
        let objects = parse_objects(&ctx, raw.object)?;
        let (configs, adaptive) =
            parse_configs(&ctx, raw.config.unwrap_or_default(), raw.design.unwrap_or_default(), objects.len())?;
        let tactile_slots = parse_slots(&ctx, &raw.sweep, &configs)?;
        let tactile_slots_set = raw.sweep.tactile_slots.as_ref().is_some_and(|s| *s.get_ref() != 0);
        let regimes = parse_regimes(&ctx, raw.regime.unwrap_or_default(), &task)?;
        if adaptive.is_some() && !regimes.is_empty() {
            return Err(ctx.err(None, "an `adaptive` design chooses its rounds from one set of results; a plan with [[regime]] tables cannot hold one: make one plan per regime"));
        }
        let sensing_tables = raw.sensing.unwrap_or_default();
        let first_sensing = sensing_tables.first().map(|s| s.encoding.span());
        let sensing = sensing::parse_sensing(&ctx, sensing_tables, &task)?;
        if !sensing.is_empty() && (adaptive.is_some() || !regimes.is_empty()) {
            let other = if adaptive.is_some() { "an `adaptive` design" } else { "[[regime]] tables" };
            return Err(ctx.err(first_sensing, format!("a plan crosses its configurations with one axis: [[sensing]] tables cannot stand beside {other}; make one plan per regime (each with the same [[sensing]] tables)")));
        }
        Ok(Plan {
            source: file.to_path_buf(),
            text: text.to_string(),
            hash: crate::hash::sha256_hex(text.as_bytes()),
            sweep,
            slurm,
            seeds,
            budget,
            task,
            learner,
            objects,
            configs,
            adaptive,
            regimes,
            sensing,
            tactile_slots,
            tactile_slots_set,
        })
    }

    /// The runs, in queue order: seed by seed (so every configuration gets a first seed early),
    /// within a seed object by object, then regime by regime (or sensing model by sensing model),
    /// baselines first. A configuration without touch runs once per seed and object in a plan with
    /// sensing models, under the sweep's `[task]`: it has no sensor to model.
    pub fn expand(&self) -> Vec<RunSpec> {
        let mut ordered: Vec<&PlannedConfig> = self.configs.iter().filter(|c| c.baseline).collect();
        ordered.extend(self.configs.iter().filter(|c| !c.baseline));
        // The cells of the axis: (regime label, sensing label, settings over the sweep's).
        type Cell<'a> = (Option<&'a str>, Option<&'a str>, Option<&'a Map<String, Value>>);
        let mut cells: Vec<Cell<'_>> = Vec::new();
        cells.extend(self.regimes.iter().map(|r| (Some(r.label.as_str()), None, Some(&r.task))));
        cells.extend(self.sensing.iter().map(|s| (None, Some(s.label.as_str()), Some(&s.task))));
        if cells.is_empty() {
            cells.push((None, None, None));
        }
        let mut runs = Vec::new();
        for &seed in &self.seeds {
            for object in &self.objects {
                for (k, (regime, sensing, over)) in cells.iter().enumerate() {
                    for c in &ordered {
                        let untouched = sensing.is_some() && c.config.is_empty();
                        if untouched && k > 0 {
                            continue;
                        }
                        let over = if untouched { None } else { *over };
                        let mut spec = RunSpec::new(
                            &self.sweep.name,
                            ConfigRecord::new(c.config, c.label.as_deref()),
                            self.tactile_slots,
                            object.clone(),
                            seed,
                            self.budget.clone(),
                            self.config_task(over, c),
                            self.learner.clone(),
                        );
                        spec.regime = regime.map(str::to_string);
                        spec.sensing = if untouched { None } else { sensing.map(str::to_string) };
                        runs.push(spec);
                    }
                }
            }
        }
        runs
    }

    /// Add the configurations of an adaptive design's later round (those not in the plan yet);
    /// [`Plan::expand`] then holds their runs too. Returns how many were new.
    pub fn add_round(&mut self, configs: &[TactileConfig]) -> usize {
        let mut added = 0;
        for c in configs {
            if !self.configs.iter().any(|p| p.config == *c) {
                self.configs.push(PlannedConfig::new(*c, None, false));
                added += 1;
            }
        }
        added
    }

    /// The task settings of configuration `c` under a regime's or sensing model's settings `over`:
    /// the sweep's, those over them, the configuration's own on top.
    fn config_task(&self, over: Option<&Map<String, Value>>, c: &PlannedConfig) -> Map<String, Value> {
        let mut task = self.task.clone();
        if let Some(o) = over {
            task.extend(o.clone());
        }
        task.extend(c.task.clone());
        task
    }

    /// The estimated training env steps per second and core for this plan's learner (two measured
    /// network sizes: the CPU default and anything larger is costed as the study's).
    pub fn train_steps_per_core_s(&self) -> f64 {
        let units = |k: &str| self.learner.get(k).and_then(Value::as_u64).unwrap_or(256);
        let large = units("dense_units") * units("lstm_units") > 256 * 256;
        let critic = self.learner.get("asymmetric_critic").and_then(Value::as_bool).unwrap_or(true);
        TRAIN_STEPS_PER_CORE_S
            * if large { STUDY_NETWORK_FACTOR } else { 1.0 }
            * if critic { 1.0 } else { NO_CRITIC_FACTOR }
    }

    /// Does any run of the plan train on `task.device = "cuda"`?
    pub fn uses_cuda(&self) -> bool {
        let cuda = |t: &Map<String, Value>| t.get("device").and_then(Value::as_str) == Some("cuda");
        cuda(&self.task) || self.configs.iter().any(|c| cuda(&c.task)) || self.regimes.iter().any(|r| cuda(&r.task))
    }

    /// Whether a run of the plan steps MuJoCo Warp on Warp's CPU device (`physics = "warp"` with
    /// `device` not `cuda`, a configuration's settings over the plan's).
    pub fn uses_warp_on_cpu(&self) -> bool {
        let get = |c: &Map<String, Value>, k: &str| {
            c.get(k).or_else(|| self.task.get(k)).and_then(Value::as_str).map(str::to_string)
        };
        let on_cpu = |c: &Map<String, Value>| {
            get(c, "physics").as_deref() == Some("warp") && get(c, "device").as_deref() != Some("cuda")
        };
        if self.configs.is_empty() {
            return on_cpu(&Map::new());
        }
        self.configs.iter().any(|c| on_cpu(&c.task))
    }

    /// Directory of this sweep's store.
    pub fn store_dir(&self) -> PathBuf {
        self.sweep.results_dir.join(&self.sweep.name)
    }

    /// Scale the budget for a try on one machine: `epochs` and `num_envs` replace the plan's.
    pub fn scale_budget(&mut self, epochs: Option<u64>, num_envs: Option<u64>) -> Result<(), String> {
        if let Some(e) = epochs {
            self.budget.epochs = e.max(1);
            self.budget.checkpoint_every = self.budget.checkpoint_every.min(self.budget.epochs);
            if self.budget.eval_every > self.budget.epochs {
                self.budget.eval_every = 0;
            }
        }
        if let Some(n) = num_envs {
            self.budget.num_envs = n.max(1);
        }
        settings::check_budget(&self.learner, self.budget.num_envs, self.budget.horizon).map_err(|e| e.message)
    }
}

// ---------------------------------------------------------------------------------------------
// The steps of `Plan::parse`.

fn parse_sweep(ctx: &Ctx, raw: &RawSweep) -> Result<(SweepSettings, Vec<u64>), PlanError> {
    let name = raw.name.get_ref().clone();
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) || name.starts_with('.')
    {
        return Err(ctx.at(&raw.name, format!("sweep name `{name}` must be letters, digits, `-`, `_` or `.`")));
    }
    let backend = match raw.backend.as_ref().map(|b| b.get_ref().as_str()) {
        None | Some("local") => BackendKind::Local,
        Some("slurm") => BackendKind::Slurm,
        Some(other) => {
            let b = raw.backend.as_ref().map(Spanned::span);
            return Err(ctx.err(
                b,
                format!(
                    "unknown backend `{other}`{}; expected `local` or `slurm`",
                    suggest::hint(other, ["local", "slurm"])
                ),
            ));
        }
    };
    let seeds = parse_seeds(ctx, raw.seeds.as_ref())?;
    let sweep = SweepSettings {
        name,
        results_dir: PathBuf::from(raw.results_dir.clone().unwrap_or_else(|| defaults::RESULTS_DIR.into())),
        backend,
        jobs: positive(ctx, &raw.jobs, defaults::JOBS, "sweep.jobs", 0)? as usize,
        runs_per_gpu: positive(ctx, &raw.runs_per_gpu, defaults::RUNS_PER_GPU, "sweep.runs_per_gpu", 1)? as usize,
        max_attempts: positive(ctx, &raw.max_attempts, defaults::MAX_ATTEMPTS, "sweep.max_attempts", 1)? as u32,
        silence_timeout_s: positive(
            ctx,
            &raw.silence_timeout_s,
            defaults::SILENCE_TIMEOUT_S,
            "sweep.silence_timeout_s",
            1,
        )?,
    };
    Ok((sweep, seeds))
}

fn parse_seeds(ctx: &Ctx, raw: Option<&Spanned<Vec<i64>>>) -> Result<Vec<u64>, PlanError> {
    let Some(s) = raw else { return Ok(defaults::SEEDS.to_vec()) };
    if s.get_ref().is_empty() {
        return Err(ctx.at(s, "seeds must list at least one seed"));
    }
    let mut out = Vec::new();
    for v in s.get_ref() {
        if *v < 0 {
            return Err(ctx.at(s, format!("seeds must be non-negative, found {v}")));
        }
        if out.contains(&(*v as u64)) {
            return Err(ctx.at(s, format!("seed {v} is listed twice")));
        }
        out.push(*v as u64);
    }
    Ok(out)
}

fn parse_budget(ctx: &Ctx, b: &RawBudget) -> Result<Budget, PlanError> {
    let d = DEFAULT_BUDGET;
    let budget = Budget {
        epochs: positive(ctx, &Some(b.epochs.clone()), 0, "budget.epochs", 1)?,
        num_envs: positive(ctx, &b.num_envs, d.num_envs as i64, "budget.num_envs", 1)?,
        horizon: positive(ctx, &b.horizon, d.horizon as i64, "budget.horizon", 1)?,
        checkpoint_every: positive(ctx, &b.checkpoint_every, d.checkpoint_every as i64, "budget.checkpoint_every", 1)?,
        eval_every: positive(ctx, &b.eval_every, d.eval_every as i64, "budget.eval_every", 0)?,
        eval_episodes: positive(ctx, &b.eval_episodes, d.eval_episodes as i64, "budget.eval_episodes", 0)?,
    };
    if let Some(e) = &b.eval_every
        && budget.eval_every > budget.epochs
    {
        return Err(ctx.at(e, format!("budget.eval_every ({}) is larger than budget.epochs ({}): no episode would be recorded before the end; use 0 for the end only", budget.eval_every, budget.epochs)));
    }
    if budget.num_envs > 1 << 20 {
        return Err(ctx.at(
            b.num_envs.as_ref().unwrap_or(&b.epochs),
            "budget.num_envs above 1048576 is not a budget one machine can hold",
        ));
    }
    Ok(budget)
}

/// `[task]` or `[learner]` checked against its schema, every error at its key or value; the
/// result holds every setting (defaults filled in).
fn parse_settings(ctx: &Ctx, schema: Schema, raw: Option<&RawSettings>) -> Result<Map<String, Value>, PlanError> {
    let mut overrides = Map::new();
    for (key, value) in raw.into_iter().flatten() {
        let json = serde_json::to_value(value.get_ref())
            .map_err(|e| ctx.at(value, format!("{}.{}: {e}", schema.section, key.get_ref())))?;
        let checked = schema.check(key.get_ref(), &json).map_err(|e| {
            let at = if schema.find(key.get_ref()).is_some() { value.span() } else { key.span() };
            ctx.err(Some(at), e.message)
        })?;
        overrides.insert(key.get_ref().clone(), checked);
    }
    schema.resolve(&overrides).map_err(|e| {
        let at = raw.and_then(|t| t.iter().find(|(k, _)| k.get_ref() == &e.key)).map(|(_, v)| v.span());
        ctx.err(at, e.message)
    })
}

fn parse_objects(ctx: &Ctx, raw: Option<Vec<RawObject>>) -> Result<Vec<ObjectSpec>, PlanError> {
    let Some(raw_objects) = raw else {
        return Err(ctx.err(
            None,
            format!(
                "the plan has no [[object]]; add one, e.g. [[object]] name = \"tennis\" ({})",
                objects::names().collect::<Vec<_>>().join(", ")
            ),
        ));
    };
    let mut objs: Vec<ObjectSpec> = Vec::new();
    for o in &raw_objects {
        let spec = parse_object(ctx, o)?;
        if objs.contains(&spec) {
            return Err(
                ctx.at(&o.name, format!("object `{}` is listed twice with the same settings", o.name.get_ref()))
            );
        }
        objs.push(spec);
    }
    Ok(objs)
}

fn parse_object(ctx: &Ctx, o: &RawObject) -> Result<ObjectSpec, PlanError> {
    let n = o.name.get_ref();
    let Some(kind) = objects::find(n) else {
        return Err(ctx.at(
            &o.name,
            format!(
                "unknown object `{n}`{}; expected one of {}",
                suggest::hint(n, objects::names()),
                objects::names().collect::<Vec<_>>().join(", ")
            ),
        ));
    };
    let mut spec = ObjectSpec::from_kind(kind);
    let need = if kind.shape == crate::ObjectShape::Sphere { 1 } else { 3 };
    if let Some(s) = &o.size {
        let v = s.get_ref();
        if v.len() != need && v.len() != 3 {
            return Err(ctx.at(s, format!("object.size for a {:?} needs {need} value(s)", kind.shape)));
        }
        spec.size = [v[0], *v.get(1).unwrap_or(&0.0), *v.get(2).unwrap_or(&0.0)];
    }
    if let Some(c) = &o.com_offset {
        let v = c.get_ref();
        if v.len() != 3 {
            return Err(ctx.at(c, "object.com_offset needs 3 values"));
        }
        spec.com_offset = [v[0], v[1], v[2]];
    }
    spec.mass = o.mass.as_ref().map_or(spec.mass, |m| *m.get_ref());
    spec.friction = o.friction.as_ref().map_or(spec.friction, |f| *f.get_ref());
    spec.validate().map_err(|e| {
        let span = match e.field {
            "size" => o.size.as_ref().map(Spanned::span),
            "mass" => o.mass.as_ref().map(Spanned::span),
            "com_offset" => o.com_offset.as_ref().map(Spanned::span),
            "friction" => o.friction.as_ref().map(Spanned::span),
            _ => None,
        };
        ctx.err(span.or(Some(o.name.span())), e.to_string())
    })?;
    Ok(spec)
}

/// The listed and generated configurations, and the adaptive design if there is one (at most
/// one, and only on one object: its rounds are chosen from that object's results).
fn parse_configs(
    ctx: &Ctx,
    listed: Vec<raw::RawConfig>,
    designs: Vec<Spanned<raw::RawDesign>>,
    objects: usize,
) -> Result<(Vec<PlannedConfig>, Option<design::AdaptiveParams>), PlanError> {
    let mut configs: Vec<PlannedConfig> = Vec::new();
    let mut seen: Vec<(TactileConfig, Range<usize>)> = Vec::new();
    for c in listed {
        let mut idx = Vec::new();
        for r in &c.regions {
            idx.extend(regions::resolve_name(r.get_ref()).map_err(|m| ctx.at(r, m))?);
        }
        let config = TactileConfig::from_indices(idx);
        let span = c.regions.first().map(Spanned::span).unwrap_or(0..0);
        if let Some((_, first)) = seen.iter().find(|(s, _)| *s == config) {
            let first_line = ctx.err(Some(first.clone()), "").line.unwrap_or(0);
            return Err(
                ctx.err(Some(span), format!("configuration `{config}` is listed twice (first on line {first_line})"))
            );
        }
        seen.push((config, span));
        let baseline = c.baseline.unwrap_or(defaults::BASELINE)
            || config.is_empty()
            || config == TactileConfig::from_indices(Group::Fingertips.members());
        configs.push(PlannedConfig::new(config, c.label, baseline));
    }
    let mut adaptive = None;
    for d in designs {
        let span = d.span();
        let raw = d.into_inner();
        let table: toml::Table = raw.iter().map(|(k, v)| (k.get_ref().clone(), v.get_ref().clone())).collect();
        let dc = DesignConfig::from_table(table).map_err(|e| {
            // At the value the error is about; at the key itself when the key is unknown.
            let place = e.key.as_deref().and_then(|key| {
                raw.iter()
                    .find(|(k, _)| k.get_ref() == key)
                    .map(|(k, v)| if e.unknown_key { k.span() } else { v.span() })
            });
            ctx.err(Some(place.unwrap_or_else(|| span.clone())), e.message)
        })?;
        if let DesignConfig::Adaptive(p) = &dc {
            if adaptive.is_some() {
                return Err(ctx.err(Some(span), "a plan holds at most one `adaptive` design"));
            }
            if objects != 1 {
                return Err(ctx.err(Some(span), format!("an `adaptive` design chooses its rounds from one object's results; this plan has {objects} objects: make one plan per object")));
            }
            adaptive = Some(p.clone());
        }
        for pc in design::generate(&dc).map_err(|m| ctx.err(Some(span.clone()), m))? {
            if !configs.iter().any(|c| c.config == pc.config) {
                configs.push(pc);
            }
        }
    }
    if configs.is_empty() {
        return Err(ctx.err(None, "the plan has no configurations; add [[config]] regions = [...] or a [[design]]"));
    }
    Ok((configs, adaptive))
}

/// serde's "unknown field `x`, expected one of `a`, `b`" with the closest expected field named.
fn with_did_you_mean(message: &str) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else { return message.to_string() };
    let Some((word, expected)) = rest.split_once('`') else { return message.to_string() };
    let fields: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    match suggest::did_you_mean(word, fields.iter().copied()) {
        Some(c) => format!("{message} (did you mean `{c}`?)"),
        None => message.to_string(),
    }
}

/// The `[[regime]]` tables: labels unique and well formed, every setting checked as in `[task]`
/// (at its key or value), each regime's settings over `task` resolved together, no two regimes the
/// same.
fn parse_regimes(ctx: &Ctx, raw: Vec<RawRegime>, task: &Map<String, Value>) -> Result<Vec<Regime>, PlanError> {
    let mut out: Vec<(Regime, Range<usize>)> = Vec::new();
    for r in raw {
        let label = r.label.get_ref().clone();
        if label.is_empty() || !label.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
            return Err(ctx.at(&r.label, format!("regime label `{label}` must be letters, digits, `-`, `_` or `.`")));
        }
        let line_of = |span: &Range<usize>| ctx.err(Some(span.clone()), "").line.unwrap_or(0);
        if let Some((_, first)) = out.iter().find(|(x, _)| x.label == label) {
            return Err(
                ctx.at(&r.label, format!("regime `{label}` is listed twice (first on line {})", line_of(first)))
            );
        }
        let mut overrides = Map::new();
        for (key, value) in r.task.iter().flatten() {
            let json = serde_json::to_value(value.get_ref())
                .map_err(|e| ctx.at(value, format!("regime `{label}`: task.{}: {e}", key.get_ref())))?;
            let checked = settings::TASK.check(key.get_ref(), &json).map_err(|e| {
                let at = if settings::TASK.find(key.get_ref()).is_some() { value.span() } else { key.span() };
                ctx.err(Some(at), format!("regime `{label}`: {}", e.message))
            })?;
            overrides.insert(key.get_ref().clone(), checked);
        }
        let mut merged = task.clone();
        merged.extend(overrides.clone());
        settings::TASK.resolve(&merged).map_err(|e| ctx.at(&r.label, format!("regime `{label}`: {}", e.message)))?;
        if let Some((twin, first)) = out.iter().find(|(x, _)| x.task == overrides) {
            return Err(ctx.at(&r.label, format!("regime `{label}` sets the same task values as regime `{}` (line {}): the two would be the same runs", twin.label, line_of(first))));
        }
        out.push((Regime { label, task: overrides }, r.label.span()));
    }
    Ok(out.into_iter().map(|(r, _)| r).collect())
}

fn parse_slots(ctx: &Ctx, raw: &RawSweep, configs: &[PlannedConfig]) -> Result<usize, PlanError> {
    let largest = configs.iter().map(|c| c.config.len()).max().unwrap_or(0);
    Ok(match &raw.tactile_slots {
        None => largest,
        Some(s) if *s.get_ref() == defaults::TACTILE_SLOTS => largest,
        Some(s) if *s.get_ref() < 0 || (*s.get_ref() as usize) < largest || *s.get_ref() > 19 => {
            return Err(ctx.at(
                s,
                format!(
                    "sweep.tactile_slots must be between {largest} (the largest configuration) and 19, found {}",
                    s.get_ref()
                ),
            ));
        }
        Some(s) => *s.get_ref() as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[sweep]
name = "demo"
seeds = [0, 1]

[budget]
epochs = 5
num_envs = 8

[task]
control_dt = 0.05

[[object]]
name = "tennis"

[[config]]
regions = ["MFpalm", "THdis"]

[[config]]
label = "B1"
regions = []

[[config]]
label = "B2"
regions = ["fingertips"]
"#;

    fn parse(text: &str) -> Result<Plan, PlanError> {
        Plan::parse(Path::new("plan.toml"), text)
    }

    #[test]
    fn good_plan_expands_baselines_first_seed_by_seed() {
        let plan = parse(GOOD).expect("valid");
        assert_eq!(plan.tactile_slots, 5);
        let runs = plan.expand();
        assert_eq!(runs.len(), 6);
        let labels: Vec<_> = runs.iter().map(|r| (r.config.label.as_str(), r.seed)).collect();
        assert_eq!(labels, [("B1", 0), ("B2", 0), ("MFpalm+THdis", 0), ("B1", 1), ("B2", 1), ("MFpalm+THdis", 1)]);
        let mut ids: Vec<_> = runs.iter().map(|r| r.run_id.clone()).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), 6, "run ids are unique");
        assert_eq!(runs[0].task["control_dt"], 0.05);
        assert_eq!(runs[0].task.len(), settings::TASK.settings.len(), "every task setting is resolved");
        // The same plan gives the same ids.
        assert_eq!(parse(GOOD).expect("valid").expand()[2].run_id, runs[2].run_id);
    }

    #[test]
    fn errors_carry_line_column_and_hint() {
        let e = parse(&GOOD.replace("\"THdis\"", "\"THdist\"")).unwrap_err();
        assert_eq!(e.line, Some(17));
        assert!(e.message.contains("did you mean `THdis`"), "{}", e.message);
        let e = parse(&GOOD.replace("num_envs = 8", "num_envs = 8\nnum_env = 3")).unwrap_err();
        assert!(e.message.contains("unknown field `num_env`"), "{}", e.message);
        assert_eq!(e.line, Some(9));
        let e = parse(&GOOD.replace("\"tennis\"", "\"tenis\"")).unwrap_err();
        assert!(e.message.contains("did you mean `tennis`"), "{}", e.message);
        let e = parse(&GOOD.replace("epochs = 5", "epochs = 0")).unwrap_err();
        assert!(e.message.contains("budget.epochs must be at least 1"), "{}", e.message);
        let e = parse(&GOOD.replace("regions = []", "regions = [\"fingertips\"]")).unwrap_err();
        assert!(e.message.contains("listed twice"), "{}", e.message);
    }

    #[test]
    fn a_sensing_model_is_checked_at_its_line_and_makes_its_own_runs() {
        let e =
            parse(&GOOD.replace("control_dt = 0.05", "control_dt = 0.05\ntactile_encoding = \"binry\"")).unwrap_err();
        assert_eq!(e.line, Some(12), "{e}");
        assert!(e.message.contains("did you mean `binary`"), "{}", e.message);
        let e = parse(&GOOD.replace("control_dt = 0.05", "control_dt = 0.05\ntactile_latency = -1")).unwrap_err();
        assert_eq!(e.line, Some(12), "{e}");
        let ids = |text: &str| -> Vec<String> {
            parse(text).expect("valid").expand().into_iter().map(|r| r.run_id).collect()
        };
        let binary = ids(&GOOD.replace("control_dt = 0.05", "control_dt = 0.05\ntactile_encoding = \"binary\""));
        let wrench6 = ids(&GOOD.replace("control_dt = 0.05", "control_dt = 0.05\ntactile_encoding = \"wrench6\""));
        assert_eq!(wrench6, ids(GOOD), "the default is the plan without it");
        assert!(binary.iter().all(|id| !wrench6.contains(id)), "another sensing model, other runs");
    }

    #[test]
    fn a_misspelt_table_key_gets_a_did_you_mean() {
        let e = parse(&GOOD.replace("num_envs = 8", "num_env = 8")).unwrap_err();
        assert!(
            e.message.contains("unknown field `num_env`") && e.message.contains("(did you mean `num_envs`?)"),
            "{}",
            e.message
        );
        assert_eq!(e.line, Some(8), "{e}");
    }

    #[test]
    fn regimes_multiply_the_runs_and_are_checked() {
        let with = |r: &str| parse(&format!("{GOOD}\n{r}"));
        let p =
            with("[[regime]]\nlabel = \"study\"\n\n[[regime]]\nlabel = \"blind\"\ntask = { obs_space = \"blind\" }\n")
                .expect("valid");
        let runs = p.expand();
        assert_eq!(runs.len(), 2 * 3 * 2, "seeds x configurations x regimes");
        let blind: Vec<_> = runs.iter().filter(|r| r.regime.as_deref() == Some("blind")).collect();
        assert_eq!(blind.len(), 6);
        assert!(
            blind.iter().all(|r| r.task["obs_space"] == "blind" && r.task["control_dt"] == 0.05),
            "the regime's settings over the sweep's"
        );
        assert!(runs.iter().filter(|r| r.regime.as_deref() == Some("study")).all(|r| r.task["obs_space"] == "study"));
        let ids: std::collections::BTreeSet<_> = runs.iter().map(|r| r.run_id.clone()).collect();
        assert_eq!(ids.len(), runs.len(), "every run has its own id");
        assert_eq!(
            (runs[0].seed, runs[0].regime.as_deref(), runs[3].regime.as_deref()),
            (0, Some("study"), Some("blind")),
            "seed by seed, regime by regime"
        );
        let bad = [
            ("[[regime]]\nlabel = \"a b\"\n", "regime label `a b`"),
            ("[[regime]]\nlabel = \"x\"\n[[regime]]\nlabel = \"x\"\ntask = { clip_obs = 5.0 }\n", "listed twice"),
            ("[[regime]]\nlabel = \"x\"\ntask = { obs_spac = \"blind\" }\n", "did you mean `obs_space`"),
            ("[[regime]]\nlabel = \"x\"\ntask = { obs_space = \"dark\" }\n", "regime `x`"),
            ("[[regime]]\nlabel = \"x\"\n[[regime]]\nlabel = \"y\"\n", "sets the same task values as regime `x`"),
            ("[[regime]]\nlabel = \"x\"\ncolour = 1\n", "unknown field `colour`"),
        ];
        for (text, want) in bad {
            let e = with(text).unwrap_err();
            assert!(e.message.contains(want), "{text}: {}", e.message);
            assert!(e.line.is_some(), "{text}: no line in {e}");
        }
        assert!(parse(GOOD).expect("valid").expand().iter().all(|r| r.regime.is_none()));
    }

    #[test]
    fn sensing_models_cross_the_configurations_with_touch() {
        let with = |extra: &str| parse(&format!("{GOOD}\n{extra}"));
        let plan = with(
            "[[sensing]]\nencoding = \"wrench6\"\ncost = 10\n\n[[sensing]]\nencoding = \"binary\"\nthreshold = 0.5\nlatency = 2\ncost = 1.0\nregion_cost = { THdis = 3, palm = 0.5 }\n",
        )
        .expect("valid");
        assert_eq!(plan.sensing.len(), 2);
        let binary = &plan.sensing[1];
        assert_eq!((binary.label.as_str(), binary.encoding()), ("binary", "binary"));
        assert_eq!(binary.task["tactile_threshold"], 0.5);
        assert_eq!(binary.task["tactile_latency"], 2);
        let c = TactileConfig::from_names(["MFpalm", "THdis", "FFdis"]).expect("known");
        assert_eq!(binary.cost_of(c), Some(0.5 + 3.0 + 1.0), "region costs over the model's");
        assert_eq!(plan.sensing[0].cost_of(c), Some(30.0));
        let runs = plan.expand();
        // Two seeds x (B1 once + two configurations with touch x two models).
        assert_eq!(runs.len(), 2 * (1 + 2 * 2));
        let b1: Vec<_> = runs.iter().filter(|r| r.config.label == "B1").collect();
        assert_eq!(b1.len(), 2, "no touch runs once per seed: it has no sensor to model");
        assert!(b1.iter().all(|r| r.sensing.is_none() && r.task["tactile_encoding"] == "wrench6"));
        let bin: Vec<_> = runs.iter().filter(|r| r.sensing.as_deref() == Some("binary")).collect();
        assert_eq!(bin.len(), 4);
        assert!(bin.iter().all(|r| r.task["tactile_encoding"] == "binary" && r.task["control_dt"] == 0.05));
        let ids: std::collections::BTreeSet<_> = runs.iter().map(|r| r.run_id.clone()).collect();
        assert_eq!(ids.len(), runs.len(), "the sensing model is part of every run's id");
        assert!(!runs[0].to_json().contains("\"regime\""));
        assert!(parse(GOOD).expect("valid").expand().iter().all(|r| r.sensing.is_none()));
        let no_cost = with("[[sensing]]\nencoding = \"normal\"\n").expect("valid");
        assert_eq!(no_cost.sensing[0].cost_of(c), None);
        assert_eq!(no_cost.sensing[0].cost_of(TactileConfig::from_indices([])), Some(0.0));
        let bad = [
            ("[[sensing]]\nencoding = \"binry\"\n", "sensing.encoding"),
            ("[[sensing]]\nencoding = \"binary\"\nthreshold = -1.0\n", "sensing.threshold"),
            ("[[sensing]]\nencoding = \"binary\"\nlatency = 1.5\n", "sensing.latency"),
            (
                "[[sensing]]\nencoding = \"binary\"\n[[sensing]]\nencoding = \"binary\"\nthreshold = 0.3\n",
                "give each a `label`",
            ),
            (
                "[[sensing]]\nlabel = \"a\"\nencoding = \"binary\"\n[[sensing]]\nlabel = \"b\"\nencoding = \"binary\"\n",
                "sets the same values as `a`",
            ),
            ("[[sensing]]\nencoding = \"binary\"\ncost = -2\n", "at least 0"),
            ("[[sensing]]\nencoding = \"binary\"\nregion_cost = { THdist = 1 }\n", "did you mean `THdis`"),
            ("[[sensing]]\nencoding = \"binary\"\nlabel = \"a b\"\n", "sensing label `a b`"),
            ("[[sensing]]\nencoding = \"binary\"\ncolour = 1\n", "unknown field `colour`"),
            ("[[sensing]]\nencoding = \"binary\"\n[[regime]]\nlabel = \"x\"\n", "cannot stand beside [[regime]]"),
        ];
        for (text, want) in bad {
            let e = with(text).unwrap_err();
            assert!(e.message.contains(want), "{text}: {}", e.message);
            assert!(e.line.is_some(), "{text}: no line in {e}");
        }
    }

    #[test]
    fn reference_lists_exactly_the_fields_the_parser_accepts() {
        // serde's unknown-field error lists the fields a table accepts.
        let tables = [
            ("sweep", "[sweep]"),
            ("budget", "[budget]"),
            ("object", "[[object]]"),
            ("config", "[[config]]"),
            ("regime", "[[regime]]"),
            ("sensing", "[[sensing]]"),
        ];
        for (table, header) in tables {
            let base = match table {
                "regime" => format!("{GOOD}\n[[regime]]\nlabel = \"x\"\n"),
                "sensing" => format!("{GOOD}\n[[sensing]]\nencoding = \"binary\"\n"),
                _ => GOOD.to_string(),
            };
            let text = base.replacen(header, &format!("{header}\nzzz = 1"), 1);
            let e = parse(&text).unwrap_err();
            let expected = e.message.split("expected").nth(1).unwrap_or(&e.message).to_string();
            let mut accepted: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
            accepted.sort();
            let mut documented: Vec<&str> = REFERENCE.iter().filter(|d| d.table == table).map(|d| d.key).collect();
            documented.sort();
            assert_eq!(accepted, documented, "[{table}]: {}", e.message);
        }
    }

    #[test]
    fn slurm_table_is_validated_and_documented() {
        let with = |t: &str| parse(&GOOD.replacen("[budget]", &format!("[slurm]\n{t}\n\n[budget]"), 1));
        let p = with("partition = \"cpu\"\nmem = \"4G\"\ntime = \"1-00:00:00\"\narray_throttle = 8\nextra_sbatch = [\"--qos=long\", \"#SBATCH --constraint=avx2\"]").expect("valid");
        assert_eq!(p.slurm.partition.as_deref(), Some("cpu"));
        assert_eq!(p.slurm.extra_sbatch, ["--qos=long", "--constraint=avx2"]);
        assert_eq!((p.slurm.cpus_per_task, p.slurm.array_throttle, p.slurm.stop_before_limit_s), (1, 8, 120));
        assert_eq!(parse(GOOD).expect("valid").slurm.poll_s, 10, "defaults without a [slurm] table");
        for (bad, says) in [
            ("mem = \"4 GB\"", "not a memory size"),
            ("time = \"1h\"", "not a Slurm time limit"),
            ("extra_sbatch = [\"--array=0-3\"]", "set by tactile itself"),
            ("extra_sbatch = [\"qos=long\"]", "sbatch options"),
            ("python = \"venv/bin/python\"", "absolute path"),
            ("partition = \"a b\"", "one word"),
            ("cpus_per_task = 0", "at least 1"),
        ] {
            let e = with(bad).unwrap_err();
            assert!(e.message.contains(says), "{bad}: {}", e.message);
            assert_eq!(e.line, Some(7), "{bad}");
        }
        let e = with("zzz = 1").unwrap_err();
        let expected = e.message.split("expected one of").nth(1).unwrap_or(&e.message).to_string();
        let mut accepted: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
        accepted.sort();
        let mut documented: Vec<&str> = REFERENCE.iter().filter(|d| d.table == "slurm").map(|d| d.key).collect();
        documented.sort();
        assert_eq!(accepted, documented, "{}", e.message);
    }

    #[test]
    fn task_and_learner_keys_are_typed() {
        let e = parse(&GOOD.replace("control_dt = 0.05", "control_hz = 20")).unwrap_err();
        assert_eq!((e.line, e.column), (Some(11), Some(1)));
        assert!(e.message.contains("unknown task setting `control_hz` (did you mean `control_dt`?)"), "{}", e.message);
        let e = parse(&GOOD.replace("control_dt = 0.05", "control_dt = \"fast\"")).unwrap_err();
        assert_eq!((e.line, e.column), (Some(11), Some(14)));
        assert!(e.message.contains("task.control_dt: expects a number"), "{}", e.message);
        let e = parse(&GOOD.replace("control_dt = 0.05", "control_dt = 0.05\n\n[learner]\nnum_minibatches = 3"))
            .unwrap_err();
        assert_eq!(e.line, Some(14));
        assert!(e.message.contains("learner.num_minibatches = 3"), "{}", e.message);
        let e =
            parse(&GOOD.replace("control_dt = 0.05", "control_dt = 0.05\n\n[learner]\nlstm_unit = 64")).unwrap_err();
        assert!(e.message.contains("did you mean `lstm_units`"), "{}", e.message);
    }

    #[test]
    fn a_plan_that_leaves_keys_out_gets_the_defaults_the_reference_shows() {
        let p = parse("[sweep]\nname = \"a\"\n[budget]\nepochs = 2\n[[object]]\nname = \"tennis\"\n[[config]]\nregions = [\"FFdis\"]\n")
            .expect("valid");
        let shown = |table: &str, key: &str| {
            REFERENCE.iter().find(|d| d.table == table && d.key == key).map(|d| d.default.text()).expect("documented")
        };
        let s = &p.sweep;
        for (key, value) in [
            ("results_dir", defaults::toml_value(s.results_dir.display().to_string())),
            ("jobs", s.jobs.to_string()),
            ("runs_per_gpu", s.runs_per_gpu.to_string()),
            ("max_attempts", s.max_attempts.to_string()),
            ("silence_timeout_s", s.silence_timeout_s.to_string()),
            ("seeds", defaults::toml_value(&p.seeds)),
        ] {
            assert_eq!(shown("sweep", key), value, "sweep.{key}");
        }
        assert_eq!(shown("sweep", "backend"), "\"local\"");
        assert_eq!(s.backend, BackendKind::Local);
        let b = &p.budget;
        for (key, value) in [
            ("num_envs", b.num_envs),
            ("horizon", b.horizon),
            ("checkpoint_every", b.checkpoint_every),
            ("eval_every", b.eval_every),
            ("eval_episodes", b.eval_episodes),
        ] {
            assert_eq!(shown("budget", key), value.to_string(), "budget.{key}");
        }
        let sl = &p.slurm;
        for (key, value) in [
            ("cpus_per_task", sl.cpus_per_task.to_string()),
            ("array_throttle", sl.array_throttle.to_string()),
            ("report_after", sl.report_after.to_string()),
            ("stop_before_limit_s", sl.stop_before_limit_s.to_string()),
            ("poll_s", sl.poll_s.to_string()),
        ] {
            assert_eq!(shown("slurm", key), value, "slurm.{key}");
        }
    }

    #[test]
    fn a_design_error_points_at_its_key_or_value_with_a_suggestion() {
        let plan = |design: &str| {
            parse(&format!(
                "[sweep]\nname = \"a\"\n[budget]\nepochs = 2\n[[object]]\nname = \"tennis\"\n\n[[design]]\nkind = \"subsets\"\n{design}"
            ))
        };
        // A typo in a key: at the key, with the closest parameter.
        let e = plan("k = 5\ncont = 20\n").unwrap_err();
        assert_eq!((e.line, e.column), (Some(11), Some(1)), "{e}");
        assert!(e.message.contains("has no parameter `cont` (did you mean `count`?)"), "{}", e.message);
        assert!(e.message.contains("its parameters: k, count, seed"), "{}", e.message);
        // A wrong value: at the value.
        let e = plan("k = 5\ncount = 20\nbalance = \"even\"\n").unwrap_err();
        assert_eq!((e.line, e.column), (Some(12), Some(11)), "{e}");
        assert!(e.message.contains("`balance` must be \"pairs\" or \"regions\""), "{}", e.message);
        let e = plan("k = 5\ncount = 20\npool = [\"FFdsi\"]\n").unwrap_err();
        assert_eq!(e.line, Some(12), "{e}");
        assert!(e.message.contains("did you mean `FFdis`"), "{}", e.message);
        // A missing key: at the design's table.
        let e = plan("k = 5\n").unwrap_err();
        assert_eq!(e.line, Some(8), "{e}");
        assert!(e.message.contains("needs `count`"), "{}", e.message);
        // A kind that does not exist: at the kind, with the closest.
        let e = parse(
            "[sweep]\nname = \"a\"\n[budget]\nepochs = 2\n[[object]]\nname = \"tennis\"\n[[design]]\nkind = \"subset\"\n",
        )
        .unwrap_err();
        assert_eq!((e.line, e.column), (Some(8), Some(8)), "{e}");
        assert!(e.message.contains("did you mean `subsets`"), "{}", e.message);
    }

    #[test]
    fn adaptive_designs_need_one_object_and_add_rounds() {
        let with = |objects: &str, designs: &str| {
            parse(&format!("[sweep]\nname = \"a\"\n[budget]\nepochs = 2\n{objects}{designs}"))
        };
        let one = "[[object]]\nname = \"tennis\"\n";
        let adaptive = "[[design]]\nkind = \"adaptive\"\nk = 5\n";
        let mut plan = with(one, adaptive).expect("valid");
        let p = plan.adaptive.clone().expect("adaptive");
        assert_eq!(plan.configs.len(), p.initial);
        let next = [TactileConfig::from_names(["FFdis", "MFdis", "RFdis", "LFdis", "THpalm"]).expect("names")];
        let added = plan.add_round(&next);
        assert_eq!(plan.expand().len(), p.initial + added);
        assert_eq!(plan.add_round(&next), 0, "added once");
        let e = with(&format!("{one}[[object]]\nname = \"golf\"\n"), adaptive).unwrap_err();
        assert!(e.message.contains("one object"), "{}", e.message);
        let e = with(one, &format!("{adaptive}{adaptive}")).unwrap_err();
        assert!(e.message.contains("at most one"), "{}", e.message);
    }

    #[test]
    fn display_points_at_the_column() {
        let e = parse(&GOOD.replace("\"THdis\"", "\"THdist\"")).unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("plan.toml:17:"), "{text}");
        assert!(text.contains("^"), "{text}");
    }
}
