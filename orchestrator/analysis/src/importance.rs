//! Region importance from run scores: the study's estimator (mean score of the configurations
//! that contain a region, normalised 0 to 1) with a bootstrap interval and a permutation test of
//! its range, and the additive model ([`crate::model`]) with studentized bootstrap intervals,
//! family-wise pair comparisons and plausible rank sets ([`crate::inference`]).
//!
//! The additive model is `score = mu + sum_r beta_r x_r + noise`. When every configuration has
//! the same number of regions (the study's designs) `mu` and the mean of the `beta` cannot be
//! told apart, so effects are reported centred: `beta_r - mean(beta)` over the regions that
//! vary. A region present in every configuration (the fixed ones of `fixed-plus`), in none, or
//! that the design cannot separate from others (aliased) is not estimable and is reported as
//! such, with the reason.

use crate::inference::{self, FamilyWise, PairComparison, Replicates};
use crate::model::{Groups, Model, RegionStatus, VarianceComponents};
use crate::stats;
use serde::Serialize;
use tactile_core::TactileConfig;
use tactile_core::regions::{self, REGION_COUNT};
use tactile_core::rng::SplitMix64;

/// One run's score.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Its configuration.
    pub config: TactileConfig,
    /// Its seed.
    pub seed: u64,
    /// Its score.
    pub score: f64,
}

/// Options of the importance analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImportanceOptions {
    /// Bootstrap replicates (0: point estimates only); also the permutations of the range test.
    pub bootstrap: usize,
    /// The `k` of the top-k frequency.
    pub top_k: usize,
    /// Seed of the bootstrap and the permutations.
    pub seed: u64,
    /// Confidence level of the intervals, the pair comparisons and the rank sets.
    pub level: f64,
}

impl Default for ImportanceOptions {
    fn default() -> Self {
        ImportanceOptions { bootstrap: 1000, top_k: 5, seed: 0, level: 0.95 }
    }
}

/// The study's estimator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyImportance {
    /// Mean score of the configurations containing each region (catalog order); `None` where a
    /// region is in no configuration or in all of them.
    pub mean_score: Vec<Option<f64>>,
    /// The same, normalised: worst region 0, best 1.
    pub normalised: Vec<Option<f64>>,
    /// Bootstrap percentile interval of the normalised value.
    pub normalised_ci: Vec<Option<(f64, f64)>>,
    /// Configurations containing each region.
    pub configs_per_region: Vec<usize>,
    /// (max - min) / min of the mean scores, in per cent (the study: 18.4 %).
    pub range_pct_of_min: Option<f64>,
    /// Bootstrap percentile interval of the range (of what the estimator shows: noise widens a
    /// range, so read it with the permutation test).
    pub range_ci: Option<(f64, f64)>,
    /// Permutation p-value of the range: the share of random reassignments of the
    /// configurations' scores to the configurations (no region matters) whose range is at least
    /// as large.
    pub range_p_value: Option<f64>,
    /// The median range of those reassignments: what noise alone shows.
    pub range_null_median: Option<f64>,
    /// Reassignments drawn.
    pub permutations: usize,
    /// Distinct configurations used.
    pub configs_used: usize,
    /// Runs used.
    pub runs_used: usize,
}

/// One region in the additive model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionEstimate {
    /// Region name.
    pub region: String,
    /// Whether the design can estimate its centred effect.
    pub estimable: bool,
    /// Why not, when it is not.
    pub not_estimable: Option<String>,
    /// The regions it is aliased with (the design cannot separate them).
    pub aliased_with: Vec<String>,
    /// Centred effect on the score.
    pub effect: Option<f64>,
    /// Its standard error.
    pub se: Option<f64>,
    /// Bootstrap-t interval of the effect at the options' level.
    pub ci: Option<(f64, f64)>,
    /// Effect normalised like the study's (worst 0, best 1).
    pub normalised: Option<f64>,
    /// Bootstrap percentile interval of the normalised effect.
    pub normalised_ci: Option<(f64, f64)>,
    /// Top-k frequency: the share of bootstrap replicates in which the region is among the top
    /// k (a bootstrap frequency, not a posterior probability).
    pub p_top_k: Option<f64>,
    /// 1-based rank by effect (1 = best).
    pub rank: Option<usize>,
    /// The ranks the family-wise pair comparisons leave plausible, best and worst.
    pub rank_set: Option<(usize, usize)>,
}

/// The additive model's estimates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdditiveImportance {
    /// Per region, catalog order.
    pub regions: Vec<RegionEstimate>,
    /// Mean score of the runs used (the effects are deviations around it, per region).
    pub fitted_mean: f64,
    /// Residual standard deviation of a configuration's mean around the fit.
    pub residual_sd: f64,
    /// Share of the run-to-run variance the model explains.
    pub r_squared: f64,
    /// Runs used.
    pub runs_used: usize,
    /// Distinct configurations used.
    pub configs_used: usize,
    /// The design's rank (the intercept included): the parameters the data identify.
    pub parameters: usize,
    /// Distinct configurations less the rank.
    pub residual_df: usize,
    /// Regions whose centred effect is estimable.
    pub estimable: usize,
    /// Every region that varies is estimable.
    pub identified: bool,
    /// Seed-to-seed and configuration-to-configuration variance behind the weights.
    pub variance: VarianceComponents,
    /// Bootstrap replicates.
    pub bootstrap: usize,
    /// The k of `p_top_k`.
    pub top_k: usize,
    /// How the intervals were made, or why there are none.
    pub intervals: String,
    /// The family-wise comparison of every pair (none without intervals).
    pub family: Option<FamilyWise>,
    /// Every pair of estimable regions, ranking order.
    pub pairs: Vec<PairComparison>,
    /// Neighbours in the ranking not found different (family-wise).
    pub not_significant_adjacent: Vec<(String, String)>,
    /// Every pair not found different (family-wise).
    pub not_significant_pairs: Vec<(String, String)>,
    /// What limits the analysis, in words.
    pub warnings: Vec<String>,
}

/// Both estimators on the same runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Importance {
    /// The study's estimator.
    pub study: StudyImportance,
    /// The additive model.
    pub additive: AdditiveImportance,
}

/// A configuration's score over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfigScore {
    /// Canonical id.
    pub config: String,
    /// Region names.
    pub regions: Vec<String>,
    /// Runs (seeds).
    pub runs: usize,
    /// Mean score.
    pub mean: f64,
    /// 95 % t-interval over seeds (`None` with one seed).
    pub ci: Option<(f64, f64)>,
    /// The additive model's prediction for it, where estimable and the model is not saturated
    /// (a saturated model only repeats the mean).
    pub predicted: Option<f64>,
}

fn groups(obs: &[Observation]) -> Groups {
    Groups::of(obs.iter().map(|o| (o.config, o.seed, o.score)))
}

/// Region means of the study's estimator from configuration means: NaN for regions in no or
/// every configuration.
pub(crate) fn study_means(configs: &[TactileConfig], means: &[f64]) -> [f64; REGION_COUNT] {
    std::array::from_fn(|r| {
        let (mut s, mut n) = (0.0, 0);
        for (c, m) in configs.iter().zip(means) {
            if c.contains(r) {
                s += m;
                n += 1;
            }
        }
        if n > 0 && n < configs.len() { s / n as f64 } else { f64::NAN }
    })
}

/// Min-max normalisation of the finite values (NaN stays NaN).
pub(crate) fn normalise(values: &[f64; REGION_COUNT]) -> [f64; REGION_COUNT] {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    std::array::from_fn(|r| {
        let v = values[r];
        if !v.is_finite() {
            f64::NAN
        } else if hi > lo {
            (v - lo) / (hi - lo)
        } else {
            0.5
        }
    })
}

/// `(max - min) / min` in per cent, where there are two values and the minimum is positive.
pub(crate) fn range_pct(values: &[f64; REGION_COUNT]) -> Option<f64> {
    let present: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = present.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    (present.len() >= 2 && lo > 0.0).then(|| (hi - lo) / lo * 100.0)
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The study's estimator on its own (no intervals): mean score of the configurations containing
/// each region (a configuration's score is the mean over its seeds), normalised 0 to 1.
pub fn study_estimator(obs: &[Observation]) -> StudyImportance {
    let g = groups(obs);
    let m = study_means(&g.configs, &g.means());
    StudyImportance {
        mean_score: m.iter().map(|v| finite(*v)).collect(),
        normalised: normalise(&m).iter().map(|v| finite(*v)).collect(),
        normalised_ci: vec![None; REGION_COUNT],
        configs_per_region: (0..REGION_COUNT).map(|r| g.configs.iter().filter(|c| c.contains(r)).count()).collect(),
        range_pct_of_min: range_pct(&m),
        range_ci: None,
        range_p_value: None,
        range_null_median: None,
        permutations: 0,
        configs_used: g.configs.len(),
        runs_used: obs.len(),
    }
}

/// The study's estimator with the bootstrap's intervals and the range's permutation test:
/// configuration means reassigned at random to the region sets, `count` times.
fn study_with_intervals(
    obs: &[Observation],
    g: &Groups,
    reps: Option<&Replicates>,
    opts: &ImportanceOptions,
) -> StudyImportance {
    let mut study = study_estimator(obs);
    if let Some(reps) = reps {
        let norm: Vec<[f64; REGION_COUNT]> = reps.kept.iter().map(normalise).collect();
        for r in 0..REGION_COUNT {
            if study.normalised[r].is_some() {
                study.normalised_ci[r] = Replicates::percentile(&norm, r, opts.level);
            }
        }
        let ranges: Vec<f64> = reps.kept.iter().map(|m| range_pct(m).unwrap_or(f64::NAN)).collect();
        study.range_ci = stats::quantile(&ranges, (1.0 - opts.level) / 2.0)
            .zip(stats::quantile(&ranges, 1.0 - (1.0 - opts.level) / 2.0));
    }
    if let Some(observed) = study.range_pct_of_min
        && opts.bootstrap > 0
        && g.configs.len() >= 3
    {
        let mut rng = SplitMix64::new(opts.seed ^ 0x7065_726d);
        let mut means = g.means();
        let null: Vec<f64> = (0..opts.bootstrap)
            .map(|_| {
                rng.shuffle(&mut means);
                range_pct(&study_means(&g.configs, &means)).unwrap_or(f64::NAN)
            })
            .collect();
        let at_least = null.iter().filter(|v| **v >= observed).count();
        study.range_p_value = Some((1 + at_least) as f64 / (1 + null.len()) as f64);
        study.range_null_median = stats::quantile(&null, 0.5);
        study.permutations = null.len();
    }
    study
}

/// Point estimates of the additive model only (centred effects, NaN where not estimable), for
/// simulations where the bootstrap is not needed; `None` when nothing is estimable.
pub fn additive_effects(obs: &[Observation]) -> Option<[f64; REGION_COUNT]> {
    let model = Model::fit(&groups(obs));
    let e = model.effects(&model.coef);
    e.iter().any(|v| v.is_finite()).then_some(e)
}

/// Mean of the runs, and the share of their variance the model's fitted means explain.
fn goodness(obs: &[Observation], model: &Model) -> (f64, f64) {
    let fitted = model.fitted(&model.coef);
    let all: Vec<f64> = obs.iter().map(|o| o.score).collect();
    let grand = stats::mean(&all);
    let (mut ss_res, mut ss_tot) = (0.0, 0.0);
    for o in obs {
        let f = model.configs.binary_search(&o.config).map_or(grand, |i| fitted[i]);
        ss_res += (o.score - f).powi(2);
        ss_tot += (o.score - grand).powi(2);
    }
    (grand, if ss_tot > 0.0 { 1.0 - ss_res / ss_tot } else { 0.0 })
}

/// What limits the additive model, in words: nothing estimable, aliased regions, no intervals.
fn warnings(model: &Model, no_intervals: Option<&str>) -> Vec<String> {
    let mut out = Vec::new();
    let names: Vec<&str> = regions::names().collect();
    let estimable = model.status.iter().filter(|s| **s == RegionStatus::Estimable).count();
    if estimable == 0 {
        out.push(format!(
            "no region effect is estimable: {} distinct configuration(s) with touch, design rank {}; every region is \
                in all of them, in none, or cannot be separated from others",
            model.configs.len(),
            model.rank()
        ));
    }
    let mut seen: Vec<usize> = Vec::new();
    for (r, s) in model.status.iter().enumerate() {
        if let RegionStatus::Aliased { with } = s
            && !seen.contains(&r)
        {
            let mut group: Vec<usize> = vec![r];
            group.extend(with.iter().filter_map(|n| regions::index_of(n)));
            seen.extend(group.iter().copied());
            let list: Vec<&str> = group.iter().map(|i| names[*i]).collect();
            out.push(format!(
                "{} cannot be separated by this design (aliased): not estimable, not split",
                list.join(", ")
            ));
        }
    }
    if let Some(why) = no_intervals
        && estimable > 0
    {
        out.push(why.to_string());
    }
    out
}

/// The additive model's estimate of every region, with the replicates' intervals.
fn region_estimates(
    model: &Model,
    reps: Option<&Replicates>,
    ranking: &[usize],
    rank_sets: &[Option<(usize, usize)>; REGION_COUNT],
    opts: &ImportanceOptions,
) -> Vec<RegionEstimate> {
    let effects = model.effects(&model.coef);
    let norm = normalise(&effects);
    let norm_reps: Option<Vec<[f64; REGION_COUNT]>> = reps.map(|r| r.effects.iter().map(normalise).collect());
    let top = reps.map(|r| r.top_k_frequency(opts.top_k));
    regions::names()
        .enumerate()
        .map(|(r, name)| {
            let ok = effects[r].is_finite();
            let aliased_with = match &model.status[r] {
                RegionStatus::Aliased { with } => with.clone(),
                _ => Vec::new(),
            };
            RegionEstimate {
                region: name.to_string(),
                estimable: ok,
                not_estimable: model.status[r].reason(),
                aliased_with,
                effect: finite(effects[r]),
                se: model.contrasts[r]
                    .as_ref()
                    .filter(|_| model.phi.is_finite())
                    .map(|c| model.phi.sqrt() * model.scale(c)),
                ci: reps.filter(|_| ok).and_then(|reps| reps.effect_interval(model, r, opts.level)),
                normalised: finite(norm[r]),
                normalised_ci: norm_reps.as_ref().filter(|_| ok).and_then(|t| Replicates::percentile(t, r, opts.level)),
                p_top_k: top.filter(|_| ok).map(|t| t[r]),
                rank: ranking.iter().position(|x| *x == r).map(|p| p + 1),
                rank_set: rank_sets[r],
            }
        })
        .collect()
}

/// Two regions by name.
type NamePair = (String, String);

/// The pairs not found different, and the neighbours in the ranking among them.
fn not_different(pairs: &[PairComparison], ranking: &[usize]) -> (Vec<NamePair>, Vec<NamePair>) {
    let names: Vec<&str> = regions::names().collect();
    let all: Vec<(String, String)> =
        pairs.iter().filter(|p| !p.different).map(|p| (p.a.clone(), p.b.clone())).collect();
    let adjacent = ranking
        .windows(2)
        .map(|w| (names[w[0]].to_string(), names[w[1]].to_string()))
        .filter(|p| all.contains(p))
        .collect();
    (all, adjacent)
}

/// Both estimators with bootstrap intervals.
pub fn importance(obs: &[Observation], opts: &ImportanceOptions) -> Result<Importance, String> {
    if obs.is_empty() {
        return Err("no scores to analyse".into());
    }
    if let Some(o) = obs.iter().find(|o| !o.score.is_finite()) {
        return Err(format!("the score of `{}` seed {} is not a finite number", o.config, o.seed));
    }
    let g = groups(obs);
    let model = Model::fit(&g);
    let reps = Replicates::draw(&model, opts.bootstrap, opts.seed, |y| study_means(&g.configs, y));
    let no_intervals = inference::why_no_intervals(&model, opts.bootstrap);
    let ranking = inference::rank_desc(&model.effects(&model.coef));
    let (pairs, family) = match &reps {
        Some(r) => {
            let (p, f) = inference::compare_pairs(&model, &ranking, opts.level, r.count(), opts.seed);
            (p, Some(f))
        }
        None => (Vec::new(), None),
    };
    let sets = if family.is_some() { inference::rank_sets(&ranking, &pairs) } else { [None; REGION_COUNT] };
    let (not_sig, not_sig_adjacent) = not_different(&pairs, &ranking);
    let (grand, r_squared) = goodness(obs, &model);
    let estimable = model.status.iter().filter(|s| **s == RegionStatus::Estimable).count();
    let intervals = match (&no_intervals, &reps) {
        (None, Some(r)) => format!(
            "studentized residual bootstrap ({} replicates, design held fixed, {} residual degrees of freedom): \
                bootstrap-t intervals of the effects, percentile intervals of the normalised values",
            r.count(),
            model.df
        ),
        (Some(why), _) => why.clone(),
        (None, None) => "no residuals to draw from".into(),
    };
    Ok(Importance {
        study: study_with_intervals(obs, &g, reps.as_ref(), opts),
        additive: AdditiveImportance {
            regions: region_estimates(&model, reps.as_ref(), &ranking, &sets, opts),
            fitted_mean: grand,
            residual_sd: model.phi.sqrt(),
            r_squared,
            runs_used: obs.len(),
            configs_used: g.configs.len(),
            parameters: model.rank(),
            residual_df: model.df,
            estimable,
            identified: estimable > 0
                && model.design.columns.iter().all(|r| model.status[*r] == RegionStatus::Estimable),
            variance: model.components,
            bootstrap: opts.bootstrap,
            top_k: opts.top_k,
            intervals,
            family,
            pairs,
            not_significant_adjacent: not_sig_adjacent,
            not_significant_pairs: not_sig,
            warnings: warnings(&model, no_intervals.as_deref()),
        },
    })
}

/// Every configuration's mean score over its seeds with a 95 % t-interval, best first.
pub fn config_scores(obs: &[Observation]) -> Vec<ConfigScore> {
    let g = groups(obs);
    // A saturated model (no residual degrees of freedom) predicts each configuration as its own
    // mean: no prediction is shown then.
    let model = (!g.configs.is_empty()).then(|| Model::fit(&g)).filter(|m| m.df > 0);
    let mut out: Vec<ConfigScore> = g
        .configs
        .iter()
        .zip(&g.scores)
        .map(|(c, s)| {
            let (mean, ci) = stats::mean_ci(s);
            ConfigScore {
                config: c.id(),
                regions: c.names().into_iter().map(str::to_string).collect(),
                runs: s.len(),
                mean,
                ci,
                predicted: model.as_ref().and_then(|m| m.predict(*c)),
            }
        })
        .collect();
    out.sort_by(|a, b| b.mean.total_cmp(&a.mean).then(a.config.cmp(&b.config)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{self, Noise};
    use tactile_core::design::{DesignConfig, generate};

    fn cfg(names: &[&str]) -> TactileConfig {
        TactileConfig::from_names(names.iter().copied()).expect("known")
    }

    fn obs(list: &[(&[&str], f64)]) -> Vec<Observation> {
        list.iter().enumerate().map(|(i, (n, s))| Observation { config: cfg(n), seed: i as u64, score: *s }).collect()
    }

    /// A hand-computed example of the study's estimator.
    #[test]
    fn study_estimator_reproduces_a_hand_computed_example() {
        // Three configurations over four regions; two seeds for the first.
        //   A = {FFdis, MFdis}: seeds 10 and 14 -> 12
        //   B = {MFdis, RFdis}: 18
        //   C = {FFdis, RFdis, LFdis}: 24
        // FFdis: (12 + 24) / 2 = 18; MFdis: (12 + 18) / 2 = 15; RFdis: (18 + 24) / 2 = 21; LFdis: 24.
        // Normalised over [15, 24]: FFdis 1/3, MFdis 0, RFdis 2/3, LFdis 1; range 9/15 = 60 %.
        let a = cfg(&["FFdis", "MFdis"]);
        let b = cfg(&["MFdis", "RFdis"]);
        let c = cfg(&["FFdis", "RFdis", "LFdis"]);
        let obs = vec![
            Observation { config: a, seed: 0, score: 10.0 },
            Observation { config: a, seed: 1, score: 14.0 },
            Observation { config: b, seed: 0, score: 18.0 },
            Observation { config: c, seed: 0, score: 24.0 },
        ];
        let s = study_estimator(&obs);
        let i = |n: &str| regions::index_of(n).expect("region");
        assert_eq!(s.mean_score[i("FFdis")], Some(18.0));
        assert_eq!(s.mean_score[i("MFdis")], Some(15.0));
        assert_eq!(s.mean_score[i("RFdis")], Some(21.0));
        assert_eq!(s.mean_score[i("LFdis")], Some(24.0));
        assert_eq!(s.mean_score[i("THdis")], None);
        assert_eq!(s.normalised[i("FFdis")], Some(1.0 / 3.0));
        assert_eq!(s.normalised[i("MFdis")], Some(0.0));
        assert_eq!(s.normalised[i("RFdis")], Some(2.0 / 3.0));
        assert_eq!(s.normalised[i("LFdis")], Some(1.0));
        assert_eq!(s.range_pct_of_min, Some(60.0));
        assert_eq!((s.configs_used, s.runs_used), (3, 4));
        assert_eq!(s.configs_per_region[i("FFdis")], 2);
    }

    /// Planted effects: the study's 5-of-19 tennis column, scaled to a range of 4.6 successes.
    fn planted() -> [f64; REGION_COUNT] {
        std::array::from_fn(|r| simulate::STUDY_SHAPE[r] * 4.6)
    }

    #[test]
    fn additive_model_recovers_the_planted_ranking() {
        let beta = planted();
        let mut rng = SplitMix64::new(7);
        let obs = simulate::sweep(
            &simulate::subsets(5, 76, 1),
            3,
            &beta,
            Noise { seed_sd: 0.3, config_sd: 0.0, ..Noise::study(0.0) },
            &mut rng,
        );
        let imp = importance(&obs, &ImportanceOptions { bootstrap: 100, top_k: 5, seed: 1, level: 0.95 }).expect("fit");
        let a = &imp.additive;
        assert_eq!(a.runs_used, 228);
        assert!(a.identified);
        assert_eq!((a.parameters, a.residual_df), (19, 76 - 19), "a constant size loses one rank");
        let mut truth: Vec<usize> = (0..REGION_COUNT).collect();
        truth.sort_by(|x, y| beta[*y].total_cmp(&beta[*x]));
        let mut est: Vec<usize> = (0..REGION_COUNT).collect();
        est.sort_by_key(|r| a.regions[*r].rank);
        // Spearman correlation of the rankings.
        let pos = |v: &[usize], r: usize| v.iter().position(|x| *x == r).unwrap_or(0) as f64;
        let d2: f64 = (0..REGION_COUNT).map(|r| (pos(&truth, r) - pos(&est, r)).powi(2)).sum();
        let rho = 1.0 - 6.0 * d2 / (19.0 * (361.0 - 1.0));
        assert!(rho > 0.95, "rho = {rho}");
        assert_eq!(est[0], truth[0], "the best region is found");
        // The best region is almost surely in the top 5, the worst almost never.
        assert!(a.regions[truth[0]].p_top_k.unwrap_or(0.0) > 0.9);
        assert!(a.regions[truth[18]].p_top_k.unwrap_or(1.0) < 0.05);
        // The best region's plausible ranks start at 1; the worst's end at 19.
        assert_eq!(a.regions[truth[0]].rank_set.map(|s| s.0), Some(1));
        assert_eq!(a.regions[truth[18]].rank_set.map(|s| s.1), Some(19));
        let f = a.family.as_ref().expect("pairs compared");
        assert!(f.any_different && f.pairs == 171 && f.critical > 2.0, "{f:?}");
        // The study's estimator ranks roughly right, too, on this easy case.
        assert!(imp.study.normalised[truth[0]].unwrap_or(0.0) > 0.7);
        assert!(imp.study.range_p_value.unwrap_or(1.0) < 0.01, "a real range is far beyond noise");
    }

    #[test]
    fn noise_free_effects_come_back_exactly_from_the_additive_model() {
        // Without noise the study's estimator still mixes in each region's partners (38
        // configurations cannot pair every two regions equally often); the additive model
        // adjusts for them and returns the planted centred effects.
        let beta = simulate::scaled(simulate::STUDY_SHAPE, 5);
        let mut rng = SplitMix64::new(0);
        let obs = simulate::sweep(
            &simulate::subsets(5, 38, 0),
            1,
            &beta,
            Noise { seed_sd: 0.0, config_sd: 0.0, ..Noise::study(0.0) },
            &mut rng,
        );
        let e = additive_effects(&obs).expect("estimable");
        let truth = simulate::centred_truth(&obs, &beta);
        assert!((0..REGION_COUNT).all(|r| (e[r] - truth[r]).abs() < 1e-9), "{e:?}\n{truth:?}");
        // An exact fit leaves nothing to draw intervals from, and says so.
        let imp = importance(&obs, &ImportanceOptions::default()).expect("fit");
        assert!(
            imp.additive.family.is_none() && imp.additive.intervals.contains("exactly"),
            "{}",
            imp.additive.intervals
        );
    }

    #[test]
    fn intervals_cover_the_true_effects_at_about_the_nominal_rate_in_the_study_setting() {
        // One seed, configuration noise, heavy tails, a tenth of the runs missing: the study's
        // setting. The full-size figure (400 sweeps) is the calibration benchmark's.
        let beta = simulate::scaled(simulate::STUDY_SHAPE, 5);
        let cov =
            simulate::effect_coverage(&simulate::subsets(5, 38, 0), 1, &beta, Noise::real(10.0, 0.1), 40, 200, 11);
        eprintln!("coverage of 95 % intervals: {:.3} ({}/{})", cov.rate(), cov.covered, cov.total);
        assert!((0.91..=0.985).contains(&cov.rate()), "{cov:?}");
    }

    #[test]
    fn without_effects_about_one_sweep_in_twenty_declares_a_pair_different() {
        // The tennis 5-of-19 design (38 configurations, one seed), no region effect at all: the
        // family-wise comparison declares some pair different in about 5 % of sweeps.
        let design = simulate::subsets(5, 38, 0);
        // The full-size figure (2000 sweeps) is the calibration benchmark's.
        let f = simulate::family_wise_error(&design, 1, Noise::study(10.0), 200, 400, 3);
        let rate = 1.0 - f.rate();
        eprintln!("sweeps declaring a pair different: {rate:.3} ({} of {})", f.total - f.covered, f.total);
        assert_eq!(f.total, 200);
        assert!((0.02..=0.09).contains(&rate), "{rate}");
    }

    #[test]
    fn regions_that_always_appear_together_are_not_estimable_and_say_with_whom() {
        // The aliasing fixture: FFdis and MFdis always together (true effects +3 and 0).
        let mut rng = SplitMix64::new(5);
        let mut configs: Vec<TactileConfig> =
            simulate::subsets(5, 38, 2).into_iter().filter(|c| c.contains(0) == c.contains(4)).collect();
        configs.truncate(30);
        let mut beta = [0.0; REGION_COUNT];
        beta[0] = 3.0;
        let obs = simulate::sweep(&configs, 1, &beta, Noise::study(5.0), &mut rng);
        let imp = importance(&obs, &ImportanceOptions { bootstrap: 100, ..ImportanceOptions::default() }).expect("fit");
        let ff = &imp.additive.regions[0];
        let mf = &imp.additive.regions[4];
        assert!(!ff.estimable && !mf.estimable);
        assert_eq!(
            (ff.aliased_with.clone(), mf.aliased_with.clone()),
            (vec!["MFdis".to_string()], vec!["FFdis".to_string()])
        );
        assert!(ff.not_estimable.as_deref().unwrap_or("").contains("aliased with MFdis"), "{ff:?}");
        assert!(ff.ci.is_none() && ff.p_top_k.is_none() && ff.rank.is_none());
        assert!(
            imp.additive.warnings.iter().any(|w| w.contains("FFdis, MFdis cannot be separated")),
            "{:?}",
            imp.additive.warnings
        );
        assert!(!imp.additive.identified);
        assert!(imp.additive.regions.iter().filter(|r| r.estimable).count() == 17);
    }

    #[test]
    fn too_few_configurations_give_no_intervals_and_say_why() {
        // Two configurations: saturated, no residual degrees of freedom.
        let two = obs(&[(&["FFdis", "MFdis"], 3.0), (&["FFdis", "RFdis"], 4.0)]);
        let imp = importance(&two, &ImportanceOptions::default()).expect("fit");
        assert_eq!((imp.additive.parameters, imp.additive.residual_df), (2, 0));
        assert!(imp.additive.family.is_none() && imp.additive.pairs.is_empty());
        assert!(imp.additive.regions.iter().all(|r| r.ci.is_none()));
        assert!(imp.additive.warnings.iter().any(|w| w.contains("saturated")), "{:?}", imp.additive.warnings);
        // One configuration: nothing is estimable, and the warning says so.
        let one = obs(&[(&["FFdis", "MFdis"], 3.0), (&["FFdis", "MFdis"], 3.5)]);
        let imp = importance(&one, &ImportanceOptions::default()).expect("fit");
        assert_eq!(imp.additive.estimable, 0);
        assert!(
            imp.additive.warnings.iter().any(|w| w.starts_with("no region effect is estimable")),
            "{:?}",
            imp.additive.warnings
        );
    }

    #[test]
    fn fixed_regions_are_not_estimable_and_pairs_are_flagged() {
        let t: toml::Table = "kind = 'fixed-plus'\nfixed = ['fingertips']\nk = 3\ncount = 28".parse().expect("toml");
        let configs: Vec<TactileConfig> =
            generate(&DesignConfig::from_table(t).expect("d")).expect("g").into_iter().map(|c| c.config).collect();
        let mut rng = SplitMix64::new(3);
        // No effects at all: everything is noise, so most pairs are not significant.
        let obs = simulate::sweep(
            &configs,
            1,
            &[0.0; REGION_COUNT],
            Noise { seed_sd: 1.0, config_sd: 0.0, ..Noise::study(0.0) },
            &mut rng,
        );
        let imp = importance(&obs, &ImportanceOptions { bootstrap: 100, top_k: 3, seed: 0, level: 0.95 }).expect("fit");
        let tips = regions::names().filter(|n| n.ends_with("dis")).count();
        assert_eq!(imp.additive.regions.iter().filter(|r| !r.estimable).count(), tips);
        assert!(
            imp.additive.regions.iter().filter(|r| !r.estimable).all(|r| r
                .not_estimable
                .as_deref()
                .unwrap_or("")
                .starts_with("in every configuration"))
        );
        assert_eq!(imp.study.normalised.iter().filter(|v| v.is_none()).count(), tips);
        assert!(imp.additive.not_significant_pairs.len() > 80, "{}", imp.additive.not_significant_pairs.len());
        assert!(!imp.additive.not_significant_adjacent.is_empty());
        assert!(imp.study.range_p_value.unwrap_or(0.0) > 0.01, "noise alone: {:?}", imp.study.range_p_value);
        let best = config_scores(&obs);
        assert_eq!(best.len(), 28);
        assert!(best.windows(2).all(|w| w[0].mean >= w[1].mean));
    }
}
