//! Experiment plans: the TOML a researcher writes, parsed in two stages (a raw layer that rejects
//! unknown keys with their location, then a validated [`Plan`]) and expanded into run specs.
//!
//! The field docs of the raw types below are the plan reference (`docs/plan.md` is checked
//! against them by a test).

use crate::config::{ConfigRecord, TactileConfig};
use crate::design::{self, DesignConfig};
use crate::objects;
use crate::regions::{self, Group};
use crate::spec::{Budget, ObjectSpec, RunSpec, SPEC_SCHEMA_VERSION};
use crate::suggest;
use serde::Deserialize;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Env steps per second and core of a training worker at the CPU default network, used to
/// estimate core-hours. Conservative: on the 2-core development machine each of two quickstart
/// workers (64 envs) reported 430 to 790 steps/s, and `bench_train.py` measured 740 to 830.
pub const TRAIN_STEPS_PER_CORE_S: f64 = 400.0;

// ---------------------------------------------------------------------------------------------
// Raw layer: exactly the TOML, with spans. The fields are documented in [`REFERENCE`].

/// `[sweep]`: what the sweep is called, where it is stored and how it runs.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: Spanned<String>,
    results_dir: Option<String>,
    backend: Option<Spanned<String>>,
    jobs: Option<Spanned<i64>>,
    seeds: Option<Spanned<Vec<i64>>>,
    max_attempts: Option<Spanned<i64>>,
    silence_timeout_s: Option<Spanned<i64>>,
    tactile_slots: Option<Spanned<i64>>,
}

/// `[budget]`: how long each run trains.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBudget {
    epochs: Spanned<i64>,
    num_envs: Option<Spanned<i64>>,
    horizon: Option<Spanned<i64>>,
    checkpoint_every: Option<Spanned<i64>>,
    eval_every: Option<Spanned<i64>>,
    eval_episodes: Option<Spanned<i64>>,
}

/// `[[object]]`: an object from the catalog, with optional overrides.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    name: Spanned<String>,
    size: Option<Spanned<Vec<f64>>>,
    mass: Option<Spanned<f64>>,
    com_offset: Option<Spanned<Vec<f64>>>,
    friction: Option<Spanned<f64>>,
}

/// `[[config]]`: one tactile configuration listed explicitly.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    label: Option<String>,
    regions: Vec<Spanned<String>>,
    baseline: Option<bool>,
}

/// `[slurm]`: resources and settings of the Slurm backend.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSlurm {
    partition: Option<Spanned<String>>,
    account: Option<Spanned<String>>,
    cpus_per_task: Option<Spanned<i64>>,
    mem: Option<Spanned<String>>,
    time: Option<Spanned<String>>,
    array_throttle: Option<Spanned<i64>>,
    extra_sbatch: Option<Vec<Spanned<String>>>,
    setup: Option<Vec<Spanned<String>>>,
    python: Option<Spanned<String>>,
    report_after: Option<bool>,
    stop_before_limit_s: Option<Spanned<i64>>,
    poll_s: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlan {
    sweep: RawSweep,
    slurm: Option<RawSlurm>,
    budget: RawBudget,
    task: Option<toml::Table>,
    learner: Option<toml::Table>,
    object: Option<Vec<RawObject>>,
    config: Option<Vec<RawConfig>>,
    design: Option<Vec<Spanned<toml::Table>>>,
}

// ---------------------------------------------------------------------------------------------
// Errors.

/// A plan error with its place in the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct PlanError {
    /// The plan file.
    pub file: PathBuf,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column, if known.
    pub column: Option<usize>,
    /// What is wrong and what was expected.
    pub message: String,
    /// The offending line of the file.
    pub snippet: Option<String>,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{}:{l}:{c}: {}", self.file.display(), self.message)?,
            _ => write!(f, "{}: {}", self.file.display(), self.message)?,
        }
        if let (Some(s), Some(l), Some(c)) = (&self.snippet, self.line, self.column) {
            let gutter = l.to_string().len();
            write!(f, "\n{:gutter$} |\n{l} | {s}\n{:gutter$} | {:>c$}", "", "", "^")?;
        }
        Ok(())
    }
}

struct Ctx<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Option<Range<usize>>, message: impl Into<String>) -> PlanError {
        let (line, column, snippet) = match span {
            Some(s) => {
                let start = s.start.min(self.text.len());
                let before = &self.text[..start];
                let line = before.matches('\n').count() + 1;
                let line_start = before.rfind('\n').map_or(0, |i| i + 1);
                let column = self.text[line_start..start].chars().count() + 1;
                let snippet = self.text[line_start..].lines().next().unwrap_or("").to_string();
                (Some(line), Some(column), Some(snippet))
            }
            None => (None, None, None),
        };
        PlanError { file: self.file.to_path_buf(), line, column, message: message.into(), snippet }
    }

    fn at<T>(&self, v: &Spanned<T>, message: impl Into<String>) -> PlanError {
        self.err(Some(v.span()), message)
    }
}

// ---------------------------------------------------------------------------------------------
// Validated layer.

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
    /// Attempts per run.
    pub max_attempts: u32,
    /// Silence timeout in seconds.
    pub silence_timeout_s: u64,
}

/// `[slurm]` after validation (used when `sweep.backend = "slurm"`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SlurmSettings {
    /// `--partition`; `None` uses the cluster's default.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--cpus-per-task`.
    pub cpus_per_task: u64,
    /// `--mem` (e.g. `4G`).
    pub mem: Option<String>,
    /// `--time` (Slurm's format, e.g. `2-00:00:00`).
    pub time: Option<String>,
    /// Array tasks running at once (`%N`); 0 is no limit.
    pub array_throttle: u64,
    /// More `#SBATCH` options, one per entry (e.g. `--qos=long`).
    pub extra_sbatch: Vec<String>,
    /// Shell lines run in the job before the worker (e.g. `module load python`).
    pub setup: Vec<String>,
    /// The Python on the shared filesystem that runs the worker; `None` uses the project's
    /// worker environment.
    pub python: Option<PathBuf>,
    /// Submit `tactile report` as a job that runs after the array.
    pub report_after: bool,
    /// Seconds before the time limit at which Slurm asks the worker to checkpoint (0: never).
    pub stop_before_limit_s: u64,
    /// Seconds between looks at the queue.
    pub poll_s: u64,
}

/// `sbatch` options that tactile sets itself and a plan may not repeat in `extra_sbatch`.
pub const SLURM_RESERVED_OPTIONS: &[&str] = &["--array", "-a", "--output", "-o", "--error", "-e", "--job-name", "-J", "--comment", "--signal", "--parsable", "--dependency", "-d", "--open-mode"];

/// Is `t` a time limit in one of Slurm's formats (`M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`)?
fn valid_slurm_time(t: &str) -> bool {
    if matches!(t, "UNLIMITED" | "INFINITE" | "unlimited" | "infinite") {
        return true;
    }
    let num = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    if days.is_some_and(|d| !num(d)) {
        return false;
    }
    let parts: Vec<&str> = rest.split(':').collect();
    parts.iter().all(|p| num(p)) && (1..=3).contains(&parts.len())
}

/// Is `m` a memory size as `--mem` takes it (digits and an optional K, M, G or T)?
fn valid_slurm_mem(m: &str) -> bool {
    let digits = m.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) && m.len() - digits.len() <= 1
}

fn parse_slurm(ctx: &Ctx, raw: Option<RawSlurm>) -> Result<SlurmSettings, PlanError> {
    let Some(raw) = raw else {
        return Ok(SlurmSettings { cpus_per_task: 1, stop_before_limit_s: 120, poll_s: 10, ..SlurmSettings::default() });
    };
    let word = |v: &Option<Spanned<String>>, what: &str| -> Result<Option<String>, PlanError> {
        match v {
            None => Ok(None),
            Some(s) if !s.get_ref().is_empty() && !s.get_ref().chars().any(|c| c.is_whitespace() || c == '\'' || c == '"') => Ok(Some(s.get_ref().clone())),
            Some(s) => Err(ctx.at(s, format!("slurm.{what} must be one word without spaces or quotes, found `{}`", s.get_ref()))),
        }
    };
    let partition = word(&raw.partition, "partition")?;
    let account = word(&raw.account, "account")?;
    let mem = match &raw.mem {
        Some(m) if !valid_slurm_mem(m.get_ref()) => return Err(ctx.at(m, format!("slurm.mem `{}` is not a memory size; write e.g. \"4G\" or \"500M\" (as `sbatch --mem` takes it)", m.get_ref()))),
        m => m.as_ref().map(|m| m.get_ref().clone()),
    };
    let time = match &raw.time {
        Some(t) if !valid_slurm_time(t.get_ref()) => return Err(ctx.at(t, format!("slurm.time `{}` is not a Slurm time limit; write minutes (\"90\"), \"HH:MM:SS\" or \"D-HH:MM:SS\"", t.get_ref()))),
        t => t.as_ref().map(|t| t.get_ref().clone()),
    };
    let mut extra_sbatch = Vec::new();
    for line in raw.extra_sbatch.unwrap_or_default() {
        let text = line.get_ref().trim();
        let text = text.strip_prefix("#SBATCH").map_or(text, str::trim);
        if !text.starts_with('-') || text.contains('\n') {
            return Err(ctx.at(&line, format!("slurm.extra_sbatch entries are sbatch options such as \"--qos=long\", found `{}`", line.get_ref())));
        }
        let option = text.split(['=', ' ']).next().unwrap_or("");
        if SLURM_RESERVED_OPTIONS.contains(&option) {
            return Err(ctx.at(&line, format!("slurm.extra_sbatch: `{option}` is set by tactile itself; remove this entry")));
        }
        extra_sbatch.push(text.to_string());
    }
    let mut setup = Vec::new();
    for line in raw.setup.unwrap_or_default() {
        if line.get_ref().contains('\n') {
            return Err(ctx.at(&line, "slurm.setup entries are single shell lines; write one entry per line"));
        }
        setup.push(line.get_ref().clone());
    }
    let python = match &raw.python {
        Some(p) if !Path::new(p.get_ref()).is_absolute() => {
            return Err(ctx.at(p, format!("slurm.python `{}` must be an absolute path, on a filesystem the compute nodes share", p.get_ref())));
        }
        p => p.as_ref().map(|p| PathBuf::from(p.get_ref())),
    };
    Ok(SlurmSettings {
        partition,
        account,
        cpus_per_task: positive(ctx, &raw.cpus_per_task, 1, "slurm.cpus_per_task", 1)?,
        mem,
        time,
        array_throttle: positive(ctx, &raw.array_throttle, 0, "slurm.array_throttle", 0)?,
        extra_sbatch,
        setup,
        python,
        report_after: raw.report_after.unwrap_or(false),
        stop_before_limit_s: positive(ctx, &raw.stop_before_limit_s, 120, "slurm.stop_before_limit_s", 0)?,
        poll_s: positive(ctx, &raw.poll_s, 10, "slurm.poll_s", 1)?,
    })
}

/// A configuration of the plan, with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedConfig {
    /// The regions.
    pub config: TactileConfig,
    /// Label.
    pub label: Option<String>,
    /// Runs first.
    pub baseline: bool,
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
    /// `[task]` overrides.
    pub task: serde_json::Map<String, serde_json::Value>,
    /// `[learner]` overrides.
    pub learner: serde_json::Map<String, serde_json::Value>,
    /// Objects.
    pub objects: Vec<ObjectSpec>,
    /// Configurations, explicit ones first, then those of the designs.
    pub configs: Vec<PlannedConfig>,
    /// Tactile slots of every run.
    pub tactile_slots: usize,
}

fn positive(ctx: &Ctx, v: &Option<Spanned<i64>>, default: i64, what: &str, min: i64) -> Result<u64, PlanError> {
    match v {
        None => Ok(default as u64),
        Some(s) if *s.get_ref() >= min => Ok(*s.get_ref() as u64),
        Some(s) => Err(ctx.at(s, format!("{what} must be at least {min}, found {}", s.get_ref()))),
    }
}

fn to_json_map(ctx: &Ctx, t: Option<toml::Table>, what: &str) -> Result<serde_json::Map<String, serde_json::Value>, PlanError> {
    let Some(t) = t else { return Ok(Default::default()) };
    match serde_json::to_value(t) {
        Ok(serde_json::Value::Object(m)) => Ok(m),
        _ => Err(ctx.err(None, format!("[{what}] must be a table of plain values"))),
    }
}

/// Resolve one region-or-group name into indices, with a suggestion when it is unknown.
pub fn resolve_region_name(name: &str) -> Result<Vec<usize>, String> {
    if let Some(i) = regions::index_of(name) {
        return Ok(vec![i]);
    }
    if let Some(g) = Group::parse(name) {
        return Ok(g.members());
    }
    let hint = suggest::hint(name, regions::names().chain(Group::NAMES));
    Err(format!(
        "unknown region `{name}`{hint}; expected a region ({}) or a group ({})",
        regions::names().collect::<Vec<_>>().join(", "),
        Group::NAMES.join(", ")
    ))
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
        let raw: RawPlan = toml::from_str(text).map_err(|e| ctx.err(e.span(), e.message().trim().to_string()))?;

        // [sweep]
        let name = raw.sweep.name.get_ref().clone();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) || name.starts_with('.') {
            return Err(ctx.at(&raw.sweep.name, format!("sweep name `{name}` must be letters, digits, `-`, `_` or `.`")));
        }
        let backend = match raw.sweep.backend.as_ref().map(|b| b.get_ref().as_str()) {
            None | Some("local") => BackendKind::Local,
            Some("slurm") => BackendKind::Slurm,
            Some(other) => {
                let b = raw.sweep.backend.as_ref().map(Spanned::span);
                return Err(ctx.err(b, format!("unknown backend `{other}`{}; expected `local` or `slurm`", suggest::hint(other, ["local", "slurm"]))));
            }
        };
        let seeds: Vec<u64> = match &raw.sweep.seeds {
            None => vec![0],
            Some(s) => {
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
                out
            }
        };
        let sweep = SweepSettings {
            name,
            results_dir: PathBuf::from(raw.sweep.results_dir.clone().unwrap_or_else(|| "results".into())),
            backend,
            jobs: positive(&ctx, &raw.sweep.jobs, 0, "sweep.jobs", 0)? as usize,
            max_attempts: positive(&ctx, &raw.sweep.max_attempts, 3, "sweep.max_attempts", 1)? as u32,
            silence_timeout_s: positive(&ctx, &raw.sweep.silence_timeout_s, 900, "sweep.silence_timeout_s", 1)?,
        };
        let slurm = parse_slurm(&ctx, raw.slurm)?;

        // [budget]
        let b = &raw.budget;
        let budget = Budget {
            epochs: positive(&ctx, &Some(b.epochs.clone()), 0, "budget.epochs", 1)?,
            num_envs: positive(&ctx, &b.num_envs, 64, "budget.num_envs", 1)?,
            horizon: positive(&ctx, &b.horizon, 16, "budget.horizon", 1)?,
            checkpoint_every: positive(&ctx, &b.checkpoint_every, 10, "budget.checkpoint_every", 1)?,
            eval_every: positive(&ctx, &b.eval_every, 0, "budget.eval_every", 0)?,
            eval_episodes: positive(&ctx, &b.eval_episodes, 1, "budget.eval_episodes", 0)?,
        };
        if let Some(e) = &b.eval_every
            && budget.eval_every > budget.epochs
        {
            return Err(ctx.at(e, format!("budget.eval_every ({}) is larger than budget.epochs ({}): no episode would be recorded before the end; use 0 for the end only", budget.eval_every, budget.epochs)));
        }
        if budget.num_envs > 1 << 20 {
            return Err(ctx.at(b.num_envs.as_ref().unwrap_or(&b.epochs), "budget.num_envs above 1048576 is not a budget one machine can hold"));
        }

        // [[object]]
        let Some(raw_objects) = raw.object else {
            return Err(ctx.err(None, format!("the plan has no [[object]]; add one, e.g. [[object]] name = \"tennis\" ({})", objects::names().collect::<Vec<_>>().join(", "))));
        };
        let mut objs: Vec<ObjectSpec> = Vec::new();
        for o in &raw_objects {
            let n = o.name.get_ref();
            let Some(kind) = objects::find(n) else {
                return Err(ctx.at(&o.name, format!(
                    "unknown object `{n}`{}; expected one of {}",
                    suggest::hint(n, objects::names()),
                    objects::names().collect::<Vec<_>>().join(", ")
                )));
            };
            let mut spec = ObjectSpec::from_kind(kind);
            if let Some(s) = &o.size {
                let v = s.get_ref();
                let need = if kind.shape == crate::ObjectShape::Sphere { 1 } else { 3 };
                if v.len() != need && v.len() != 3 || v.iter().take(need).any(|x| *x <= 0.0 || *x > 0.2) {
                    return Err(ctx.at(s, format!("object.size for a {:?} needs {need} positive value(s) up to 0.2 m", kind.shape)));
                }
                spec.size = [v[0], *v.get(1).unwrap_or(&0.0), *v.get(2).unwrap_or(&0.0)];
            }
            if let Some(m) = &o.mass {
                if !(*m.get_ref() > 0.0 && *m.get_ref() < 5.0) {
                    return Err(ctx.at(m, "object.mass must be between 0 and 5 kg"));
                }
                spec.mass = *m.get_ref();
            }
            if let Some(c) = &o.com_offset {
                let v = c.get_ref();
                if v.len() != 3 || v.iter().any(|x| x.abs() > 0.05) {
                    return Err(ctx.at(c, "object.com_offset needs 3 values within ±0.05 m"));
                }
                spec.com_offset = [v[0], v[1], v[2]];
            }
            if let Some(f) = &o.friction {
                if !(*f.get_ref() > 0.0 && *f.get_ref() <= 5.0) {
                    return Err(ctx.at(f, "object.friction must be in (0, 5]"));
                }
                spec.friction = *f.get_ref();
            }
            if objs.contains(&spec) {
                return Err(ctx.at(&o.name, format!("object `{n}` is listed twice with the same settings")));
            }
            objs.push(spec);
        }

        // [[config]] and [[design]]
        let mut configs: Vec<PlannedConfig> = Vec::new();
        let mut seen: Vec<(TactileConfig, Range<usize>)> = Vec::new();
        for c in raw.config.unwrap_or_default() {
            let mut idx = Vec::new();
            for r in &c.regions {
                idx.extend(resolve_region_name(r.get_ref()).map_err(|m| ctx.at(r, m))?);
            }
            let config = TactileConfig::from_indices(idx);
            let span = c.regions.first().map(Spanned::span).unwrap_or(0..0);
            if let Some((_, first)) = seen.iter().find(|(s, _)| *s == config) {
                let first_line = ctx.err(Some(first.clone()), "").line.unwrap_or(0);
                return Err(ctx.err(Some(span), format!("configuration `{config}` is listed twice (first on line {first_line})")));
            }
            seen.push((config, span));
            let baseline = c.baseline.unwrap_or(false) || config.is_empty() || config == TactileConfig::from_indices(Group::Fingertips.members());
            configs.push(PlannedConfig { config, label: c.label, baseline });
        }
        for d in raw.design.unwrap_or_default() {
            let span = d.span();
            let dc = DesignConfig::from_table(d.into_inner()).map_err(|m| ctx.err(Some(span.clone()), m))?;
            for pc in design::generate(&dc).map_err(|m| ctx.err(Some(span.clone()), m))? {
                if !configs.iter().any(|c| c.config == pc.config) {
                    configs.push(pc);
                }
            }
        }
        if configs.is_empty() {
            return Err(ctx.err(None, "the plan has no configurations; add [[config]] regions = [...] or a [[design]]"));
        }

        let largest = configs.iter().map(|c| c.config.len()).max().unwrap_or(0);
        let tactile_slots = match &raw.sweep.tactile_slots {
            None => largest,
            Some(s) if *s.get_ref() == 0 => largest,
            Some(s) if *s.get_ref() < 0 || (*s.get_ref() as usize) < largest || *s.get_ref() > 19 => {
                return Err(ctx.at(s, format!("sweep.tactile_slots must be between {largest} (the largest configuration) and 19, found {}", s.get_ref())));
            }
            Some(s) => *s.get_ref() as usize,
        };

        Ok(Plan {
            source: file.to_path_buf(),
            text: text.to_string(),
            hash: crate::hash::sha256_hex(text.as_bytes()),
            sweep,
            slurm,
            seeds,
            budget,
            task: to_json_map(&ctx, raw.task, "task")?,
            learner: to_json_map(&ctx, raw.learner, "learner")?,
            objects: objs,
            configs,
            tactile_slots,
        })
    }

    /// The runs, in queue order: seed by seed (so every configuration gets a first seed early),
    /// within a seed object by object, baselines first.
    pub fn expand(&self) -> Vec<RunSpec> {
        let mut ordered: Vec<&PlannedConfig> = self.configs.iter().filter(|c| c.baseline).collect();
        ordered.extend(self.configs.iter().filter(|c| !c.baseline));
        let mut runs = Vec::new();
        for &seed in &self.seeds {
            for object in &self.objects {
                for c in &ordered {
                    let mut spec = RunSpec {
                        schema_version: SPEC_SCHEMA_VERSION,
                        run_id: String::new(),
                        sweep: self.sweep.name.clone(),
                        config: ConfigRecord::new(c.config, c.label.as_deref()),
                        tactile_slots: self.tactile_slots,
                        object: object.clone(),
                        seed,
                        budget: self.budget.clone(),
                        task: self.task.clone(),
                        learner: self.learner.clone(),
                    };
                    spec.run_id = spec.content_id();
                    runs.push(spec);
                }
            }
        }
        runs
    }

    /// Directory of this sweep's store.
    pub fn store_dir(&self) -> PathBuf {
        self.sweep.results_dir.join(&self.sweep.name)
    }

    /// Scale the budget for a try on one machine: `epochs` and `num_envs` replace the plan's.
    pub fn scale_budget(&mut self, epochs: Option<u64>, num_envs: Option<u64>) {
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
    }
}


// ---------------------------------------------------------------------------------------------
// The plan reference.

/// One documented plan field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDoc {
    /// Table (`sweep`, `budget`, `object`, `config`, `design`, `task`, `learner`).
    pub table: &'static str,
    /// Key.
    pub key: &'static str,
    /// TOML type.
    pub ty: &'static str,
    /// Default, or `required`.
    pub default: &'static str,
    /// Meaning.
    pub doc: &'static str,
}

const fn f(table: &'static str, key: &'static str, ty: &'static str, default: &'static str, doc: &'static str) -> FieldDoc {
    FieldDoc { table, key, ty, default, doc }
}

/// Every plan field. `docs/plan.md` is generated from this table (`tactile plan reference`), and
/// tests check it against the parser, so the reference cannot drift from what plans accept.
pub const REFERENCE: &[FieldDoc] = &[
    f("sweep", "name", "string", "required", "Sweep name; the store is `<results_dir>/<name>/`. Letters, digits, `-`, `_`, `.`."),
    f("sweep", "results_dir", "string", "\"results\"", "Folder of sweep stores, relative to the current directory."),
    f("sweep", "backend", "string", "\"local\"", "`local`: worker processes on this machine. `slurm`: one job array per submission on a Slurm cluster, resources from `[slurm]` (docs/slurm.md)."),
    f("sweep", "jobs", "integer", "0", "Workers at once on the local backend; 0 means one per core. `tactile run --jobs` overrides it."),
    f("sweep", "seeds", "array of integers", "[0]", "Seeds; every configuration and object runs once per seed."),
    f("sweep", "max_attempts", "integer", "3", "Failed attempts (crash, hang) before a run is marked failed."),
    f("sweep", "silence_timeout_s", "integer", "900", "Seconds without a line from a worker before it is killed and retried."),
    f("sweep", "tactile_slots", "integer", "0", "Tactile slots in the observation (6 values each); 0 means the size of the largest configuration, so every run of the sweep trains the same network size."),
    f("budget", "epochs", "integer", "required", "Epochs per run; an epoch is one rollout of `horizon` x `num_envs` env steps plus its PPO updates (the study: 3000)."),
    f("budget", "num_envs", "integer", "64", "Environments stepped together by one worker (the study: 4096 on a GPU)."),
    f("budget", "horizon", "integer", "16", "Steps per environment per epoch (the study: 16)."),
    f("budget", "checkpoint_every", "integer", "10", "Checkpoint every this many epochs, and always at the end."),
    f("budget", "eval_every", "integer", "0", "Record evaluation episodes every this many epochs; 0 records them only at the end."),
    f("budget", "eval_episodes", "integer", "1", "Evaluation episodes recorded each time."),
    f("object", "name", "string", "required", "Catalog object: tennis, golf, softball, ellipsoid, cube (`mjcf/objects.toml`)."),
    f("object", "size", "array of floats", "catalog", "MuJoCo size in metres: radius (sphere), semi-axes (ellipsoid) or half-sizes (box)."),
    f("object", "mass", "float", "catalog", "Mass in kg."),
    f("object", "com_offset", "array of 3 floats", "[0, 0, 0]", "Offset of the centre of mass from the geometric centre, object frame, metres (non-uniform mass)."),
    f("object", "friction", "float", "catalog", "Sliding friction of the object's contacts."),
    f("config", "label", "string", "region names", "Label shown in tables, e.g. `B1`."),
    f("config", "regions", "array of strings", "required", "Region names (`FFdis`, ..., `THpalm`) or groups (`fingertips`, `distal`, `middle`, `proximal`, `palm`, `thumb`, `ff`, `mf`, `rf`, `lf`, `all`); `[]` is no touch."),
    f("config", "baseline", "boolean", "false", "Run it first. No touch and fingertips-only are baselines anyway."),
    f("design", "kind", "string", "required", "A generator of configurations: `baselines` (B1 no touch, B2 the five fingertips), `latitude` (the study's four rows of five regions), `subsets` (`count` balanced configurations of `k` regions), `fixed-plus` (`fixed` regions plus `k` of the others) or `explicit` (`configs = [[\"FFdis\", \"THdis\"], ...]`). `tactile report` prints how often each region and pair appears (docs/analysis.md)."),
    f("design", "configs", "array of arrays of strings", "required by `explicit`", "`explicit`: the configurations, each a list of region or group names."),
    f("design", "thumb_middle", "string", "\"THprox\"", "`latitude`: the thumb region of the middle row. The thumb has three regions for four rows: THdis joins the distal row, THprox the proximal row and, by default, also the middle row (it is the thumb's second bone from the tip, as the middle phalanx is for the fingers), THpalm the palm row. `\"none\"` leaves the middle row at four regions."),
    f("design", "k", "integer", "required by `subsets`, `fixed-plus`", "Regions drawn per configuration (the study: 5 of 19; 3 of the 14 beside the fingertips)."),
    f("design", "count", "integer", "required by `subsets`, `fixed-plus`", "Configurations to generate; they are distinct, and every drawable region appears equally often (counts differ by at most one, two with families). A count that cannot cover every region, or exceeds the distinct configurations, is an error."),
    f("design", "seed", "integer", "0", "`subsets`, `fixed-plus`: seed of the random draws; the same seed gives the same configurations."),
    f("design", "families", "boolean", "true", "`subsets`, `fixed-plus`: start with up to `count / 2` configurations from the study's families (same phalanx row, same finger, same quadrant, a diagonal of the finger x row grid; cut to `k` or completed by balanced draws), then balanced random draws with varied partners."),
    f("design", "fixed", "array of strings", "required by `fixed-plus`", "`fixed-plus`: regions or groups present in every configuration (e.g. `[\"fingertips\"]`)."),
    f("design", "pool", "array of strings", "all 19", "`subsets`, `fixed-plus`: the regions or groups drawn from (the fixed ones are left out)."),
    f("task", "*", "any", "the worker's defaults", "Overrides of the task configuration (`TaskConfig` in the worker, see docs/environment.md); unknown keys are rejected by the worker."),
    f("learner", "*", "any", "the worker's defaults", "Overrides of the learner configuration (`LearnerConfig`, see docs/training.md); unknown keys are rejected by the worker."),
    f("slurm", "partition", "string", "the cluster's default", "`sbatch --partition`. Used only with `backend = \"slurm\"` (docs/slurm.md)."),
    f("slurm", "account", "string", "none", "`sbatch --account`."),
    f("slurm", "cpus_per_task", "integer", "1", "`sbatch --cpus-per-task`: cores of one run's job."),
    f("slurm", "mem", "string", "the cluster's default", "`sbatch --mem`, e.g. `\"4G\"`."),
    f("slurm", "time", "string", "the partition's limit", "`sbatch --time`: `\"MM\"`, `\"HH:MM:SS\"` or `\"D-HH:MM:SS\"`. A run that needs longer is resubmitted and continues from its checkpoint."),
    f("slurm", "array_throttle", "integer", "0", "Array tasks running at once (`--array=0-N%K`); 0 is no limit."),
    f("slurm", "extra_sbatch", "array of strings", "[]", "More `#SBATCH` options, one per entry, e.g. `[\"--qos=long\", \"--constraint=avx2\"]`. Options tactile sets itself (`--array`, `--output`, `--job-name`, ...) are refused."),
    f("slurm", "setup", "array of strings", "[]", "Shell lines run in the job before the worker, e.g. `[\"module load python/3.11\"]`."),
    f("slurm", "python", "string", "the project's worker environment", "Absolute path of the Python that runs the worker on the compute nodes (it needs the `tactile` package); it must be on a filesystem they share, as must the store."),
    f("slurm", "report_after", "boolean", "false", "Submit `tactile report <store>` as a job that runs after the array (`--dependency=afterany`)."),
    f("slurm", "stop_before_limit_s", "integer", "120", "Seconds before the time limit at which Slurm sends SIGTERM so the worker checkpoints (`--signal=B:TERM@N`); 0 sends nothing."),
    f("slurm", "poll_s", "integer", "10", "Seconds between looks at the queue (`squeue`, `sacct`) while `tactile run` watches."),
];

/// The plan reference as Markdown (what `docs/plan.md` holds).
pub fn reference_markdown() -> String {
    let mut out = String::from(
        "# Plan reference\n\nA plan is a TOML file; `tactile plan check FILE` validates it and prints its runs.\n\
         Unknown keys, wrong types, unknown regions or objects, duplicates and impossible budgets are errors\n\
         with the file, line and column. This page is generated by `tactile plan reference`; a test keeps it\n\
         in step with the parser.\n",
    );
    let mut table = "";
    for d in REFERENCE {
        if d.table != table {
            table = d.table;
            let header = match table {
                "object" | "config" | "design" => format!("[[{table}]]"),
                _ => format!("[{table}]"),
            };
            out.push_str(&format!("\n## `{header}`\n\n| key | type | default | meaning |\n|---|---|---|---|\n"));
        }
        out.push_str(&format!("| `{}` | {} | {} | {} |\n", d.key, d.ty, d.default, d.doc));
    }
    out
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
control_hz = 20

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
        assert_eq!(runs[0].task["control_hz"], 20);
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
    fn reference_lists_exactly_the_fields_the_parser_accepts() {
        // serde's unknown-field error lists the fields a table accepts.
        let tables = [("sweep", "[sweep]"), ("budget", "[budget]"), ("object", "[[object]]"), ("config", "[[config]]")];
        for (table, header) in tables {
            let text = GOOD.replacen(header, &format!("{header}\nzzz = 1"), 1);
            let e = parse(&text).unwrap_err();
            let expected = e.message.split("expected one of").nth(1).unwrap_or(&e.message).to_string();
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
    fn display_points_at_the_column() {
        let e = parse(&GOOD.replace("\"THdis\"", "\"THdist\"")).unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("plan.toml:17:"), "{text}");
        assert!(text.contains("^"), "{text}");
    }
}
