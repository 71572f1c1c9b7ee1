//! The rounds of an adaptive design: after a round's runs, decide from the finished runs'
//! scores whether to stop or which configurations come next
//! ([`tactile_analysis::adaptive::decide`]), and keep every chosen round in the store's
//! `rounds.json` (written atomically) so that a resumed `tactile run` plans the same rounds.
//!
//! The decision is deterministic given the finished runs and the rounds planned so far, so a
//! lost `rounds.json` is chosen again the same way from the runs; a damaged one is set aside.

use crate::failure::bad_input;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tactile_analysis::adaptive;
use tactile_analysis::curve;
use tactile_analysis::{Observation, ReportOptions};
use tactile_core::TactileConfig;
use tactile_core::design::{AdaptiveParams, DesignConfig, generate};
use tactile_core::plan::Plan;
use tactile_store::{RunStatus, Store, fsutil};

/// The file of the chosen rounds in a store.
pub const ROUNDS_FILE: &str = "rounds.json";
const VERSION: u32 = 1;

/// `rounds.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct RoundsFile {
    version: u32,
    /// The design's parameters the rounds were chosen under (for a note when they change).
    design: String,
    /// The later rounds (the first is the plan's), in order.
    rounds: Vec<Round>,
}

/// One chosen round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Round {
    /// Its number (the plan's first round is 1).
    round: usize,
    /// Configuration ids.
    configs: Vec<String>,
    /// Why these.
    why: String,
}

/// The adaptive design of a plan and its rounds so far.
pub struct Rounds {
    params: Option<AdaptiveParams>,
    path: PathBuf,
    file: RoundsFile,
    /// The design's configurations planned so far (the first round and the later ones).
    planned: Vec<TactileConfig>,
}

impl Rounds {
    /// Read the rounds kept in the store at `dir` and add them to `plan` (nothing when the plan
    /// has no adaptive design). A damaged `rounds.json` is set aside (the rounds are then
    /// chosen again from the finished runs, the same way).
    pub fn restore(dir: &Path, plan: &mut Plan, read_only: bool) -> Result<Rounds> {
        let path = dir.join(ROUNDS_FILE);
        let Some(params) = plan.adaptive.clone() else {
            if path.exists() {
                eprintln!(
                    "tactile: {} holds the rounds of an adaptive design but the plan has none: they are left out",
                    path.display()
                );
            }
            return Ok(Rounds { params: None, path, file: RoundsFile::default(), planned: Vec::new() });
        };
        let first: Vec<TactileConfig> = generate(&DesignConfig::Adaptive(params.clone()))
            .map_err(bad_input)?
            .into_iter()
            .map(|c| c.config)
            .collect();
        let fingerprint = format!("{params:?}");
        let file = match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                RoundsFile { version: VERSION, design: fingerprint.clone(), rounds: Vec::new() }
            }
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
            Ok(text) => match parse(&text) {
                Ok(f) => f,
                Err(why) if read_only => {
                    eprintln!(
                        "tactile: {}: {why}; the rounds would be chosen again from the finished runs",
                        path.display()
                    );
                    RoundsFile { version: VERSION, design: fingerprint.clone(), rounds: Vec::new() }
                }
                Err(why) => {
                    let kept = fsutil::set_aside(&path, "damaged")
                        .with_context(|| format!("setting aside {}", path.display()))?;
                    eprintln!(
                        "tactile: {}: {why}; set aside as {}; the rounds are chosen again from the finished runs",
                        path.display(),
                        kept.display()
                    );
                    RoundsFile { version: VERSION, design: fingerprint.clone(), rounds: Vec::new() }
                }
            },
        };
        if file.design != fingerprint && !file.rounds.is_empty() {
            eprintln!(
                "tactile: the adaptive design's parameters changed since its {} later round(s) in {} were chosen: \
                    they are kept, and the next rounds are chosen under the new ones",
                file.rounds.len(),
                path.display()
            );
        }
        let mut planned = first;
        for r in &file.rounds {
            let configs = round_configs(r).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
            plan.add_round(&configs);
            planned.extend(configs);
        }
        if !file.rounds.is_empty() {
            let n: usize = file.rounds.iter().map(|r| r.configs.len()).sum();
            eprintln!(
                "tactile: adaptive design: {} later round(s) of {n} configurations from {}",
                file.rounds.len(),
                path.display()
            );
        }
        Ok(Rounds { params: Some(params), path, file, planned })
    }

    /// After the runs of the rounds so far: decide, say it in one line, and when it goes on add
    /// the next round to `plan` and keep it in `rounds.json`. Returns whether a round was added.
    pub fn next(&mut self, store: &Store, plan: &mut Plan) -> Result<bool> {
        let Some(params) = self.params.clone() else { return Ok(false) };
        let obs = observations(store, plan)?;
        let decision = adaptive::decide(&obs, &self.planned, &params);
        let round = self.file.rounds.len() + 2;
        let line = decision.describe(&params);
        if decision.stop.is_some() {
            eprintln!("tactile: adaptive search after round {} ({} scored runs): {line}", round - 1, obs.len());
            return Ok(false);
        }
        eprintln!(
            "tactile: adaptive round {round} (from {} scored runs): {line}: {}",
            obs.len(),
            decision.next.iter().map(|c| c.names().join("+")).collect::<Vec<_>>().join(", ")
        );
        self.file.rounds.push(Round { round, configs: decision.next.iter().map(|c| c.id()).collect(), why: line });
        self.file.version = VERSION;
        self.file.design = format!("{params:?}");
        let text = serde_json::to_string_pretty(&self.file)?;
        fsutil::write_atomic(&self.path, text.as_bytes())
            .with_context(|| format!("writing {}", self.path.display()))?;
        plan.add_round(&decision.next);
        self.planned.extend(decision.next);
        Ok(true)
    }
}

fn parse(text: &str) -> std::result::Result<RoundsFile, String> {
    let f: RoundsFile = serde_json::from_str(text).map_err(|e| format!("unreadable ({e})"))?;
    if f.version != VERSION {
        return Err(format!("version {} (this tactile reads version {VERSION})", f.version));
    }
    Ok(f)
}

fn round_configs(r: &Round) -> std::result::Result<Vec<TactileConfig>, String> {
    r.configs
        .iter()
        .map(|id| {
            TactileConfig::parse_id(id).ok_or_else(|| {
                format!(
                    "round {}: unknown configuration id \
        `{id}`; move the file away and `tactile run` chooses the rounds again",
                    r.round
                )
            })
        })
        .collect()
}

/// The finished runs of the plan's object with touch, scored as the report scores them by
/// default (its score of the consecutive-successes curve in `metrics.jsonl`). A run without a
/// readable curve keeps the worker's score where that is the same number (the report's rule,
/// `curve::worker_score_stands_in`); when no run has a curve at all, every run is scored by the
/// worker's score, so that the runs are scored alike.
fn observations(store: &Store, plan: &Plan) -> Result<Vec<Observation>> {
    let object = plan.objects.first().map(|o| o.name.clone()).unwrap_or_default();
    let report = ReportOptions::default();
    let mut runs = Vec::new();
    for r in store.index().runs_in_plan()?.into_iter().filter(|r| r.status == RunStatus::Done && r.object == object) {
        let Some(config) = TactileConfig::parse_id(&r.config_id) else { continue };
        if config.is_empty() {
            continue;
        }
        let from_curve = curve::read_metrics(&store.paths().run(&r.run_id).metrics())
            .ok()
            .and_then(|c| curve::score(&c, report.window, report.score));
        let kind = store.read_result(&r.run_id).and_then(|res| res.score_kind);
        let stands_in = curve::worker_score_stands_in(kind.as_deref(), report.score, report.window);
        runs.push((config, r.seed, from_curve, r.score, stands_in));
    }
    let any_curve = runs.iter().any(|r| r.2.is_some());
    Ok(runs
        .into_iter()
        .filter_map(|(config, seed, from_curve, worker, stands_in)| {
            let score = if any_curve { from_curve.or(worker.filter(|_| stands_in)) } else { worker };
            score.map(|score| Observation { config, seed, score })
        })
        .collect())
}
