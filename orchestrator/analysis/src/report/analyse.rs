//! The report's analysis: every number (per run, per configuration, per region) assembled from
//! the experiments into the model ([`super::findings`]).

use super::findings::{
    ConfigSummary, CurveSummary, ExperimentReport, MissingRun, Report, ReportOptions, SeedScore, ShortCurve,
    SweepInteraction, Table, f2,
};
use super::headline;
use super::regimes;
use super::sensing;
use crate::claims::{self, SpeedOptions, Target};
use crate::curve::{self, ScoreKind};
use crate::importance::{self, ConfigScore, Importance, ImportanceOptions, Observation};
use crate::plots::HeatRegion;
use crate::stats;
use crate::sweep::{Experiment, Role};
use tactile_core::TactileConfig;
use tactile_core::design::{Coverage, latitude_groups};
use tactile_core::regions::{self, REGION_COUNT};

/// A band: lower and upper values per epoch.
type Band = (Vec<f64>, Vec<f64>);

/// A finished run with its score: configuration, seed, score and smoothed curve (none when
/// its score is the worker's, for want of a readable `metrics.jsonl`).
struct Scored {
    run_id: String,
    config: TactileConfig,
    seed: u64,
    score: f64,
    smoothed: Option<Vec<f64>>,
    raw: Option<Vec<f64>>,
    role: Role,
}

fn mean_curves(curves: &[&Vec<f64>]) -> (Vec<f64>, Option<Band>) {
    let len = curves.iter().map(|c| c.len()).min().unwrap_or(0);
    let mut mean = Vec::with_capacity(len);
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for i in 0..len {
        let v: Vec<f64> = curves.iter().map(|c| c[i]).collect();
        let (m, ci) = stats::mean_ci(&v);
        mean.push(m);
        if let Some((a, b)) = ci {
            lo.push(a);
            hi.push(b);
        }
    }
    let band = (curves.len() >= 2).then_some((lo, hi));
    (mean, band)
}

/// The runs of an experiment as the analysis uses them.
pub(crate) struct Runs {
    /// Finished runs with a score.
    used: Vec<Scored>,
    /// Runs left out, and why.
    missing: Vec<MissingRun>,
    /// Configurations in plan order, with their labels.
    order: Vec<(TactileConfig, String)>,
    /// Used runs with short curves.
    short: Vec<ShortCurve>,
}

impl Runs {
    /// Score the finished runs of `e`; a run without a readable curve keeps the worker's score
    /// where that is the score asked for (a note in `notes` says so), else it is missing.
    fn of(e: &Experiment, opts: &ReportOptions, notes: &mut Vec<String>) -> Runs {
        let mut used = Vec::new();
        let mut missing = Vec::new();
        let mut fallback: Vec<String> = Vec::new();
        let mut short = Vec::new();
        let missing_run = |r: &crate::sweep::RunData, reason: String| MissingRun {
            run_id: r.run_id.clone(),
            label: r.label.clone(),
            seed: r.seed,
            status: r.status.clone(),
            reason,
        };
        for r in &e.runs {
            if !r.done {
                missing.push(missing_run(r, format!("not finished ({})", r.status)));
                continue;
            }
            match &r.curve {
                Some(c) => {
                    let smoothed = curve::moving_average(c, opts.window);
                    let score = curve::score(c, opts.window, opts.score).unwrap_or(0.0);
                    let flags = curve::flags(c.len(), r.epochs_total, opts.window);
                    if !flags.is_empty() {
                        short.push(ShortCurve {
                            run_id: r.run_id.clone(),
                            label: r.label.clone(),
                            seed: r.seed,
                            flags,
                        });
                    }
                    used.push(Scored {
                        run_id: r.run_id.clone(),
                        config: r.config,
                        seed: r.seed,
                        score,
                        smoothed: Some(smoothed),
                        raw: Some(c.clone()),
                        role: r.role,
                    });
                }
                None => match r.result_score {
                    Some(score)
                        if r.result_score_kind.is_some()
                            && curve::worker_score_stands_in(
                                r.result_score_kind.as_deref(),
                                opts.score,
                                opts.window,
                            ) =>
                    {
                        fallback.push(format!(
                            "{} seed {} ({})",
                            r.label,
                            r.seed,
                            r.problem.clone().unwrap_or_default()
                        ));
                        used.push(Scored {
                            run_id: r.run_id.clone(),
                            config: r.config,
                            seed: r.seed,
                            score,
                            smoothed: None,
                            raw: None,
                            role: r.role,
                        });
                    }
                    _ => missing.push(missing_run(r, r.problem.clone().unwrap_or_else(|| "no metrics.jsonl".into()))),
                },
            }
        }
        let torn: Vec<String> = e
            .runs
            .iter()
            .filter_map(|r| r.torn_metrics_line.map(|l| format!("{} seed {} (line {l})", r.label, r.seed)))
            .collect();
        if !torn.is_empty() {
            notes.push(format!(
                "{} run(s) have a torn last line in metrics.jsonl (a worker killed while writing it), left out of their curves: {}",
                torn.len(),
                torn.join(", ")
            ));
        }
        if !fallback.is_empty() {
            notes.push(format!(
                "{} finished run(s) have no readable metrics.jsonl: their scores are the worker's result.json scores and they have no curves: {}",
                fallback.len(),
                fallback.join("; ")
            ));
        }
        if !short.is_empty() {
            notes.push(format!(
                "{} run(s) have curves shorter than the {}-epoch window or than their planned epochs, so their scores \
                    are from an earlier stage of training than the others' or average a clipped window: {}",
                short.len(),
                opts.window,
                short
                    .iter()
                    .map(|s| format!(
                        "{} seed {} ({})",
                        s.label,
                        s.seed,
                        s.flags.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
                    ))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        let mut order: Vec<(TactileConfig, String)> = Vec::new();
        for r in &e.runs {
            if !order.iter().any(|(c, _)| *c == r.config) {
                order.push((r.config, r.label.clone()));
            }
        }
        Runs { used, missing, order, short }
    }

    /// The smoothed curves of configuration `c`.
    fn curves_of(&self, c: TactileConfig) -> Vec<&Vec<f64>> {
        self.used.iter().filter(|u| u.config == c).filter_map(|u| u.smoothed.as_ref()).collect()
    }

    /// The label of configuration `c` in the plan.
    fn label_of(&self, c: TactileConfig) -> String {
        self.order.iter().find(|o| o.0 == c).map_or_else(|| c.to_string(), |o| o.1.clone())
    }

    /// Its mean curve over seeds, if it has curves.
    fn curve_summary(&self, c: TactileConfig, label: String) -> Option<CurveSummary> {
        let cs = self.curves_of(c);
        if cs.is_empty() {
            return None;
        }
        let (mean, band) = mean_curves(&cs);
        Some(CurveSummary { label, config: c.id(), seeds: cs.len(), mean, band })
    }

    /// The raw curves of configuration `c`.
    fn raw_of(&self, c: TactileConfig) -> Vec<&[f64]> {
        self.used.iter().filter(|u| u.config == c).filter_map(|u| u.raw.as_deref()).collect()
    }

    /// The scores of the runs with touch for the importance analysis: those of importance
    /// designs (and of configurations whose design is not known), or, when there are none, every
    /// run with touch; and whether they are the former.
    fn observations(&self) -> (Vec<Observation>, bool) {
        let of = |keep: &dyn Fn(&Scored) -> bool| -> Vec<Observation> {
            self.used
                .iter()
                .filter(|u| !u.config.is_empty() && keep(u))
                .map(|u| Observation { config: u.config, seed: u.seed, score: u.score })
                .collect()
        };
        let designed = of(&|u| matches!(u.role, Role::Importance | Role::Unknown));
        if designed.is_empty() { (of(&|_| true), false) } else { (designed, true) }
    }
}

/// The baseline (B1, no touch): its configuration, the final level of its mean smoothed
/// curve and the epochs that curve needs to reach it.
pub(crate) struct Baseline {
    config: Option<TactileConfig>,
    level: Option<f64>,
    epochs: Option<usize>,
    target: Option<Target>,
}

impl Baseline {
    fn of(runs: &Runs, notes: &mut Vec<String>) -> Baseline {
        let config = runs.order.iter().find(|(c, l)| c.is_empty() || l == "B1").map(|(c, _)| *c);
        match config.map(|c| runs.curves_of(c)) {
            Some(cs) if !cs.is_empty() => {
                let (m, _) = mean_curves(&cs);
                let level = m.last().copied();
                let target = claims::target(&m, claims::SPEEDUP_SHARE);
                if target.is_none() {
                    notes.push(format!(
                        "B1's curve does not rise (the mean of its last {:.0} % is not above its first value): the \
                            speed-up to {:.0} % of B1's rise is not available",
                        curve::TAIL_SHARE * 100.0,
                        claims::SPEEDUP_SHARE * 100.0
                    ));
                }
                Baseline { config, level, epochs: level.and_then(|l| curve::epochs_to_reach(&m, l)), target }
            }
            _ => {
                notes.push(
                    "no finished B1 (no touch) run: convergence speed against the baseline is not available".into(),
                );
                Baseline { config, level: None, epochs: None, target: None }
            }
        }
    }
}

/// Every configuration with a score, in plan order: its score over seeds and its speed to the
/// baseline's level.
fn config_summaries(runs: &Runs, baseline: &Baseline, opts: &ReportOptions) -> Vec<ConfigSummary> {
    let mut configs = Vec::new();
    let b1_raw = baseline.config.map(|c| runs.raw_of(c)).unwrap_or_default();
    let speed_opts = SpeedOptions {
        share: claims::SPEEDUP_SHARE,
        window: opts.window,
        bootstrap: opts.importance.bootstrap,
        seed: opts.importance.seed,
        level: opts.importance.level,
    };
    for (c, label) in &runs.order {
        let scores: Vec<f64> = runs.used.iter().filter(|u| u.config == *c).map(|u| u.score).collect();
        if scores.is_empty() {
            continue;
        }
        let (score, score_ci) = stats::mean_ci(&scores);
        let (m, _) = mean_curves(&runs.curves_of(*c));
        let to_base = baseline.level.and_then(|l| curve::epochs_to_reach(&m, l));
        let speed = if baseline.target.is_some() && baseline.config != Some(*c) {
            claims::speedup(&b1_raw, &runs.raw_of(*c), &speed_opts)
        } else {
            None
        };
        let b1_scores: Vec<f64> = baseline
            .config
            .filter(|b| b != c)
            .map(|b| runs.used.iter().filter(|u| u.config == b).map(|u| u.score).collect())
            .unwrap_or_default();
        let improvement_over_b1 = claims::improvement(
            &scores,
            &b1_scores,
            opts.importance.bootstrap,
            opts.importance.seed,
            opts.importance.level,
        );
        configs.push(ConfigSummary {
            config: c.id(),
            label: label.clone(),
            regions: c.names().into_iter().map(str::to_string).collect(),
            role: runs.used.iter().find(|u| u.config == *c).map_or(Role::Unknown, |u| u.role),
            runs: scores.len(),
            score,
            score_ci,
            smoothed_final: m.last().copied().unwrap_or(f64::NAN),
            epochs: m.len(),
            epochs_to_baseline: to_base,
            share_to_baseline: to_base.map(|t| t as f64 / m.len().max(1) as f64),
            speedup_study: match (baseline.epochs, to_base) {
                (Some(b), Some(t)) if t > 0 => Some(b as f64 / t as f64),
                _ => None,
            },
            speedup: speed.as_ref().and_then(|s| s.speedup),
            speed,
            improvement_over_b1,
            seed_scores: runs
                .used
                .iter()
                .filter(|u| u.config == *c)
                .map(|u| SeedScore { seed: u.seed, score: u.score, run_id: u.run_id.clone() })
                .collect(),
        });
    }
    configs
}

/// Region importance on the configurations with touch (`distinct` of them), where there are
/// at least two; why not, or what limits it, goes into `notes`.
fn region_importance(
    obs: &[Observation],
    distinct: usize,
    opts: &ReportOptions,
    notes: &mut Vec<String>,
) -> Option<Importance> {
    if distinct < 2 {
        notes.push(format!(
            "region importance needs at least two finished configurations with touch; this experiment has {distinct}"
        ));
        return None;
    }
    match importance::importance(obs, &opts.importance) {
        Ok(i) => {
            if !i.additive.identified {
                notes.push(format!(
                    "the additive model is not identified by this design ({} distinct configurations, design rank \
                        {}): {} of the varying regions are estimable; read the study's estimator and the configuration scores for the others",
                    i.additive.configs_used,
                    i.additive.parameters,
                    i.additive.estimable
                ));
            }
            notes.extend(i.additive.warnings.iter().map(|w| format!("additive model: {w}")));
            Some(i)
        }
        Err(err) => {
            notes.push(format!("region importance: {err}"));
            None
        }
    }
}

/// The curves asked for (labels, region lists or ids); where none of them has curves, the
/// baseline's and the best configuration's.
fn chosen_curves(runs: &Runs, opts: &ReportOptions, baseline: &Baseline, best: &[ConfigScore]) -> Vec<CurveSummary> {
    let mut curves: Vec<CurveSummary> = opts
        .curves
        .iter()
        .filter_map(|want| runs.order.iter().find(|(c, l)| l == want || c.to_string() == *want || c.id() == *want))
        .filter_map(|(c, l)| runs.curve_summary(*c, l.clone()))
        .collect();
    // B1 and B2 are always drawn (first), where they have curves.
    for (at, want) in ["B1", "B2"].into_iter().enumerate() {
        let found = runs.order.iter().find(|(c, l)| l == want || (want == "B1" && c.is_empty()));
        if let Some(summary) = found
            .filter(|(c, _)| !curves.iter().any(|s| s.config == c.id()))
            .and_then(|(c, l)| runs.curve_summary(*c, l.clone()))
        {
            curves.insert(at.min(curves.len()), summary);
        }
    }
    if curves.is_empty() {
        let picks = baseline.config.into_iter().chain(best.first().and_then(|b| TactileConfig::parse_id(&b.config)));
        curves = picks.filter_map(|c| runs.curve_summary(c, runs.label_of(c))).collect();
    }
    // The best configuration is always in; an experiment of a few configurations shows them all.
    let mut more: Vec<TactileConfig> =
        best.first().and_then(|b| TactileConfig::parse_id(&b.config)).into_iter().collect();
    if runs.order.len() <= MAX_CURVES {
        more.extend(runs.order.iter().map(|(c, _)| *c));
    }
    for c in more {
        if curves.len() < MAX_CURVES.max(opts.curves.len() + 2)
            && !curves.iter().any(|s| s.config == c.id())
            && let Some(summary) = runs.curve_summary(c, runs.label_of(c))
        {
            curves.push(summary);
        }
    }
    curves
}

/// Learning curves drawn in one experiment's figure at most (beyond the ones asked for).
const MAX_CURVES: usize = 6;

/// How often each region appears among `configs`, and the least and most frequent pair count.
pub(crate) fn coverage(configs: &[TactileConfig]) -> (Vec<usize>, (usize, usize)) {
    let cov = Coverage::of(configs);
    let pairs: Vec<usize> = (0..REGION_COUNT)
        .flat_map(|a| ((a + 1)..REGION_COUNT).map(move |b| (a, b)))
        .map(|(a, b)| cov.pair[a][b])
        .collect();
    (cov.region.to_vec(), (pairs.iter().copied().min().unwrap_or(0), pairs.iter().copied().max().unwrap_or(0)))
}

fn analyze_experiment(e: &Experiment, opts: &ReportOptions) -> (ExperimentReport, Vec<Observation>) {
    let mut notes = Vec::new();
    let runs = Runs::of(e, opts, &mut notes);
    let baseline = Baseline::of(&runs, &mut notes);
    let configs = config_summaries(&runs, &baseline, opts);
    let (obs, importance_design) = runs.observations();
    if !importance_design && obs.iter().any(|o| !o.config.is_empty()) {
        notes.push("no configuration of this experiment comes from an importance design (`subsets`, `fixed-plus`, \
            `adaptive`): region importance below uses every configuration with touch and the experiment has no column in Table II".into());
    }
    let mut distinct: Vec<TactileConfig> = obs.iter().map(|o| o.config).collect();
    distinct.sort();
    distinct.dedup();
    let importance = region_importance(&obs, distinct.len(), opts, &mut notes);
    let all_touch: Vec<Observation> = runs
        .used
        .iter()
        .filter(|u| !u.config.is_empty())
        .map(|u| Observation { config: u.config, seed: u.seed, score: u.score })
        .collect();
    let best: Vec<ConfigScore> = importance::config_scores(&all_touch).into_iter().take(opts.best).collect();
    let curves = chosen_curves(&runs, opts, &baseline, &best);
    let (coverage, pair_range) = coverage(&distinct);
    let report = ExperimentReport {
        name: e.name.clone(),
        sweep: e.sweep.clone(),
        object: e.object.clone(),
        regime: e.regime.clone(),
        sensing: e.sensing.clone(),
        touch: e.touch.clone(),
        runs_planned: e.runs.len(),
        runs_used: runs.used.len(),
        missing: runs.missing,
        baseline_final: baseline.level,
        baseline_epochs: baseline.epochs,
        speed_target: baseline.target,
        short_curves: runs.short,
        importance_design,
        configs,
        importance,
        notes,
        best,
        curves,
        coverage,
        pair_range,
    };
    (report, if importance_design { obs } else { Vec::new() })
}

/// Analyse experiments. A set with no finished run at all is an error.
pub fn analyze(experiments: &[Experiment], opts: &ReportOptions) -> Result<Report, String> {
    let (reports, obs): (Vec<ExperimentReport>, Vec<Vec<Observation>>) =
        experiments.iter().map(|e| analyze_experiment(e, opts)).unzip();
    if reports.iter().all(|r| r.runs_used == 0) {
        let planned: usize = reports.iter().map(|r| r.runs_planned).sum();
        return Err(format!(
            "no finished runs to analyse ({planned} runs planned, none done with metrics); run the sweep first \
                (`tactile run PLAN`) or check `tactile status`"
        ));
    }
    let (table2, table2_additive) = table2(&reports, opts);
    Ok(Report {
        options: opts.clone(),
        table1: table1(&reports, opts),
        table2,
        table2_additive,
        table_best: best_table(&reports),
        partial: reports.iter().any(|r| !r.missing.is_empty()),
        interactions: interactions(&reports, &obs, opts),
        headlines: reports.iter().map(|e| headline::of(e, opts.importance.top_k, opts.score.as_str())).collect(),
        regimes: regimes::across(&reports, opts.importance.bootstrap, opts.importance.seed),
        sensing: sensing::across(&reports, opts.importance.bootstrap, opts.importance.seed),
        experiments: reports,
    })
}

/// The object x region interaction of every sweep with two or more objects, on the runs of
/// their importance designs.
pub(crate) fn interactions(
    reports: &[ExperimentReport],
    obs: &[Vec<Observation>],
    opts: &ReportOptions,
) -> Vec<SweepInteraction> {
    let mut keys: Vec<(&str, Option<&str>)> = Vec::new();
    for r in reports {
        let cell = r.regime.as_deref().or(r.sensing.as_ref().map(|s| s.label.as_str()));
        if !keys.contains(&(r.sweep.as_str(), cell)) {
            keys.push((r.sweep.as_str(), cell));
        }
    }
    keys.into_iter()
        .filter_map(|(sweep, regime)| {
            let here = |r: &ExperimentReport| {
                r.sweep == sweep && r.regime.as_deref().or(r.sensing.as_ref().map(|s| s.label.as_str())) == regime
            };
            let per: Vec<(String, Vec<Observation>)> = reports
                .iter()
                .zip(obs)
                .filter(|(r, o)| here(r) && !o.is_empty())
                .map(|(r, o)| (r.object.clone(), o.clone()))
                .collect();
            let objects = reports.iter().filter(|r| here(r)).count();
            let name = regime.map_or_else(|| sweep.to_string(), |g| format!("{sweep}/{g}"));
            (objects >= 2).then(|| match claims::interaction(&per, opts.importance.bootstrap, opts.importance.seed) {
                Ok(t) => SweepInteraction { sweep: name.clone(), test: Some(t), problem: None },
                Err(e) => SweepInteraction { sweep: name.clone(), test: None, problem: Some(e) },
            })
        })
        .collect()
}

/// Table I: the latitude groups, from the experiments of a `latitude` design (configurations
/// labelled by their row; the distal row may carry the label B2, so rows also match by regions).
pub(crate) fn table1(reports: &[ExperimentReport], opts: &ReportOptions) -> Option<Table> {
    let rows = latitude_groups(regions::index_of(tactile_core::design::LATITUDE_THUMB_MIDDLE));
    let row_names: Vec<&str> = rows.iter().map(|(l, _)| l.as_str()).collect();
    let latitude_exps: Vec<&ExperimentReport> =
        reports.iter().filter(|r| r.configs.iter().any(|c| row_names.contains(&c.label.as_str()))).collect();
    let cells: Vec<Option<&ConfigSummary>> = rows
        .iter()
        .map(|(lat, cfg)| {
            latitude_exps
                .iter()
                .flat_map(|r| r.configs.iter())
                .find(|c| c.label == lat.as_str() || c.config == cfg.id())
        })
        .collect();
    let row = |name: &str, cell: &dyn Fn(Option<&ConfigSummary>) -> String| {
        std::iter::once(name.to_string()).chain(cells.iter().map(|c| cell(*c))).collect::<Vec<_>>()
    };
    cells.iter().any(Option::is_some).then(|| Table {
        caption: format!(
            "Table I: impact of sensor placement latitude (score: {}; convergence speed: B1's epochs to {:.0} % of \
                its rise over the row's, > N epochs when the row never gets there in its N; epochs to B1's final level: the study's measure)",
            opts.score.meaning(opts.window),
            claims::SPEEDUP_SHARE * 100.0
        ),
        header: ["Exp 1", "distal phalanges", "middle phalanges", "proximal phalanges", "upper palm"].map(String::from).to_vec(),
        rows: vec![
            row("consecutive successes", &|c| f2(c.map(|c| c.score), 2)),
            row("convergence speed", &|c| c.and_then(|c| c.speed.as_ref()).map_or("-".into(), |s| s.display().split(" [").next().unwrap_or_default().to_string())),
            row("convergence speed 95 % interval", &|c| c.and_then(|c| c.speed.as_ref()).and_then(|s| s.ci).map_or("-".into(), |(lo, hi)| format!("[{lo:.1}, {hi:.1}]"))),
            row("epochs to B1's final level", &|c| match c.and_then(|c| c.epochs_to_baseline.zip(c.share_to_baseline)) {
                Some((e, s)) => format!("{e} ({:.0} %)", s * 100.0),
                None => "-".into(),
            }),
        ],
    })
}

/// Table II, one column per experiment with region importance: the study's estimator, and the
/// additive model with its intervals.
pub(crate) fn table2(reports: &[ExperimentReport], opts: &ReportOptions) -> (Table, Table) {
    let with_imp: Vec<(&ExperimentReport, &Importance)> =
        reports.iter().filter(|r| r.importance_design).filter_map(|r| r.importance.as_ref().map(|i| (r, i))).collect();
    let mut header = vec!["region".to_string()];
    header.extend(with_imp.iter().map(|(r, _)| format!("{} ({})", r.sweep, r.object)));
    let mut study = Vec::new();
    let mut additive = Vec::new();
    for (i, n) in regions::names().enumerate() {
        study.push(
            std::iter::once(n.to_string())
                .chain(with_imp.iter().map(|(_, imp)| f2(imp.study.normalised[i], 3)))
                .collect(),
        );
        additive.push(
            std::iter::once(n.to_string())
                .chain(with_imp.iter().map(|(_, imp)| {
                    let e = &imp.additive.regions[i];
                    match (e.normalised, e.normalised_ci) {
                        (Some(v), Some((lo, hi))) => format!("{v:.3} [{lo:.2}, {hi:.2}]"),
                        (Some(v), None) => format!("{v:.3}"),
                        _ => "-".into(),
                    }
                }))
                .collect(),
        );
    }
    study.push(
        std::iter::once("range (% of min)".to_string())
            .chain(with_imp.iter().map(|(_, i)| f2(i.study.range_pct_of_min, 1)))
            .collect(),
    );
    study.push(
        std::iter::once("range 95 % interval".to_string())
            .chain(
                with_imp
                    .iter()
                    .map(|(_, i)| i.study.range_ci.map_or("-".into(), |(lo, hi)| format!("[{lo:.1}, {hi:.1}]"))),
            )
            .collect(),
    );
    study.push(
        std::iter::once("range permutation p".to_string())
            .chain(with_imp.iter().map(|(_, i)| f2(i.study.range_p_value, 3)))
            .collect(),
    );
    let runs_row: Vec<String> = std::iter::once("runs used".to_string())
        .chain(with_imp.iter().map(|(_, i)| i.additive.runs_used.to_string()))
        .collect();
    study.push(runs_row.clone());
    additive.push(runs_row);
    (
        Table {
            caption: "Table II: relative importance of the 19 regions, the study's estimator (mean score of the \
                configurations containing the region, 0 worst, 1 best; - : fixed or absent)"
                .into(),
            header: header.clone(),
            rows: study,
        },
        Table {
            caption: format!(
                "Table II (additive model): normalised effects with bootstrap 95 % intervals ({} \
            replicates)",
                opts.importance.bootstrap
            ),
            header,
            rows: additive,
        },
    )
}

/// The five best configurations of each experiment.
fn best_table(reports: &[ExperimentReport]) -> Table {
    let rows = reports
        .iter()
        .flat_map(|r| {
            r.best.iter().take(5).map(|b| {
                vec![
                    r.name.clone(),
                    b.regions.join("+"),
                    b.runs.to_string(),
                    format!("{:.2}", b.mean),
                    b.ci.map_or("-".into(), |(lo, hi)| format!("[{lo:.2}, {hi:.2}]")),
                    f2(b.predicted, 2),
                ]
            })
        })
        .collect();
    Table {
        caption: "Best configurations (mean score over seeds, 95 % t-interval, additive-model prediction)".into(),
        header: ["experiment", "configuration", "runs", "score", "95 % interval", "predicted"]
            .map(String::from)
            .to_vec(),
        rows,
    }
}

/// Heat-map regions of an experiment: `additive` picks the model, else the study's estimator.
pub fn heat_regions(imp: &Importance, additive: bool) -> Vec<HeatRegion> {
    regions::regions()
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (value, ci) = if additive {
                (imp.additive.regions[i].normalised, imp.additive.regions[i].normalised_ci)
            } else {
                (imp.study.normalised[i], imp.study.normalised_ci[i])
            };
            HeatRegion { name: r.name.clone(), draw: r.draw, value, ci, finger: r.finger.as_str().to_string() }
        })
        .collect()
}

/// An experiment's region importance: the fit in a sentence, both heat maps, the ranking.
/// The fewest configurations a region's value of the study's estimator may rest on for it to be
/// drawn on the hand: with one or two, a region's "importance" is one or two runs' scores.
pub const STUDY_MIN_CONFIGS: usize = 3;

/// Which pictures of region importance the design supports: the study's estimator when every
/// region with a value rests on [`STUDY_MIN_CONFIGS`] or more configurations, the additive model
/// when it can estimate some region's effect.
pub fn pictures_supported(imp: &Importance) -> (bool, bool) {
    let counts = &imp.study.configs_per_region;
    let study =
        imp.study.mean_score.iter().zip(counts).filter(|(v, _)| v.is_some()).all(|(_, n)| *n >= STUDY_MIN_CONFIGS)
            && imp.study.mean_score.iter().any(Option::is_some);
    (study, imp.additive.estimable > 0)
}

/// Options as JSON (for the Python binding): `{"window": 50, "score": "tail", "bootstrap": 1000,
/// "top_k": 5, "seed": 0, "curves": ["B1", "B2"], "best": 10}`, every key optional.
pub fn options_from_json(text: &str) -> Result<ReportOptions, String> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Wire {
        window: Option<usize>,
        score: Option<String>,
        bootstrap: Option<usize>,
        top_k: Option<usize>,
        seed: Option<u64>,
        curves: Option<Vec<String>>,
        best: Option<usize>,
    }
    let w: Wire =
        serde_json::from_str(if text.trim().is_empty() { "{}" } else { text }).map_err(|e| format!("options: {e}"))?;
    let d = ReportOptions::default();
    let score = match w.score {
        None => d.score,
        Some(s) => {
            ScoreKind::parse(&s).ok_or_else(|| format!("options: score must be {}, found `{s}`", ScoreKind::names()))?
        }
    };
    let top_k = w.top_k.unwrap_or(d.importance.top_k);
    if !(1..=REGION_COUNT).contains(&top_k) {
        return Err(format!("options: top_k must be between 1 and {REGION_COUNT}"));
    }
    Ok(ReportOptions {
        window: w.window.unwrap_or(d.window).max(1),
        score,
        importance: ImportanceOptions {
            bootstrap: w.bootstrap.unwrap_or(d.importance.bootstrap),
            top_k,
            seed: w.seed.unwrap_or(0),
            level: d.importance.level,
        },
        curves: w.curves.unwrap_or(d.curves),
        best: w.best.unwrap_or(d.best),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::RunData;

    /// A finished run whose curve holds `level` for `epochs` epochs (a score of `level` under any
    /// rule), or an unfinished one in state `status`.
    fn run(label: &str, regions: &[&str], seed: u64, level: f64, status: &str) -> RunData {
        let done = status == "done";
        RunData {
            run_id: format!("{label}-s{seed}"),
            config: TactileConfig::from_names(regions.iter().copied()).expect("regions"),
            label: label.into(),
            seed,
            done,
            status: status.into(),
            epochs_total: 40,
            curve: done.then(|| vec![level; 40]),
            result_score: None,
            problem: None,
            result_score_kind: None,
            role: Role::Baseline,
            torn_metrics_line: None,
        }
    }

    fn experiment(runs: Vec<RunData>) -> Experiment {
        Experiment {
            name: "e".into(),
            sweep: "e".into(),
            object: "tennis".into(),
            runs,
            touch: None,
            regime: None,
            sensing: None,
        }
    }

    const B2: [&str; 5] = ["FFdis", "MFdis", "RFdis", "LFdis", "THdis"];

    fn opts() -> ReportOptions {
        ReportOptions {
            window: 5,
            importance: ImportanceOptions { bootstrap: 200, ..ImportanceOptions::default() },
            ..ReportOptions::default()
        }
    }

    #[test]
    fn each_configuration_is_summarised_over_its_seeds_and_paired_with_b1_by_seed() {
        // A seed effect shared by B1 and B2 (seed s adds 2s): pairing removes it.
        let mut runs = Vec::new();
        for s in 0..4u64 {
            runs.push(run("B1", &[], s, 1.0 + 2.0 * s as f64, "done"));
            runs.push(run("B2", &B2, s, 1.5 + 2.0 * s as f64 + if s % 2 == 0 { 0.1 } else { -0.1 }, "done"));
        }
        let rep = analyze(&[experiment(runs)], &opts()).expect("report");
        let e = &rep.experiments[0];
        assert_eq!((e.runs_planned, e.runs_used), (8, 8));
        let b1 = e.b1().expect("B1");
        let b2 = e.configs.iter().find(|c| c.label == "B2").expect("B2");
        assert_eq!((b1.runs, b2.runs), (4, 4));
        assert!((b1.score - 4.0).abs() < 1e-9 && (b2.score - 4.5).abs() < 1e-9, "{} {}", b1.score, b2.score);
        let pairs = b2.paired_with(b1);
        assert_eq!(pairs.len(), 4);
        assert!(pairs.iter().all(|(_, b, c)| (c - b - 0.5).abs() < 0.11));
        // The answer uses the pairs: a tight interval around +0.5 despite the seed spread of 2.6.
        let touch = rep.headlines[0].touch.as_ref().expect("touch answer");
        let (lo, hi) = touch.ci.expect("interval");
        assert!(lo > 0.2 && hi < 0.8 && (touch.difference - 0.5).abs() < 1e-9, "{touch:?}");
    }

    #[test]
    fn unfinished_runs_are_listed_as_missing_with_their_state_and_not_used() {
        let runs = vec![
            run("B1", &[], 0, 1.0, "done"),
            run("B1", &[], 1, 1.0, "running"),
            run("B2", &B2, 0, 2.0, "failed"),
            run("B2", &B2, 1, 2.0, "pending"),
        ];
        let rep = analyze(&[experiment(runs)], &opts()).expect("report");
        let e = &rep.experiments[0];
        assert_eq!((e.runs_planned, e.runs_used), (4, 1));
        let states: Vec<(&str, &str)> = e.missing.iter().map(|m| (m.run_id.as_str(), m.status.as_str())).collect();
        assert_eq!(states, [("B1-s1", "running"), ("B2-s0", "failed"), ("B2-s1", "pending")]);
        assert!(rep.partial);
        assert!(e.configs.iter().all(|c| c.label != "B2"), "no finished B2 run, so no B2 summary");
        assert!(rep.headlines[0].touch.is_none());
        let p = crate::report::findings::Progress::of(e);
        assert_eq!((p.used, p.running, p.waiting, p.failed), (1, 1, 1, 1));
    }

    #[test]
    fn with_few_configurations_every_curve_is_drawn_and_the_best_come_first() {
        let mut runs = vec![run("B1", &[], 0, 1.0, "done"), run("B2", &B2, 0, 2.0, "done")];
        for (i, r) in ["FFprox", "MFprox", "RFprox"].iter().enumerate() {
            runs.push(run(r, &[r], 0, 3.0 + i as f64, "done"));
        }
        let rep = analyze(&[experiment(runs)], &opts()).expect("report");
        let e = &rep.experiments[0];
        let drawn: Vec<&str> = e.curves.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(drawn.len(), 5, "{drawn:?}");
        assert_eq!(e.best.first().map(|b| b.regions.clone()), Some(vec!["RFprox".to_string()]), "{:?}", e.best);
        // Four configurations with touch and no residual degrees of freedom: the additive model
        // only repeats each mean, so no prediction is shown.
        assert!(e.best.iter().all(|b| b.predicted.is_none()), "{:?}", e.best);
    }

    #[test]
    fn options_are_read_with_their_defaults_and_checked() {
        let o = options_from_json("").expect("defaults");
        let d = ReportOptions::default();
        assert_eq!((o.window, o.score, &o.curves, o.best), (d.window, d.score, &d.curves, d.best));
        let o = options_from_json(r#"{"window": 0, "score": "auc", "top_k": 3}"#).expect("options");
        assert_eq!((o.window, o.score, o.importance.top_k), (1, ScoreKind::Auc, 3));
        assert!(options_from_json(r#"{"score": "best"}"#).unwrap_err().contains("score must be"));
        assert!(options_from_json(r#"{"top_k": 20}"#).unwrap_err().contains("top_k must be between 1 and 19"));
        assert!(options_from_json(r#"{"windw": 3}"#).unwrap_err().contains("unknown field"));
    }
}
