//! The report's model: every number the analysis finds, as serialisable types (what `report.json`
//! holds). The analysis (`analyse`, `headline`, `regimes`) fills it; the writing (`write`, `page`,
//! `table`) renders it. Nothing here computes more than a lookup.

use crate::claims::{Improvement, Interaction, Speedup, Target};
use crate::curve::{self, CurveFlag, ScoreKind};
use crate::importance::{ConfigScore, Importance, ImportanceOptions};
use crate::sweep::Role;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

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

/// A table cell: `v` with `digits` decimals, `-` for none.
pub(crate) fn f2(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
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
    /// The speed-up to 80 % of B1's rise ([`crate::claims`]): B1's epochs to the target over this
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
    /// The plan's `[[sensing]]` model of these runs (`None` in plans without them).
    pub sensing: Option<crate::sweep::SensingCell>,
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
    pub headlines: Vec<Headline>,
    /// Per sweep with `[[regime]]` tables: each configuration's gain over B1 in every regime and
    /// whether it changes along them ([`super::regimes`]).
    pub regimes: Vec<TouchAcrossRegimes>,
    /// Per sweep with `[[sensing]]` tables: the models compared ([`super::sensing`]).
    pub sensing: Vec<SensingComparison>,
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

/// Per experiment, whether its runs without touch are another experiment's too, and counted
/// there: a sweep with sensing models has them in every model's experiment, counted with the first
/// of its sweep and object.
pub fn untouched_counted_elsewhere(es: &[ExperimentReport]) -> Vec<bool> {
    let mut seen: Vec<(&str, &str)> = Vec::new();
    es.iter()
        .map(|e| {
            let key = (e.sweep.as_str(), e.object.as_str());
            let elsewhere = e.sensing.is_some() && seen.contains(&key);
            if e.sensing.is_some() && !elsewhere {
                seen.push(key);
            }
            elsewhere
        })
        .collect()
}

/// How far a sweep has got.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Progress {
    /// Runs in the plan.
    pub planned: usize,
    /// Finished runs used by the analysis.
    pub used: usize,
    /// Running now.
    pub running: usize,
    /// Waiting to run.
    pub waiting: usize,
    /// Failed, damaged or finished without usable metrics.
    pub failed: usize,
}

impl Progress {
    /// Counts of one experiment, from its missing runs' states.
    pub fn of(e: &ExperimentReport) -> Progress {
        Progress::counted(e, false)
    }

    /// The counts, without the runs of configurations without touch when `untouched_elsewhere`
    /// (a sensing model's experiment after the first: its B1 runs are the first one's).
    fn counted(e: &ExperimentReport, untouched_elsewhere: bool) -> Progress {
        let untouched: Vec<&ConfigSummary> =
            if untouched_elsewhere { e.configs.iter().filter(|c| c.regions.is_empty()).collect() } else { Vec::new() };
        let skip = |label: &str| untouched.iter().any(|c| c.label == label);
        let missing: Vec<&MissingRun> = e.missing.iter().filter(|m| !skip(&m.label)).collect();
        let used_skipped: usize = untouched.iter().map(|c| c.runs).sum();
        let missing_skipped = e.missing.len() - missing.len();
        let mut p = Progress {
            planned: e.runs_planned.saturating_sub(used_skipped + missing_skipped),
            used: e.runs_used.saturating_sub(used_skipped),
            ..Progress::default()
        };
        for m in missing {
            match m.status.as_str() {
                "running" => p.running += 1,
                "pending" | "queued" | "waiting" => p.waiting += 1,
                _ => p.failed += 1,
            }
        }
        p
    }

    /// The sum over experiments, each run once (the runs without touch of a sweep with sensing
    /// models are in every model's experiment, and counted with the first).
    pub fn total(es: &[ExperimentReport]) -> Progress {
        es.iter().zip(untouched_counted_elsewhere(es)).map(|(e, elsewhere)| Progress::counted(e, elsewhere)).fold(
            Progress::default(),
            |a, b| Progress {
                planned: a.planned + b.planned,
                used: a.used + b.used,
                running: a.running + b.running,
                waiting: a.waiting + b.waiting,
                failed: a.failed + b.failed,
            },
        )
    }

    /// Whether runs are still to come (running or waiting).
    pub fn in_progress(&self) -> bool {
        self.running + self.waiting > 0
    }

    /// `52 of 52 runs done`, `30 of 52 runs done, 2 running, 20 waiting, 0 failed`.
    pub fn sentence(&self) -> String {
        let mut s = format!("{} of {} runs done", self.used, self.planned);
        if self.in_progress() || self.failed > 0 {
            s += &format!(", {} running, {} waiting, {} failed or unusable", self.running, self.waiting, self.failed);
        }
        s
    }
}

/// B2 (the fingertips) against B1 (no touch).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TouchEffect {
    /// B2's mean score minus B1's.
    pub difference: f64,
    /// 95 % interval over seeds: paired by seed where B1 and B2 share two or more seeds (a
    /// t-interval of the per-seed differences), else Welch's (two or more seeds of each).
    pub ci: Option<(f64, f64)>,
    /// Seeds of B1 and B2.
    pub seeds: (usize, usize),
    /// The seeds the difference is paired over (empty: unpaired).
    pub paired_seeds: Vec<u64>,
    /// Whether the interval excludes 0.
    pub significant: bool,
    /// In words.
    pub sentence: String,
}

/// The headline of one experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Headline {
    /// Experiment.
    pub experiment: String,
    /// Runs done and to come.
    pub progress: Progress,
    /// B2 against B1 on the score.
    pub touch: Option<TouchEffect>,
    /// B2's convergence speed-up over B1, in words.
    pub speedup: String,
    /// The best regions (additive model), in words with their plausible ranks.
    pub regions: String,
    /// Whether any two regions differ at the family-wise level.
    pub regions_significant: bool,
}

/// Mean over seeds with its 95 % t-interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Level {
    /// Mean.
    pub mean: f64,
    /// 95 % t-interval (two or more seeds).
    pub ci: Option<(f64, f64)>,
    /// Seeds.
    pub seeds: usize,
    /// Standard deviation over seeds.
    pub sd: f64,
}

/// One regime's row: B1, the configuration, the gain paired by seed and unpaired.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegimeGain {
    /// Regime label.
    pub regime: String,
    /// B1's score.
    pub b1: Level,
    /// The configuration's score.
    pub config: Level,
    /// The gain paired by seed (the seeds both finished): mean of `d_s` with its t-interval.
    pub paired: Option<Level>,
    /// The seeds paired.
    pub paired_seeds: Vec<u64>,
    /// The unpaired difference of the means with its 95 % Welch interval.
    pub welch: Option<(f64, (f64, f64))>,
    /// Correlation of the two configurations' scores over the paired seeds (what pairing buys:
    /// the paired variance is `var(a) + var(b) - 2 cov(a, b)`).
    pub seed_correlation: Option<f64>,
    /// The probability that a run of the configuration scores above a run of B1.
    pub improvement: Option<Improvement>,
    /// The convergence speed-up over B1 with its interval.
    pub speedup: Option<Speedup>,
}

/// A permutation test's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Permuted {
    /// The statistic.
    pub statistic: f64,
    /// Share of permutations with a statistic at least as extreme (counting the observed one).
    pub p_value: f64,
    /// Permutations drawn.
    pub permutations: usize,
}

/// The change of the gain along the regimes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trend {
    /// Least-squares slope of the paired gains on the regime's position: change per step.
    pub slope: f64,
    /// Its 95 % t-interval.
    pub ci: Option<(f64, f64)>,
    /// Two-sided permutation test of the slope.
    pub test: Permuted,
}

/// One configuration's gain over B1 across the regimes of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TouchAcrossRegimes {
    /// Sweep.
    pub sweep: String,
    /// Object.
    pub object: String,
    /// The configuration's label (B2, ...).
    pub label: String,
    /// Its id.
    pub config: String,
    /// Per regime, in plan order.
    pub rows: Vec<RegimeGain>,
    /// The gain's change per step along the regimes (`None` with fewer than three paired gains).
    pub trend: Option<Trend>,
    /// Whether the gain differs between regimes at all.
    pub heterogeneity: Option<Permuted>,
    /// The answer in words.
    pub sentence: String,
}

/// One sensing model's row of a configuration: its score and gain over B1 (paired by seed, as in
/// [`RegimeGain`], whose `regime` is the model's label), what it costs, and its paired difference
/// to the reference model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensingRow {
    /// The model's label.
    pub model: String,
    /// Its encoding (`None` when the plan copy cannot be read).
    pub encoding: Option<String>,
    /// The configuration's sensor cost under it (`None` without costs in the plan).
    pub cost: Option<f64>,
    /// Score, B1 and the gain over B1.
    pub gain: RegimeGain,
    /// This model's score minus the reference model's, paired by seed (`None` for the reference).
    pub vs_reference: Option<Level>,
    /// Whether the interval of `vs_reference` lies above minus the tolerance (the reference: true).
    pub within_tolerance: Option<bool>,
}

/// One configuration with touch under every sensing model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensingConfig {
    /// Label.
    pub label: String,
    /// Configuration id.
    pub config: String,
    /// Per model, in plan order.
    pub rows: Vec<SensingRow>,
    /// The cheapest model within the tolerance of the reference (`None`: no costs, or none).
    pub cheapest: Option<String>,
}

/// A point of the cost-score plane.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParetoPoint {
    /// Configuration label.
    pub label: String,
    /// Sensing model (`None`: the configuration without touch, cost 0).
    pub model: Option<String>,
    /// Sensor cost.
    pub cost: f64,
    /// Score over seeds.
    pub score: Level,
    /// No other point costs at most as much and scores more on the mean.
    pub on_front: bool,
}

/// How well one model's ranking of regions agrees with the reference model's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RankAgreement {
    /// The model.
    pub model: String,
    /// Kendall's tau-b of the centred region effects under both, over the regions both identify.
    pub tau: f64,
    /// 95 % percentile interval over bootstrap resamples of the seeds.
    pub ci: Option<(f64, f64)>,
    /// Regions compared.
    pub regions: usize,
    /// Bootstrap resamples where tau was defined.
    pub resamples: usize,
}

/// A model's label, a region's centred effect under it and the interval of its difference to the
/// reference's (`None` for the reference).
pub type ModelEffect = (String, f64, Option<(f64, f64)>);

/// One region's centred effect under every model and the cheapest model within the tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionEncoding {
    /// Region name.
    pub region: String,
    /// Per model: its label, the effect and the bootstrap interval of its difference to the
    /// reference's effect (`None` for the reference).
    pub effects: Vec<ModelEffect>,
    /// The cheapest model whose difference interval lies above minus the tolerance.
    pub cheapest: Option<String>,
}

/// The region x sensing-model interaction: an F statistic of the run-level additive model with a
/// region effect per model against one with shared region effects and a shift per model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EncodingInteraction {
    /// F statistic (the drop in residual sum of squares per interaction degree of freedom, over
    /// the residual mean square).
    pub f: f64,
    /// Interaction degrees of freedom.
    pub df: usize,
    /// Residual degrees of freedom of the larger model.
    pub df_residual: usize,
    /// Freedman-Lane permutation p-value.
    pub test: Permuted,
}

/// Does the ranking of regions depend on the sensing model?
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensingRanking {
    /// Per model other than the reference.
    pub agreement: Vec<RankAgreement>,
    /// The interaction test.
    pub interaction: Option<EncodingInteraction>,
    /// Why the test could not be computed.
    pub interaction_problem: Option<String>,
    /// Per region both identify.
    pub regions: Vec<RegionEncoding>,
}

/// The sensing models of one sweep and object compared ([`super::sensing`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensingComparison {
    /// Sweep.
    pub sweep: String,
    /// Object.
    pub object: String,
    /// Models in plan order.
    pub models: Vec<String>,
    /// The reference model (`wrench6`, the study's sensor, where the plan has it; else the first).
    pub reference: String,
    /// The tolerance in score units: this share of the reference's mean score over its
    /// configurations with touch.
    pub tolerance: f64,
    /// The share it is.
    pub tolerance_share: f64,
    /// Per configuration with touch.
    pub configs: Vec<SensingConfig>,
    /// The cost-score plane (only with costs on every model), cheapest first.
    pub pareto: Vec<ParetoPoint>,
    /// The ranking question (`None` when the design identifies fewer than two region effects).
    pub ranking: Option<SensingRanking>,
    /// Why `ranking` is `None`.
    pub ranking_problem: Option<String>,
    /// The answer in a few sentences.
    pub sentence: String,
}
