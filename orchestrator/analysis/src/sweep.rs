//! Reading sweeps: one store (`results/<sweep>`) or a folder of stores (`results/`), split into
//! experiments (one per sweep and object), with each run's learning curve from `metrics.jsonl`.
//! A run the index has as done counts only with a valid `result.json`: a damaged or missing one
//! makes it unfinished, with the file and what to do in its `problem`.

use crate::curve;
use std::path::{Path, PathBuf};
use tactile_core::TactileConfig;
use tactile_core::design::{self, DesignConfig};
use tactile_store::{RunPaths, RunStatus, Store, StorePaths, files};

/// The `status` of a run the index has as done whose `result.json` is damaged or missing.
pub const DAMAGED: &str = "damaged";

/// One run as the analysis sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    /// Run id.
    pub run_id: String,
    /// Configuration.
    pub config: TactileConfig,
    /// Label (`B1`, `distal`, region names).
    pub label: String,
    /// Seed.
    pub seed: u64,
    /// Finished?
    pub done: bool,
    /// State (`done`, `running`, `pending`, `failed`).
    pub status: String,
    /// Planned epochs.
    pub epochs_total: u64,
    /// Consecutive successes per epoch (`None` if `metrics.jsonl` is missing or unreadable).
    pub curve: Option<Vec<f64>>,
    /// The worker's score from `result.json` (fallback when there is no curve).
    pub result_score: Option<f64>,
    /// Why the curve is missing.
    pub problem: Option<String>,
    /// Which score `result_score` is (`result.json`'s `score_kind`; `mean` when it has none).
    pub result_score_kind: Option<String>,
    /// What kind of design the configuration comes from.
    pub role: Role,
    /// The number of a torn last line of `metrics.jsonl`, left out of the curve.
    pub torn_metrics_line: Option<usize>,
}

/// What a configuration is for, from the designs of the sweep's plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// From a `subsets`, `fixed-plus` or `adaptive` design: region importance is estimated on these.
    Importance,
    /// B1 or B2 of a `baselines` design (or no touch).
    Baseline,
    /// A row of a `latitude` design.
    Latitude,
    /// Listed in the plan (`[[config]]` or an `explicit` design).
    Listed,
    /// The plan copy in the store cannot be read: not known.
    Unknown,
}

/// The configurations the designs of a plan generate, by role; `None` when the store holds no
/// readable plan copy. With an `adaptive` design, configurations the plan's designs do not
/// generate are its later rounds.
struct Roles {
    importance: Vec<TactileConfig>,
    baseline: Vec<TactileConfig>,
    latitude: Vec<TactileConfig>,
    adaptive: bool,
}

impl Roles {
    fn of(paths: &StorePaths) -> Option<Roles> {
        let (_, latest) = paths.plan_copies().into_iter().max_by_key(|(rev, _)| *rev)?;
        Roles::of_plan(&std::fs::read_to_string(latest).ok()?)
    }

    /// From a plan's text.
    fn of_plan(text: &str) -> Option<Roles> {
        let table: toml::Table = toml::from_str(text).ok()?;
        let mut roles = Roles { importance: Vec::new(), baseline: Vec::new(), latitude: Vec::new(), adaptive: false };
        for d in table.get("design").and_then(|d| d.as_array()).into_iter().flatten() {
            let Some(t) = d.as_table() else { continue };
            let Ok(dc) = DesignConfig::from_table(t.clone()) else { continue };
            let Ok(configs) = design::generate(&dc) else { continue };
            let into = match dc {
                DesignConfig::Baselines => &mut roles.baseline,
                DesignConfig::Latitude { .. } => &mut roles.latitude,
                DesignConfig::Subsets(_) | DesignConfig::FixedPlus { .. } => &mut roles.importance,
                DesignConfig::Adaptive(_) => {
                    roles.adaptive = true;
                    &mut roles.importance
                }
                _ => continue,
            };
            into.extend(configs.into_iter().map(|pc| pc.config));
        }
        Some(roles)
    }

    fn role(&self, c: TactileConfig) -> Role {
        if self.importance.contains(&c) {
            Role::Importance
        } else if c.is_empty() || self.baseline.contains(&c) {
            Role::Baseline
        } else if self.latitude.contains(&c) {
            Role::Latitude
        } else if self.adaptive {
            Role::Importance
        } else {
            Role::Listed
        }
    }
}

/// The role of a configuration when the plan cannot be read: by its label.
fn role_by_label(c: TactileConfig, label: &str) -> Role {
    let latitude = design::latitude_groups(tactile_core::regions::index_of(design::LATITUDE_THUMB_MIDDLE));
    if c.is_empty() || label == "B1" || label == "B2" {
        Role::Baseline
    } else if latitude.iter().any(|(l, cfg)| l.as_str() == label && *cfg == c) {
        Role::Latitude
    } else {
        Role::Unknown
    }
}

/// The runs of one sweep on one object.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// `sweep` or `sweep/object` when the sweep has several objects.
    pub name: String,
    /// Sweep name.
    pub sweep: String,
    /// Object.
    pub object: String,
    /// Runs in the plan.
    pub runs: Vec<RunData>,
    /// What the regions felt (`task.touch` of the runs' specs: `skin`, `object`, ...), when a
    /// run's spec says.
    pub touch: Option<String>,
    /// The plan's `[[regime]]` these runs ran under (`None` in plans without regimes).
    pub regime: Option<String>,
    /// The plan's `[[sensing]]` model of these runs (`None` in plans without them); the runs
    /// without touch, which have no sensor to model, are in every model's experiment.
    pub sensing: Option<SensingCell>,
}

/// A sensing model as the report needs it: its label, encoding and costs (from the store's latest
/// plan copy; only the label when that cannot be read).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensingCell {
    /// Label.
    pub label: String,
    /// `task.tactile_encoding` (`None` when the plan copy cannot be read).
    pub encoding: Option<String>,
    /// The cost of one region's sensor (`None`: the plan gives none).
    pub cost: Option<f64>,
    /// Regions priced apart, by name.
    pub region_cost: Vec<(String, f64)>,
}

impl SensingCell {
    /// A model known by its label alone (a run names it, the plan copy does not describe it).
    fn unpriced(label: String) -> SensingCell {
        SensingCell { label, encoding: None, cost: None, region_cost: Vec::new() }
    }

    /// The cost of configuration `c`'s sensors (`None` where some region has no cost).
    pub fn cost_of(&self, c: TactileConfig) -> Option<f64> {
        let names = tactile_core::regions::regions();
        tactile_core::plan::sensor_cost(c, self.cost, |i| {
            self.region_cost.iter().find(|(r, _)| r.as_str() == names[i].name.as_str()).map(|(_, v)| *v)
        })
    }
}

/// The `[[sensing]]` models of a store's latest plan copy, in plan order.
fn plan_sensing(paths: &StorePaths) -> Vec<SensingCell> {
    let Some((_, latest)) = paths.plan_copies().into_iter().max_by_key(|(rev, _)| *rev) else { return Vec::new() };
    let Ok(text) = std::fs::read_to_string(&latest) else { return Vec::new() };
    let names = tactile_core::regions::regions();
    match tactile_core::Plan::parse(&latest, &text) {
        Ok(plan) => plan
            .sensing
            .iter()
            .map(|m| SensingCell {
                label: m.label.clone(),
                encoding: Some(m.encoding().to_string()),
                cost: m.cost,
                region_cost: m.region_cost.iter().map(|(i, v)| (names[*i].name.to_string(), *v)).collect(),
            })
            .collect(),
        // A plan copy of another version: the labels alone, from the TOML.
        Err(_) => sensing_labels(&text).into_iter().map(SensingCell::unpriced).collect(),
    }
}

/// The regime of each run (its `spec.json`'s `regime`; `None` without one or without a readable
/// spec), and the plan's regime labels in plan order (those of the latest plan copy, then any
/// other a run names, sorted).
fn run_regimes(paths: &StorePaths, rows: &[tactile_store::RunRow]) -> (Vec<Option<String>>, Vec<Option<String>>) {
    let of = |r: &tactile_store::RunRow| -> Option<String> {
        let text = std::fs::read_to_string(paths.run(&r.run_id).spec()).ok()?;
        let spec = tactile_core::RunSpec::from_json(&text).ok()?;
        spec.regime.or(spec.sensing)
    };
    let per_run: Vec<Option<String>> = rows.iter().map(of).collect();
    let mut order: Vec<Option<String>> = paths
        .plan_copies()
        .into_iter()
        .max_by_key(|(rev, _)| *rev)
        .and_then(|(_, latest)| std::fs::read_to_string(latest).ok())
        .map(|text| {
            let mut labels = regime_labels(&text);
            labels.extend(sensing_labels(&text));
            labels.into_iter().map(Some).collect()
        })
        .unwrap_or_default();
    let mut others: Vec<Option<String>> = per_run.iter().filter(|g| !order.contains(g)).cloned().collect();
    others.sort();
    others.dedup();
    order.extend(others);
    order.retain(|g| per_run.contains(g));
    if order.is_empty() {
        order.push(None);
    }
    (per_run, order)
}

/// The `[[regime]]` labels of a plan's text, in order.
pub fn regime_labels(text: &str) -> Vec<String> {
    let Ok(table) = toml::from_str::<toml::Table>(text) else { return Vec::new() };
    table
        .get("regime")
        .and_then(|r| r.as_array())
        .into_iter()
        .flatten()
        .filter_map(|r| r.get("label")?.as_str().map(str::to_string))
        .collect()
}

/// The `[[sensing]]` labels of a plan's text (a table's `label`, else its `encoding`), in order.
pub fn sensing_labels(text: &str) -> Vec<String> {
    let Ok(table) = toml::from_str::<toml::Table>(text) else { return Vec::new() };
    table
        .get("sensing")
        .and_then(|r| r.as_array())
        .into_iter()
        .flatten()
        .filter_map(|r| r.get("label").or_else(|| r.get("encoding"))?.as_str().map(str::to_string))
        .collect()
}

/// `task.touch` of the first run whose `spec.json` reads (every run of a sweep shares it).
fn sweep_touch(paths: &StorePaths, rows: &[tactile_store::RunRow]) -> Option<String> {
    rows.iter().find_map(|r| {
        let text = std::fs::read_to_string(paths.run(&r.run_id).spec()).ok()?;
        let spec = tactile_core::RunSpec::from_json(&text).ok()?;
        spec.task.get("touch").and_then(|v| v.as_str()).map(str::to_string)
    })
}

/// A file-name-safe form of an experiment name.
pub fn slug(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Is `dir` a sweep store?
pub fn is_store(dir: &Path) -> bool {
    StorePaths::new(dir).db().exists()
}

/// The stores at `path`: itself if it is one, else its sub-folders that are (sorted).
pub fn stores_at(path: &Path) -> Result<Vec<PathBuf>, String> {
    if is_store(path) {
        return Ok(vec![path.to_path_buf()]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| is_store(p)).collect();
    out.sort();
    if out.is_empty() {
        return Err(format!(
            "{} is not a sweep store and holds none; pass the folder `tactile run` created (results/<sweep>) or the folder of several (results/)",
            path.display()
        ));
    }
    Ok(out)
}

/// Load every experiment under `path`.
pub fn load(path: &Path) -> Result<Vec<Experiment>, String> {
    let mut out: Vec<Experiment> = Vec::new();
    for dir in stores_at(path)? {
        let folder = dir.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        for mut e in load_store(&dir)? {
            // Two stores of one sweep name (a copy beside the original) never share a name, and
            // so never a figure file or a place on the page.
            let taken =
                |name: &str, out: &[Experiment]| out.iter().any(|x| x.name == name || slug(&x.name) == slug(name));
            if taken(&e.name, &out) {
                let base = format!("{} ({folder})", e.name);
                let mut name = base.clone();
                let mut n = 2;
                while taken(&name, &out) {
                    name = format!("{base} {n}");
                    n += 1;
                }
                e.name = name;
            }
            out.push(e);
        }
    }
    Ok(out)
}

/// Load one store's experiments.
pub fn load_store(dir: &Path) -> Result<Vec<Experiment>, String> {
    let index = Store::open_read_only(dir).map_err(|e| e.to_string())?;
    let sweep = index
        .meta("sweep")
        .map_err(|e| e.to_string())?
        .unwrap_or_else(|| dir.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned()));
    let rows = index.runs_in_plan().map_err(|e| e.to_string())?;
    let paths = StorePaths::new(dir);
    let mut objects: Vec<String> = rows.iter().map(|r| r.object.clone()).collect();
    objects.sort();
    objects.dedup();
    let touch = sweep_touch(&paths, &rows);
    let roles = Roles::of(&paths);
    let (run_regime, mut regimes) = run_regimes(&paths, &rows);
    let models = plan_sensing(&paths);
    // In a plan with sensing models, a run without touch belongs to every model's experiment.
    let shared =
        |r: &tactile_store::RunRow, g: &Option<String>| !models.is_empty() && g.is_none() && r.regions.is_empty();
    if !models.is_empty() && regimes.len() > 1 {
        regimes.retain(Option::is_some);
    }
    let mut out = Vec::new();
    for (object, regime) in objects.iter().flat_map(|o| regimes.iter().map(move |g| (o, g))) {
        let mut runs = Vec::new();
        let here = |(r, g): &(&tactile_store::RunRow, &Option<String>)| {
            &r.object == object && (*g == regime || (regime.is_some() && shared(r, g)))
        };
        for r in rows.iter().zip(&run_regime).filter(here).map(|(r, _)| r) {
            let config = TactileConfig::parse_id(&r.config_id)
                .or_else(|| TactileConfig::from_names(r.regions.iter().map(String::as_str)).ok())
                .ok_or_else(|| {
                    format!("{}: run {} has an unknown configuration `{}`", dir.display(), r.run_id, r.config_id)
                })?;
            let rp = paths.run(&r.run_id);
            let (damage, result_score_kind) =
                if r.status == RunStatus::Done { result_damage(&rp) } else { (None, None) };
            let done = r.status == RunStatus::Done && damage.is_none();
            let (curve, problem) = if let Some(d) = damage {
                (None, Some(d))
            } else if done {
                match curve::read_metrics(&rp.metrics()) {
                    Ok(c) if !c.is_empty() => (Some(c), None),
                    Ok(_) => (None, Some("metrics.jsonl is empty".to_string())),
                    Err(e) => (None, Some(e)),
                }
            } else {
                (None, None)
            };
            runs.push(RunData {
                run_id: r.run_id.clone(),
                config,
                label: r.label.clone(),
                seed: r.seed,
                done,
                status: if r.status == RunStatus::Done && !done {
                    DAMAGED.to_string()
                } else {
                    serde_json::to_value(r.status).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
                },
                epochs_total: r.epochs_total,
                curve,
                result_score: r.score,
                problem,
                result_score_kind,
                role: roles.as_ref().map_or_else(|| role_by_label(config, &r.label), |x| x.role(config)),
                torn_metrics_line: if done {
                    std::fs::read_to_string(rp.metrics()).ok().and_then(|t| files::torn_last_line(&t))
                } else {
                    None
                },
            });
        }
        if runs.is_empty() {
            continue;
        }
        let mut name = if objects.len() > 1 { format!("{sweep}/{object}") } else { sweep.clone() };
        if let Some(g) = regime {
            name = format!("{name}/{g}");
        }
        let sensing = regime.as_ref().and_then(|g| {
            models
                .iter()
                .find(|m| &m.label == g)
                .cloned()
                .or_else(|| (!models.is_empty()).then(|| SensingCell::unpriced(g.clone())))
        });
        out.push(Experiment {
            name,
            sweep: sweep.clone(),
            object: object.clone(),
            runs,
            touch: touch.clone(),
            regime: if sensing.is_some() { None } else { regime.clone() },
            sensing,
        });
    }
    Ok(out)
}

/// What is wrong with the `result.json` of a run the index has as done, and what to do (one
/// written by another version of tactile is not wrong: the index has its score); and which score
/// it holds (`mean` where it does not say).
fn result_damage(run: &RunPaths) -> (Option<String>, Option<String>) {
    if let Err(d) = files::read_spec(run)
        && !d.other_version
    {
        return (
            Some(format!(
                "{d}: the run is left out as damaged; `tactile run` on the sweep's plan sets the spec aside and runs the plan's run again"
            )),
            None,
        );
    }
    let what = match files::read_result(run) {
        Ok(Some(r)) => return (None, Some(r.score_kind.unwrap_or_else(|| "mean".into()))),
        Err(d) if d.other_version => return (None, None),
        Ok(None) => format!("{} is missing although the index has the run as done", run.result().display()),
        Err(d) => d.to_string(),
    };
    (
        Some(format!(
            "{what}: the run is left out as unfinished; `tactile run` on the sweep's plan resumes it from its checkpoint"
        )),
        None,
    )
}

/// The problems of runs left out because their `result.json` is damaged or missing.
pub fn damaged_results(experiments: &[Experiment]) -> Vec<&str> {
    experiments
        .iter()
        .flat_map(|e| &e.runs)
        .filter(|r| r.status == DAMAGED)
        .filter_map(|r| r.problem.as_deref())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_come_from_the_plans_designs() {
        let plan = "[sweep]\nname = \"s\"\n[budget]\nepochs = 2\n[[object]]\nname = \"tennis\"\n[[config]]\nlabel = \
            \"mine\"\nregions = [\"THpalm\", \"FFmid\"]\n[[design]]\nkind = \"baselines\"\n[[design]]\nkind = \
            \"latitude\"\n[[design]]\nkind = \"subsets\"\nk = 5\ncount = 38\nseed = 0\nfamilies = true\n";
        let roles = Roles::of_plan(plan).expect("a plan");
        let b2 = TactileConfig::from_names(["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]).unwrap();
        assert_eq!((roles.importance.len(), roles.baseline.len(), roles.latitude.len()), (38, 2, 4));
        assert_eq!(roles.role(roles.importance[5]), Role::Importance);
        assert_eq!(roles.role(b2), if roles.importance.contains(&b2) { Role::Importance } else { Role::Baseline });
        let both = Roles { importance: vec![b2], baseline: vec![b2], latitude: vec![], adaptive: false };
        assert_eq!(
            both.role(b2),
            Role::Importance,
            "B2 that a subsets design also generates is one of its configurations"
        );
        let adaptive = Roles { importance: vec![], baseline: vec![b2], latitude: vec![], adaptive: true };
        assert_eq!(
            adaptive.role(TactileConfig::from_names(["THpalm"]).unwrap()),
            Role::Importance,
            "a later adaptive round"
        );
        assert_eq!(roles.role(TactileConfig::NONE), Role::Baseline);
        let palm = design::latitude_groups(tactile_core::regions::index_of(design::LATITUDE_THUMB_MIDDLE))
            .into_iter()
            .find(|(l, _)| l.as_str() == "palm")
            .unwrap()
            .1;
        assert_eq!(roles.role(palm), if roles.importance.contains(&palm) { Role::Importance } else { Role::Latitude });
        assert_eq!(roles.role(TactileConfig::from_names(["THpalm", "FFmid"]).unwrap()), Role::Listed);
        assert_eq!(role_by_label(b2, "B2"), Role::Baseline, "without a plan, by label");
        assert_eq!(role_by_label(palm, "palm"), Role::Latitude);
        assert_eq!(role_by_label(TactileConfig::from_names(["THpalm"]).unwrap(), "THpalm"), Role::Unknown);
    }

    #[test]
    fn regime_labels_keep_plan_order() {
        let plan = "[sweep]\nname = \"s\"\n[[regime]]\nlabel = \"study\"\n[[regime]]\nlabel = \"blind\"\ntask = \
            { obs_space = \"blind\" }\n[[regime]]\nlabel = \"noisy\"\n";
        assert_eq!(regime_labels(plan), ["study", "blind", "noisy"]);
        assert!(regime_labels("[sweep]\nname = \"s\"\n").is_empty());
        assert!(regime_labels("not toml [").is_empty());
    }
}
