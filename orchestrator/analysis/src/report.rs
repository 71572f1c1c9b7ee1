//! The report of a sweep: every number (per run, per configuration, per region) assembled from
//! the experiments, and written as Markdown and CSV tables in the study's layouts, SVG and PNG
//! figures, one self-contained HTML page and a JSON file.

use crate::claims::{self, Improvement, Interaction, SpeedOptions, Speedup, Target};
use crate::curve::{self, CurveFlag, ScoreKind};
use crate::importance::{self, ConfigScore, Importance, ImportanceOptions, Observation};
use crate::page::{self, PageOptions};
use crate::plots::{self, CurveLine, CurvePlot, HeatMap, HeatRegion, RankPlot, RankRow, esc};
use crate::stats;
use crate::sweep::{Experiment, Role};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tactile_core::TactileConfig;
use tactile_core::design::{Coverage, latitude_groups};
use tactile_core::regions::{self, REGION_COUNT};

/// What to compute.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportOptions {
    /// Moving-average window (epochs).
    pub window: usize,
    /// Which number of the smoothed curve is a run's score.
    pub score: ScoreKind,
    /// Bootstrap and top-k settings.
    pub importance: ImportanceOptions,
    /// Labels (or region lists like `THdis+FFdis`) of the configurations whose curves are drawn.
    pub curves: Vec<String>,
    /// Best configurations listed per experiment.
    pub best: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            window: curve::DEFAULT_WINDOW,
            score: ScoreKind::default(),
            importance: ImportanceOptions::default(),
            curves: vec!["B1".into(), "B2".into()],
            best: 10,
        }
    }
}

/// A table: header and rows of formatted cells.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// Caption.
    pub caption: String,
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// As GitHub Markdown.
    pub fn to_markdown(&self) -> String {
        let mut s =
            format!("{}\n\n| {} |\n|{}\n", self.caption, self.header.join(" | "), "---|".repeat(self.header.len()));
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }

    /// As CSV.
    pub fn to_csv(&self) -> String {
        let cell = |c: &String| {
            if c.contains(',') || c.contains('"') { format!("\"{}\"", c.replace('"', "\"\"")) } else { c.clone() }
        };
        let mut s = self.header.iter().map(cell).collect::<Vec<_>>().join(",") + "\n";
        for r in &self.rows {
            s += &(r.iter().map(cell).collect::<Vec<_>>().join(",") + "\n");
        }
        s
    }

    /// As a LaTeX `table` with booktabs rules (`\usepackage{booktabs}`), every cell escaped.
    pub fn to_latex(&self) -> String {
        fn esc(s: &str) -> String {
            let mut out = String::new();
            for c in s.chars() {
                match c {
                    '\\' => out.push_str("\\textbackslash{}"),
                    '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                        out.push('\\');
                        out.push(c);
                    }
                    '~' => out.push_str("\\textasciitilde{}"),
                    '^' => out.push_str("\\textasciicircum{}"),
                    c => out.push(c),
                }
            }
            out
        }
        let cols = "l".to_string() + &"r".repeat(self.header.len().saturating_sub(1));
        let row = |cells: &[String]| cells.iter().map(|c| esc(c)).collect::<Vec<_>>().join(" & ") + " \\\\\n";
        let mut s = format!(
            "\\begin{{table}}[t]\n\\centering\n\\caption{{{}}}\n\\begin{{tabular}}{{{cols}}}\n\\toprule\n",
            esc(&self.caption)
        );
        s += &row(&self.header);
        s += "\\midrule\n";
        for r in &self.rows {
            s += &row(r);
        }
        s += "\\bottomrule\n\\end{tabular}\n\\end{table}\n";
        s
    }

    fn to_html(&self) -> String {
        page::table(&self.caption, &self.header, &self.rows)
    }
}

/// A run that did not contribute, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissingRun {
    /// Run id.
    pub run_id: String,
    /// Configuration label.
    pub label: String,
    /// Seed.
    pub seed: u64,
    /// Its state.
    pub status: String,
    /// Why it is left out.
    pub reason: String,
}

/// One configuration of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfigSummary {
    /// Canonical id.
    pub config: String,
    /// Label.
    pub label: String,
    /// Region names.
    pub regions: Vec<String>,
    /// What the configuration is for (`importance`: one of a subsets, fixed-plus or adaptive
    /// design, the runs region importance and Table II use).
    pub role: Role,
    /// Finished runs (seeds) used.
    pub runs: usize,
    /// Mean score over seeds.
    pub score: f64,
    /// 95 % t-interval over seeds.
    pub score_ci: Option<(f64, f64)>,
    /// Final value of the mean smoothed curve.
    pub smoothed_final: f64,
    /// Epochs of the mean curve.
    pub epochs: usize,
    /// Epochs the mean smoothed curve needs to reach B1's final level (the study's measure).
    pub epochs_to_baseline: Option<usize>,
    /// The same as a share of its training.
    pub share_to_baseline: Option<f64>,
    /// The study's speed-up: B1's epochs to its own final value divided by this configuration's
    /// epochs to it. While B1 still rises it first reaches its final value at its last epoch, so
    /// this is then the run length over `epochs_to_baseline`; on a plateau it is wherever the
    /// noise first touches the last value.
    pub speedup_study: Option<f64>,
    /// The speed-up to 80 % of B1's rise ([`claims`]): B1's epochs to the target over this
    /// configuration's; `None` when it never reaches it (see `speed.speedup_below`).
    pub speedup: Option<f64>,
    /// The speed-up in full: epochs to the target, censoring, the bootstrap interval and what it
    /// resamples.
    pub speed: Option<Speedup>,
    /// The probability that a run of this configuration scores above a run of B1 (rliable's
    /// probability of improvement), with a stratified bootstrap interval over seeds.
    pub improvement_over_b1: Option<Improvement>,
    /// Every finished run's score, by seed (what `score` and its interval are computed from).
    pub seed_scores: Vec<SeedScore>,
}

impl ConfigSummary {
    /// `(seed, other's score, this one's score)` for the seeds both finished, in this one's order:
    /// the pairs a comparison paired by seed is computed from.
    pub fn paired_with(&self, other: &ConfigSummary) -> Vec<(u64, f64, f64)> {
        self.seed_scores
            .iter()
            .filter_map(|x| other.seed_scores.iter().find(|y| y.seed == x.seed).map(|y| (x.seed, y.score, x.score)))
            .collect()
    }
}

/// One run's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedScore {
    /// Seed.
    pub seed: u64,
    /// Score.
    pub score: f64,
    /// Run id.
    pub run_id: String,
}

/// A run whose curve is shorter than the smoothing window or than its planned epochs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShortCurve {
    /// Run id.
    pub run_id: String,
    /// Configuration label.
    pub label: String,
    /// Seed.
    pub seed: u64,
    /// What is short.
    pub flags: Vec<CurveFlag>,
}

/// A learning curve over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveSummary {
    /// Label.
    pub label: String,
    /// Configuration id.
    pub config: String,
    /// Seeds averaged.
    pub seeds: usize,
    /// Mean smoothed curve.
    pub mean: Vec<f64>,
    /// 95 % t-band over seeds (two or more seeds).
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// Everything about one experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExperimentReport {
    /// Name.
    pub name: String,
    /// Sweep.
    pub sweep: String,
    /// Object.
    pub object: String,
    /// The plan's `[[regime]]` of these runs (`None` in plans without regimes).
    pub regime: Option<String>,
    /// What the regions felt (`task.touch`).
    pub touch: Option<String>,
    /// Runs in the plan.
    pub runs_planned: usize,
    /// Finished runs with a score.
    pub runs_used: usize,
    /// Runs left out.
    pub missing: Vec<MissingRun>,
    /// B1's final smoothed level.
    pub baseline_final: Option<f64>,
    /// Epochs B1 needs to reach it.
    pub baseline_epochs: Option<usize>,
    /// The speed-up's target on B1's curve (its start, end level and 80 % of the rise).
    pub speed_target: Option<Target>,
    /// Runs used whose curves are shorter than the window or than planned.
    pub short_curves: Vec<ShortCurve>,
    /// Region importance is estimated on runs of importance designs (`subsets`, `fixed-plus`,
    /// `adaptive`) only; `false` when the experiment has none (then on every configuration with
    /// touch, and it has no column in Table II).
    pub importance_design: bool,
    /// Per configuration, in plan order.
    pub configs: Vec<ConfigSummary>,
    /// Region importance (where at least two configurations with touch finished).
    pub importance: Option<Importance>,
    /// Why importance is missing or limited.
    pub notes: Vec<String>,
    /// Best configurations with touch.
    pub best: Vec<ConfigScore>,
    /// Curves of the chosen configurations.
    pub curves: Vec<CurveSummary>,
    /// How often each region appears among the finished configurations.
    pub coverage: Vec<usize>,
    /// Least and most frequent pair count.
    pub pair_range: (usize, usize),
}

impl ExperimentReport {
    /// B1: the configuration labelled B1, else the one without touch.
    pub fn b1(&self) -> Option<&ConfigSummary> {
        self.configs.iter().find(|c| c.label == "B1").or_else(|| self.configs.iter().find(|c| c.regions.is_empty()))
    }
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Options used.
    pub options: ReportOptions,
    /// Per experiment.
    pub experiments: Vec<ExperimentReport>,
    /// Table I (latitude), if any experiment holds the latitude groups.
    pub table1: Option<Table>,
    /// Table II, the study's estimator.
    pub table2: Table,
    /// Table II, the additive model with intervals.
    pub table2_additive: Table,
    /// Best configurations per experiment.
    pub table_best: Table,
    /// Some runs are missing.
    pub partial: bool,
    /// Per sweep with several objects: does region importance depend on the object?
    pub interactions: Vec<SweepInteraction>,
    /// The answer of each experiment, as the top of the page gives it.
    pub headlines: Vec<crate::headline::Headline>,
    /// Per sweep with `[[regime]]` tables: each configuration's gain over B1 in every regime and
    /// whether it changes along them ([`crate::regimes`]).
    pub regimes: Vec<crate::regimes::TouchAcrossRegimes>,
}

/// The object x region interaction test of one sweep, or why there is none.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepInteraction {
    /// Sweep.
    pub sweep: String,
    /// The test.
    pub test: Option<Interaction>,
    /// Why it could not be computed.
    pub problem: Option<String>,
}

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
struct Runs {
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
                "{} run(s) have curves shorter than the {}-epoch window or than their planned epochs, so their scores are from an earlier stage of training than the others' or average a clipped window: {}",
                short.len(),
                opts.window,
                short.iter().map(|s| format!("{} seed {} ({})", s.label, s.seed, s.flags.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))).collect::<Vec<_>>().join(", ")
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
struct Baseline {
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
                        "B1's curve does not rise (the mean of its last {:.0} % is not above its first value): the speed-up to {:.0} % of B1's rise is not available",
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
                    "the additive model is not identified by this design ({} distinct configurations, design rank {}): {} of the varying regions are estimable; read the study's estimator and the configuration scores for the others",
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
fn coverage(configs: &[TactileConfig]) -> (Vec<usize>, (usize, usize)) {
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
        notes.push("no configuration of this experiment comes from an importance design (`subsets`, `fixed-plus`, `adaptive`): region importance below uses every configuration with touch and the experiment has no column in Table II".into());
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

/// What the regions felt, in words (`task.touch`).
fn touch_sentence(touch: Option<&str>) -> String {
    match touch {
        Some("skin") => "The regions felt every contact on their skin (task.touch = skin), finger on finger and finger on palm included: importance partly measures what the hand feels of itself.".into(),
        Some("object") | Some("object_native") => format!("The regions felt the object only (task.touch = {}).", touch.unwrap_or_default()),
        Some(other) => format!("task.touch = {other}."),
        None => "What the regions felt is not recorded (no readable spec.json).".into(),
    }
}

fn f2(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
}

/// Analyse experiments. A set with no finished run at all is an error.
pub fn analyze(experiments: &[Experiment], opts: &ReportOptions) -> Result<Report, String> {
    let (reports, obs): (Vec<ExperimentReport>, Vec<Vec<Observation>>) =
        experiments.iter().map(|e| analyze_experiment(e, opts)).unzip();
    if reports.iter().all(|r| r.runs_used == 0) {
        let planned: usize = reports.iter().map(|r| r.runs_planned).sum();
        return Err(format!(
            "no finished runs to analyse ({planned} runs planned, none done with metrics); run the sweep first (`tactile run PLAN`) or check `tactile status`"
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
        headlines: reports.iter().map(|e| crate::headline::of(e, opts.importance.top_k, opts.score.as_str())).collect(),
        regimes: crate::regimes::across(&reports, opts.importance.bootstrap, opts.importance.seed),
        experiments: reports,
    })
}

/// The object x region interaction of every sweep with two or more objects, on the runs of
/// their importance designs.
fn interactions(reports: &[ExperimentReport], obs: &[Vec<Observation>], opts: &ReportOptions) -> Vec<SweepInteraction> {
    let mut keys: Vec<(&str, Option<&str>)> = Vec::new();
    for r in reports {
        if !keys.contains(&(r.sweep.as_str(), r.regime.as_deref())) {
            keys.push((r.sweep.as_str(), r.regime.as_deref()));
        }
    }
    keys.into_iter()
        .filter_map(|(sweep, regime)| {
            let here = |r: &ExperimentReport| r.sweep == sweep && r.regime.as_deref() == regime;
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
fn table1(reports: &[ExperimentReport], opts: &ReportOptions) -> Option<Table> {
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
            "Table I: impact of sensor placement latitude (score: {}; convergence speed: B1's epochs to {:.0} % of its rise over the row's, > N epochs when the row never gets there in its N; epochs to B1's final level: the study's measure)",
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
fn table2(reports: &[ExperimentReport], opts: &ReportOptions) -> (Table, Table) {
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
            caption: "Table II: relative importance of the 19 regions, the study's estimator (mean score of the configurations containing the region, 0 worst, 1 best; - : fixed or absent)".into(),
            header: header.clone(),
            rows: study,
        },
        Table { caption: format!("Table II (additive model): normalised effects with bootstrap 95 % intervals ({} replicates)", opts.importance.bootstrap), header, rows: additive },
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

pub use crate::sweep::slug;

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

/// An image made elsewhere (the MuJoCo-painted hand) to include in the page.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraImage {
    /// Experiment name it belongs to.
    pub experiment: String,
    /// Caption.
    pub caption: String,
    /// The rendered PNG (with where its regions are beside it, `PATH.json`).
    pub path: PathBuf,
    /// The figure's file name without extension (`hand_<experiment>`).
    pub name: String,
    /// The colour bar's caption, when the render does not say.
    pub scale: String,
    /// Shown beside the experiment's answer.
    pub lead: bool,
    /// Each region's interval on the bar's scale, shown under its value.
    pub intervals: BTreeMap<String, (f64, f64)>,
}

/// File-name prefixes of what a report writes: in a folder without a manifest that the report
/// owns (the default `STORE/report` of earlier versions), [`clean`] takes these for its own.
pub const OUTPUT_PREFIXES: [&str; 14] = [
    "table1.",
    "table2.",
    "table2_additive.",
    "best_configs.",
    "heatmap_",
    "curves_",
    "ranking_",
    "hand_",
    "forces_",
    "report.json",
    "touch_regimes.",
    "touch_trend.",
    "regimes_",
    "index.html",
];

/// The manifest a report leaves in its folder: the names of every file it wrote, so that the next
/// report replaces those and nothing else.
pub const MANIFEST: &str = ".tactile-report.json";

/// The files an earlier report wrote into `dir`: its manifest's list; without a manifest, in a
/// folder the report owns (`owned`: the default `STORE/report`), the files its prefixes name;
/// else none.
pub fn previous_outputs(dir: &Path, owned: bool) -> Result<Vec<String>, String> {
    let manifest = dir.join(MANIFEST);
    match std::fs::read_to_string(&manifest) {
        Ok(text) => serde_json::from_str::<Vec<String>>(&text).map_err(|e| {
            format!("{}: not a report manifest ({e}): remove it, or choose another --out", manifest.display())
        }),
        Err(_) if !owned => Ok(Vec::new()),
        Err(_) => {
            let Ok(entries) = std::fs::read_dir(dir) else { return Ok(Vec::new()) };
            Ok(entries
                .flatten()
                .filter(|e| e.path().is_file())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| OUTPUT_PREFIXES.iter().any(|p| n.starts_with(p)))
                .collect())
        }
    }
}

/// Remove what an earlier report wrote into `dir` ([`previous_outputs`]), so that a report never
/// shows a stale table or figure; a file it did not write is never touched.
pub fn clean(dir: &Path, owned: bool) -> Result<(), String> {
    for name in previous_outputs(dir, owned)? {
        // A manifest names files, never paths: a name with a separator is not ours to remove.
        if name.contains('/') || name.contains('\\') || name == ".." {
            continue;
        }
        let p = dir.join(&name);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|err| format!("{}: {err}", p.display()))?;
        }
    }
    let _ = std::fs::remove_file(dir.join(MANIFEST));
    Ok(())
}

/// An error naming `path` if it exists: after [`clean`], a file there is someone else's.
pub fn refuse_clash(path: &Path) -> Result<(), String> {
    if path.exists() {
        return Err(format!(
            "{} exists and is not a file an earlier report wrote (no report manifest lists it): a report replaces only its own files; move it, or choose another --out",
            path.display()
        ));
    }
    Ok(())
}

/// The files of a report, written atomically into its folder as the page is assembled.
struct Output<'a> {
    dir: &'a Path,
    /// Written so far, relative to `dir`.
    files: Vec<String>,
    /// The page's body so far.
    html: String,
    /// Per experiment, the figure shown beside its answer.
    lead: Vec<(String, String)>,
    /// What could not be made (shown in the details).
    problems: Vec<String>,
    /// The curves' moving-average window (epochs).
    window: usize,
}

impl Output<'_> {
    /// Write `name` (atomically: a temporary file renamed over it); a file of that name this
    /// report did not write is an error.
    fn put(&mut self, name: &str, bytes: &[u8]) -> Result<(), String> {
        let p = self.dir.join(name);
        if !self.files.iter().any(|f| f == name) {
            refuse_clash(&p)?;
        }
        let tmp = self.dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, bytes)
            .and_then(|_| std::fs::rename(&tmp, &p))
            .map_err(|e| format!("{}: {e}", p.display()))?;
        self.files.push(name.to_string());
        Ok(())
    }

    /// Write `t` as `name.md`, `name.csv` and `name.tex` (booktabs), and add it to the page.
    fn table(&mut self, name: &str, t: &Table) -> Result<(), String> {
        self.put(&format!("{name}.md"), t.to_markdown().as_bytes())?;
        self.put(&format!("{name}.csv"), t.to_csv().as_bytes())?;
        self.put(&format!("{name}.tex"), t.to_latex().as_bytes())?;
        self.html.push_str(&t.to_html());
        Ok(())
    }

    /// Write `svg` as `name.svg` and, rendered by resvg, `name.png`, and add it to the page with
    /// `caption`; returns the page's HTML of it.
    fn figure(&mut self, name: &str, svg: &str, caption: &str) -> Result<String, String> {
        self.put(&format!("{name}.svg"), svg.as_bytes())?;
        match plots::png(svg) {
            Ok(png) => self.put(&format!("{name}.png"), &png)?,
            Err(e) => {
                if !self.problems.iter().any(|p| p.starts_with("PNG figures")) {
                    self.problems.push(format!("PNG figures not written: {e}"));
                }
            }
        }
        let html = page::figure(&page::inline_svg(svg), caption);
        self.html.push_str(&html);
        Ok(html)
    }
}

/// Write the report into `dir` (created); returns the files written, relative to `dir`. The page
/// opens with the answer of every experiment, then the tables and figures, then the details.
pub fn write(
    dir: &Path,
    report: &Report,
    extra: &[ExtraImage],
    notes: &[String],
    opts: &PageOptions,
) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for name in ["index.html", "report.json"] {
        refuse_clash(&dir.join(name))?;
    }
    let mut out = Output {
        dir,
        files: Vec::new(),
        html: String::from("<section id=\"results\"><h2>Tables and figures</h2>\n"),
        lead: Vec::new(),
        problems: Vec::new(),
        window: report.options.window,
    };
    let written = write_into(&mut out, report, extra, notes, opts);
    // The manifest lists what was written even when a clash stopped the report halfway, so that
    // the next report replaces those files and only those.
    let mut manifest = out.files.clone();
    if written.is_ok() {
        for x in extra {
            if let Some(n) = x.path.file_name().map(|n| n.to_string_lossy().into_owned()) {
                manifest.push(format!("{n}.json"));
                manifest.push(n);
            }
        }
    }
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| e.to_string())?;
    std::fs::write(dir.join(MANIFEST), text).map_err(|e| format!("{}: {e}", dir.join(MANIFEST).display()))?;
    written.map(|_| out.files)
}

fn write_into(
    out: &mut Output<'_>,
    report: &Report,
    extra: &[ExtraImage],
    notes: &[String],
    opts: &PageOptions,
) -> Result<(), String> {
    if let Some(t1) = &report.table1 {
        out.table("table1", t1)?;
    } else {
        out.html
            .push_str("<p class=\"note\">Table I: no experiment holds the latitude groups (design `latitude`).</p>\n");
    }
    if report.table2.header.len() > 1 {
        out.table("table2", &report.table2)?;
        out.table("table2_additive", &report.table2_additive)?;
    } else {
        out.html.push_str("<p class=\"note\">Table II: no experiment has an importance design (`subsets`, `fixed-plus` or `adaptive`), so there is no column to show.</p>\n");
    }
    out.table("best_configs", &report.table_best)?;
    let mut regime_lead = String::new();
    if !report.regimes.is_empty() {
        out.html.push_str("<h3 id=\"regimes\">Touch across regimes</h3>\n");
        out.table("touch_regimes", &crate::regimes::table(&report.regimes))?;
        out.table("touch_trend", &crate::regimes::trend_table(&report.regimes))?;
        for t in &report.regimes {
            let svg = plots::ranking(&crate::regimes::forest(t, &report.options.score.meaning(report.options.window)));
            let name = format!("regimes_{}", slug(&format!("{}_{}_{}", t.sweep, t.object, t.label)));
            let html = out.figure(&name, &svg, &format!("{} - B1 in every regime, paired by seed", t.label))?;
            let _ = writeln!(
                regime_lead,
                "<p><b>Touch across regimes ({}, {})</b> {}</p>{html}",
                esc(&t.sweep),
                esc(&t.label),
                esc(&t.sentence)
            );
        }
    }
    for e in &report.experiments {
        write_experiment(out, e, extra)?;
    }
    out.html.push_str("</section>\n");
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    out.put("report.json", json.as_bytes())?;
    let lead = std::mem::take(&mut out.lead);
    let (headlines, _) =
        page::headline_section(report, &|e| lead.iter().find(|(n, _)| *n == e.name).map(|(_, h)| h.clone()));
    let mut answer = regime_lead + &headlines;
    for i in &report.interactions {
        let _ = writeln!(
            answer,
            "<p><b>Does importance depend on the object? ({})</b> {}</p>",
            esc(&i.sweep),
            esc(&interaction_sentence(i))
        );
    }
    let mut all_notes = notes.to_vec();
    all_notes.extend(out.problems.iter().cloned());
    let details = intro_html(report) + &page::details_section(report, &all_notes, opts);
    let title = format!(
        "Where touch matters: {}",
        report
            .experiments
            .iter()
            .map(|e| e.sweep.as_str())
            .fold(Vec::<&str>::new(), |mut v, s| {
                if !v.contains(&s) {
                    v.push(s)
                }
                v
            })
            .join(", ")
    );
    let refresh = opts.refresh_s.filter(|_| crate::headline::Progress::total(&report.experiments).in_progress());
    let results = std::mem::take(&mut out.html);
    let html = page::document(
        &title,
        &page::status_line(report, opts),
        &[
            ("answer", "The answer", answer),
            ("results", "Tables and figures", results),
            ("details", "Details", details),
        ],
        refresh,
    );
    out.put("index.html", html.as_bytes())?;
    Ok(())
}

/// The missing runs, for the details.
fn intro_html(report: &Report) -> String {
    let mut html = String::new();
    let _ = writeln!(
        html,
        "<p>Score: <b>{}</b>, {}. Region importance: the study's estimator and an additive model with {} bootstrap replicates (top-k: {}), on the runs of importance designs (subsets, fixed-plus, adaptive).</p>",
        report.options.score.as_str(),
        esc(&report.options.score.meaning(report.options.window)),
        report.options.importance.bootstrap,
        report.options.importance.top_k
    );
    if report.partial {
        html.push_str("<div class=\"warn\"><b>Partial report.</b> Missing runs:<ul>");
        for e in report.experiments.iter().filter(|e| !e.missing.is_empty()) {
            let missing = e
                .missing
                .iter()
                .map(|m| format!("{} seed {} ({})", m.label, m.seed, m.reason))
                .collect::<Vec<_>>()
                .join("; ");
            let _ = write!(
                html,
                "<li>{}: {} of {} runs used; missing: {}</li>",
                esc(&e.name),
                e.runs_used,
                e.runs_planned,
                esc(&missing)
            );
        }
        html.push_str("</ul></div>");
    }
    html
}

/// The interaction test of a sweep in words.
pub fn interaction_sentence(i: &SweepInteraction) -> String {
    match (&i.test, &i.problem) {
        (Some(t), _) => format!(
            "{} objects ({}), {} shared configurations: permutation p = {} ({} permutations of the object labels within each configuration){}; {:.0} % of the region-explained variation is object-specific. The test asks {}.",
            t.objects.len(),
            t.objects.join(", "),
            t.configs_used,
            f2(t.p_value, 3),
            t.permutations,
            t.f.map_or(String::new(), |f| format!(", F = {f:.2}")),
            t.object_specific_share * 100.0,
            t.tests
        ),
        (None, Some(p)) => format!("not tested: {p}"),
        _ => "not tested".into(),
    }
}

/// One experiment's section: its configurations, coverage, importance with heat maps,
/// learning curves and the images made elsewhere.
fn write_experiment(out: &mut Output<'_>, e: &ExperimentReport, extra: &[ExtraImage]) -> Result<(), String> {
    let slug = slug(&e.name);
    let _ = writeln!(
        out.html,
        "<h3 id=\"exp-{}\">{} (object: {})</h3><p>{} of {} runs used. {}{}</p>",
        page::anchor(&e.name),
        esc(&e.name),
        esc(&e.object),
        e.runs_used,
        e.runs_planned,
        esc(&touch_sentence(e.touch.as_deref())),
        if e.notes.is_empty() {
            String::new()
        } else {
            format!(" <a href=\"#details-{}\">Notes on these numbers</a>.", page::anchor(&e.name))
        }
    );
    out.html.push_str(&configs_table(e).to_html());
    if let Some(t) = &e.speed_target {
        let _ = writeln!(
            out.html,
            "<p>Speed-up: B1's mean smoothed curve starts at {:.2} and ends at {:.2} (mean of its last {:.0} %); the target, {:.0} % of that rise, is {:.2}, which B1 reaches at epoch {} of {}. A configuration's speed-up is B1's epochs to the target over its own (&gt; N: never within its N epochs, so the speed-up is below B1's epochs over N); the interval is a percentile bootstrap (see each configuration's interval method in report.json).</p>",
            t.start,
            t.end,
            curve::TAIL_SHARE * 100.0,
            t.share * 100.0,
            t.level,
            t.baseline_epochs,
            t.epochs
        );
    }
    if let Some(imp) = &e.importance {
        write_importance(out, e, imp, &slug)?;
    }
    write_selection(out, e, &slug)?;
    if !e.curves.is_empty() {
        let lines: Vec<CurveLine> = e
            .curves
            .iter()
            .map(|c| CurveLine { label: c.label.clone(), seeds: c.seeds, mean: c.mean.clone(), band: c.band.clone() })
            .collect();
        let plot = CurvePlot {
            title: format!("{}: learning curves", e.name),
            y_label: format!("consecutive successes (moving average of {} epochs)", out.window),
            band_meaning: "Lines: the mean over seeds of each run's smoothed curve; bands: its 95 % t-interval over seeds, epoch by epoch (none with one seed).".into(),
            lines,
        };
        out.figure(&format!("curves_{slug}"), &plots::curves(&plot), "Learning curves: the mean over seeds with a 95 % band; B1 (no touch) and B2 (fingertips) are always drawn where they finished.")?;
    }
    for x in extra.iter().filter(|x| x.experiment == e.name) {
        match hand_figure(out, x) {
            Ok(html) => {
                out.html.push_str(&html);
                if x.lead {
                    out.lead.retain(|(n, _)| *n != e.name);
                    out.lead.push((e.name.clone(), html));
                }
            }
            Err(err) => {
                let _ = write!(out.html, "<p class=\"note\">{}: {}</p>", esc(&x.caption), esc(&err));
            }
        }
    }
    Ok(())
}

/// A rendered hand (`x.path`, with where its regions are in `x.path` + `.json`) with its labels
/// and colour bar, written as `x.name.svg` and `x.name.png`; returns its HTML for the page. A
/// render of a run's forces names, in its caption, the episodes it averages.
fn hand_figure(out: &mut Output<'_>, x: &ExtraImage) -> Result<String, String> {
    let png = std::fs::read(&x.path).map_err(|e| e.to_string())?;
    let side_path = PathBuf::from(format!("{}.json", x.path.display()));
    let side: serde_json::Value =
        std::fs::read_to_string(&side_path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
    let caption = match (side["steps"].as_u64(), side["episodes"].as_array()) {
        (Some(steps), Some(files)) if !files.is_empty() => {
            let names: Vec<&str> = files.iter().filter_map(|f| f.as_str()).collect();
            format!(
                "{}, over the {steps} steps of its {} recorded evaluation episode{} ({})",
                x.caption,
                names.len(),
                if names.len() == 1 { "" } else { "s" },
                names.join(", ")
            )
        }
        _ => x.caption.clone(),
    };
    let size = side["size"]
        .as_array()
        .map(|v| (v[0].as_u64().unwrap_or(0) as u32, v[1].as_u64().unwrap_or(0) as u32))
        .filter(|s| s.0 > 0 && s.1 > 0);
    let Some(size) = size else {
        return Ok(page::figure(&page::png_img(&png, &caption), &caption));
    };
    let range =
        side["range"].as_array().map_or((0.0, 1.0), |r| (r[0].as_f64().unwrap_or(0.0), r[1].as_f64().unwrap_or(1.0)));
    let on_scale = |v: f64| range.0 + v * (range.1 - range.0);
    let labels = regions::names()
        .filter_map(|n| {
            let at = side["regions"][n].as_array()?;
            let value = side["values"][n].as_f64().map(on_scale);
            let ci = x.intervals.get(n).map(|&(lo, hi)| (on_scale(lo), on_scale(hi)));
            Some(plots::HandLabel { name: n.to_string(), at: (at[0].as_f64()?, at[1].as_f64()?), value, ci })
        })
        .collect();
    let fig = plots::HandImage {
        title: caption.clone(),
        scale: side["scale"].as_str().unwrap_or(&x.scale).to_string(),
        with_bar: true,
        range,
        png,
        size,
        labels,
    };
    match plots::hand_image(&fig) {
        Ok((svg, png)) => {
            out.put(&format!("{}.svg", x.name), svg.as_bytes())?;
            out.put(&format!("{}.png", x.name), &png)?;
            let width = f64::from(size.0) / f64::from(plots::PNG_SCALE) + 40.0;
            Ok(page::figure(&page::png_img_at(&png, &caption, width.max(plots::HAND_FIGURE_WIDTH)), &caption))
        }
        Err(e) => {
            out.problems.push(format!("{caption}: labels not added ({e})"));
            Ok(page::figure(&page::png_img(&fig.png, &caption), &caption))
        }
    }
}

/// Greedy selection and the Pareto front ([`crate::adaptive::greedy_front`]): the best set of
/// every size the additive model predicts, fitted on the configuration means, with the sizes the
/// design identifies predicted and the front of predicted score against sensor count marked.
fn write_selection(out: &mut Output<'_>, e: &ExperimentReport, slug: &str) -> Result<(), String> {
    let obs: Vec<Observation> = e
        .configs
        .iter()
        .filter_map(|c| Some(Observation { config: TactileConfig::parse_id(&c.config)?, seed: 0, score: c.score }))
        .filter(|o| !o.config.is_empty() && o.score.is_finite())
        .collect();
    let pool: Vec<usize> = (0..REGION_COUNT).collect();
    let front = crate::adaptive::greedy_front(&obs, &pool, TactileConfig::NONE);
    if front.is_empty() {
        return Ok(());
    }
    let rows = front
        .iter()
        .map(|s| {
            vec![
                s.count.to_string(),
                s.regions.join(" "),
                s.predicted.map_or_else(|| "not identified".to_string(), |v| format!("{v:.3}")),
                s.interval.map_or_else(|| "-".to_string(), |(lo, hi)| format!("[{lo:.3}, {hi:.3}]")),
                format!("{:+.3}", s.summed_effect),
                if s.on_front { "yes".to_string() } else { String::new() },
            ]
        })
        .collect();
    let t = Table {
        caption: format!(
            "{}: greedy forward selection, the best set of each size that the additive model (fitted on the {} configuration means) predicts, built region by region from the largest effect; \
             the predicted score where the configurations identify it (configurations of one size identify predictions of that size only), with a 95 % interval; \
             the summed centred effect compares sets of one size; Pareto front: no smaller set is predicted to score as high",
            e.name,
            obs.len()
        ),
        header: [
            "sensors",
            "regions, in the order added",
            "predicted score",
            "95 % interval",
            "summed effect",
            "Pareto front",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    };
    out.table(&format!("selection_{slug}"), &t)
}

/// The configurations of an experiment as a table for the page.
fn configs_table(e: &ExperimentReport) -> Table {
    Table {
        caption: "Configurations".into(),
        header: [
            "configuration",
            "runs",
            "score",
            "95 % interval",
            "epochs to B1 final",
            "share",
            "study's speed-up",
            "epochs to target",
            "speed-up [95 %]",
            "P(> B1) [95 %]",
        ]
        .map(String::from)
        .to_vec(),
        rows: e
            .configs
            .iter()
            .map(|c| {
                vec![
                    c.label.clone(),
                    c.runs.to_string(),
                    format!("{:.2}", c.score),
                    c.score_ci.map_or("-".into(), |(a, b)| format!("[{a:.2}, {b:.2}]")),
                    c.epochs_to_baseline.map_or("-".into(), |v| v.to_string()),
                    c.share_to_baseline.map_or("-".into(), |v| format!("{:.0} %", v * 100.0)),
                    c.speedup_study.map_or("-".into(), |v| format!("{v:.1}x")),
                    c.speed.as_ref().map_or("-".into(), |s| {
                        s.epochs_to_target.map_or_else(|| format!("> {}", s.epochs), |e| e.to_string())
                    }),
                    c.speed.as_ref().map_or("-".into(), Speedup::display),
                    c.improvement_over_b1.as_ref().map_or("-".into(), |i| match i.ci {
                        Some((lo, hi)) => format!("{:.2} [{lo:.2}, {hi:.2}]", i.p),
                        None => format!("{:.2} (one seed)", i.p),
                    }),
                ]
            })
            .collect(),
    }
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

/// The regions whose study value rests on one or two configurations, as `FFdis (1), ...`.
fn thin_regions(imp: &Importance) -> Vec<String> {
    let names = regions::regions();
    imp.study
        .mean_score
        .iter()
        .zip(&imp.study.configs_per_region)
        .enumerate()
        .filter(|(_, (v, n))| v.is_some() && **n < STUDY_MIN_CONFIGS)
        .map(|(i, (_, n))| format!("{} ({n})", names[i].name))
        .collect()
}

fn write_importance(out: &mut Output<'_>, e: &ExperimentReport, imp: &Importance, slug: &str) -> Result<(), String> {
    let (study_ok, additive_ok) = pictures_supported(imp);
    let thin = thin_regions(imp);
    if !thin.is_empty() {
        let _ = writeln!(
            out.html,
            "<div class=\"warn\">The study's estimator: {} of the regions with a value rest on one or two configurations each ({}): their values are one or two runs' scores, not a region's importance{}.</div>",
            thin.len(),
            esc(&thin.join(", ")),
            if study_ok { "" } else { ", so the study's estimator is not drawn on the hand" }
        );
    }
    if !additive_ok {
        let _ = writeln!(
            out.html,
            "<p class=\"note\">The additive model estimates no region's effect with this design ({} configurations with touch): no heat map or ranking of it is drawn, and no statistic of it is given.</p>",
            imp.additive.configs_used
        );
    }
    let range_ci =
        imp.study.range_ci.map_or(String::new(), |(lo, hi)| format!(" (bootstrap 95 % interval [{lo:.1}, {hi:.1}])"));
    let range_p = imp.study.range_p_value.map_or(String::new(), |p| {
        format!(
            "; permutation p = {p:.3} against no region mattering (noise alone gives a median range of {} %)",
            f2(imp.study.range_null_median, 1)
        )
    });
    let a = &imp.additive;
    let pairs = match &a.family {
        Some(f) => format!(
            "{} of {} pairs of regions different at a family-wise {:.0} % level ({})",
            a.pairs.iter().filter(|p| p.different).count(),
            f.pairs,
            f.level * 100.0,
            f.method
        ),
        None => format!("pairs of regions not compared: {}", a.intervals),
    };
    let study_line = if study_ok {
        format!("Study's estimator: range {} % of the minimum{range_ci}{range_p}. ", f2(imp.study.range_pct_of_min, 1))
    } else {
        String::new()
    };
    let fit = if a.residual_df > 0 && a.residual_sd.is_finite() {
        format!(", R² {:.2}, residual sd {:.3}", a.r_squared, a.residual_sd)
    } else {
        ": saturated (no residual to estimate noise from)".to_string()
    };
    if additive_ok || study_ok {
        let _ = writeln!(
            out.html,
            "<p>{study_line}Additive model: {} runs, {} configurations, design rank {} ({} residual degrees of freedom), {} of 19 regions estimable{fit}; {}.</p>",
            a.runs_used,
            a.configs_used,
            a.parameters,
            a.residual_df,
            a.estimable,
            esc(&pairs)
        );
    }
    let mut ranked: Vec<&importance::RegionEstimate> = a.regions.iter().filter(|r| r.rank.is_some()).collect();
    ranked.sort_by_key(|r| r.rank);
    let ranks = |r: &importance::RegionEstimate| {
        r.rank_set.map_or("-".into(), |(lo, hi)| if lo == hi { lo.to_string() } else { format!("{lo} to {hi}") })
    };
    let mut rows: Vec<Vec<String>> = ranked
        .into_iter()
        .map(|r| {
            vec![
                r.rank.map_or("-".into(), |v| v.to_string()),
                r.region.clone(),
                f2(r.effect, 3),
                r.ci.map_or("-".into(), |(a, b)| format!("[{a:.3}, {b:.3}]")),
                ranks(r),
                f2(r.p_top_k, 2),
            ]
        })
        .collect();
    rows.extend(a.regions.iter().filter(|r| r.rank.is_none()).map(|r| {
        vec![
            "-".into(),
            r.region.clone(),
            "not estimable".into(),
            r.not_estimable.clone().unwrap_or_default(),
            "-".into(),
            "-".into(),
        ]
    }));
    let ranking = Table {
        caption: format!(
            "Additive model per region: centred effect on the score with its bootstrap-t 95 % interval; plausible ranks: the ranks the family-wise pair comparisons leave open (95 %, simultaneous); top-{} frequency: the share of bootstrap replicates in which the region is among the top {} (a bootstrap frequency, not a posterior probability)",
            a.top_k, a.top_k
        ),
        header: ["rank", "region", "effect", "95 % interval", "plausible ranks", "top-k frequency"]
            .map(String::from)
            .to_vec(),
        rows,
    };
    out.html.push_str("<div class=\"figs\">");
    for (additive, tag, title) in [(false, "study", "the study's estimator"), (true, "additive", "the additive model")]
    {
        if (additive && !additive_ok) || (!additive && !study_ok) {
            continue;
        }
        let (interval, scale) = if additive {
            (
                "Under each region: its 95 % bootstrap percentile interval on the same scale.",
                "normalised effect: 0 = least important region, 1 = most (additive model)",
            )
        } else {
            (
                "Under each region: its 95 % bootstrap percentile interval on the same scale.",
                "normalised mean score of the configurations with the region: 0 = least, 1 = most",
            )
        };
        let map = HeatMap {
            title: format!("{}: region importance, {title}", e.name),
            scale: scale.into(),
            interval: interval.into(),
            regions: heat_regions(imp, additive),
        };
        let html = out.figure(
            &format!("heatmap_{slug}_{tag}"),
            &plots::heat_map(&map),
            &format!("Region importance on the hand, {title}; hatched grey: no value."),
        )?;
        if additive == imp.additive.identified || !out.lead.iter().any(|(n, _)| *n == e.name) {
            out.lead.retain(|(n, _)| *n != e.name);
            out.lead.push((e.name.clone(), html));
        }
    }
    let rank = RankPlot {
        title: format!("{}: regions ranked (additive model)", e.name),
        x_label: "centred effect on the score (consecutive successes)".into(),
        footnote: format!(
            "Points: centred effects; bars: bootstrap-t 95 % intervals; plausible ranks: simultaneous 95 % set from the family-wise pair comparisons; top-{}: bootstrap frequency.",
            imp.additive.top_k
        ),
        top_k: imp.additive.top_k,
        rows: imp
            .additive
            .regions
            .iter()
            .map(|r| RankRow {
                name: r.region.clone(),
                effect: r.effect.filter(|_| r.estimable),
                ci: r.ci,
                rank_set: r.rank_set,
                p_top_k: r.p_top_k,
                note: r.not_estimable.clone(),
            })
            .collect(),
    };
    if additive_ok {
        out.figure(
            &format!("ranking_{slug}"),
            &plots::ranking(&rank),
            "Regions ranked by the additive model's effect, with intervals and plausible ranks.",
        )?;
    }
    out.html.push_str("</div>");
    if additive_ok {
        out.html.push_str(&ranking.to_html());
    }
    Ok(())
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

    #[test]
    fn a_table_as_booktabs_latex_escapes_its_cells() {
        let t = Table {
            caption: "Table II: 18.4 % of the min".into(),
            header: vec!["region".into(), "B2_score".into()],
            rows: vec![vec!["THdis & co".into(), "1.00 [0.9, 1.1]".into()]],
        };
        let tex = t.to_latex();
        assert!(
            tex.contains("\\begin{tabular}{lr}")
                && tex.contains("\\toprule")
                && tex.contains("\\midrule")
                && tex.contains("\\bottomrule"),
            "{tex}"
        );
        assert!(
            tex.contains("region & B2\\_score \\\\") && tex.contains("THdis \\& co & 1.00 [0.9, 1.1] \\\\"),
            "{tex}"
        );
        assert!(tex.contains("\\caption{Table II: 18.4 \\% of the min}"), "{tex}");
    }
}
