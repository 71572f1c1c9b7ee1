//! Region importance from run scores: the study's estimator (mean score of the configurations
//! that contain a region, normalised 0 to 1) and an additive model (least squares on region
//! indicators, seeds as replicates) with a two-level bootstrap over configurations and seeds.
//!
//! The additive model is `score = mu + sum_r beta_r x_r + noise`. When every configuration has
//! the same number of regions (the study's designs) `mu` and the mean of the `beta` cannot be
//! told apart, so effects are reported centred: `beta_r - mean(beta)` over the estimable regions.
//! A region present in every configuration (the fixed ones of `fixed-plus`) or in none is not
//! estimable and is reported as such.

use crate::stats;
use serde::Serialize;
use tactile_core::rng::SplitMix64;
use tactile_core::regions::{self, REGION_COUNT};
use tactile_core::TactileConfig;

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
    /// Bootstrap replicates (0: point estimates only).
    pub bootstrap: usize,
    /// The `k` of "probability of being in the top k".
    pub top_k: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
}

impl Default for ImportanceOptions {
    fn default() -> Self {
        ImportanceOptions { bootstrap: 1000, top_k: 5, seed: 0 }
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
    /// Bootstrap 95 % interval of the normalised value.
    pub normalised_ci: Vec<Option<(f64, f64)>>,
    /// Configurations containing each region.
    pub configs_per_region: Vec<usize>,
    /// (max - min) / min of the mean scores, in per cent (the study: 18.4 %).
    pub range_pct_of_min: Option<f64>,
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
    /// Whether the data can estimate it.
    pub estimable: bool,
    /// Centred effect on the score.
    pub effect: Option<f64>,
    /// Bootstrap 95 % interval of the effect.
    pub ci: Option<(f64, f64)>,
    /// Effect normalised like the study's (worst 0, best 1).
    pub normalised: Option<f64>,
    /// Bootstrap 95 % interval of the normalised effect.
    pub normalised_ci: Option<(f64, f64)>,
    /// Share of bootstrap replicates in which the region is among the top k.
    pub p_top_k: Option<f64>,
    /// 1-based rank by effect (1 = best).
    pub rank: Option<usize>,
}

/// The additive model's estimates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdditiveImportance {
    /// Per region, catalog order.
    pub regions: Vec<RegionEstimate>,
    /// Mean score of the runs used (the effects are deviations around it, per region).
    pub fitted_mean: f64,
    /// Residual standard deviation of the runs around the fit.
    pub residual_sd: f64,
    /// Share of the run-to-run variance the model explains.
    pub r_squared: f64,
    /// Runs used.
    pub runs_used: usize,
    /// Distinct configurations used.
    pub configs_used: usize,
    /// Parameters fitted (intercept plus estimable regions).
    pub parameters: usize,
    /// Whether there are at least as many distinct configurations as parameters.
    pub identified: bool,
    /// Bootstrap replicates.
    pub bootstrap: usize,
    /// The k of `p_top_k`.
    pub top_k: usize,
    /// Neighbours in the ranking whose difference is not significant (its 95 % interval holds 0).
    pub not_significant_adjacent: Vec<(String, String)>,
    /// Every pair whose difference is not significant.
    pub not_significant_pairs: Vec<(String, String)>,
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
    /// The additive model's prediction for it, where estimable.
    pub predicted: Option<f64>,
}

/// Runs grouped by configuration (sorted by configuration id, deterministic).
#[derive(Debug, Clone)]
pub(crate) struct Groups {
    pub configs: Vec<TactileConfig>,
    pub scores: Vec<Vec<f64>>,
}

impl Groups {
    /// Runs and score sums per configuration (the additive model's sufficient statistics).
    fn counts_and_sums(&self) -> (Vec<f64>, Vec<f64>) {
        (self.scores.iter().map(|s| s.len() as f64).collect(), self.scores.iter().map(|s| s.iter().sum()).collect())
    }

    /// The additive model fitted to the groups' scores.
    fn fit(&self) -> Option<Fit> {
        let (n, sum) = self.counts_and_sums();
        fit_additive(&self.configs, &n, &sum)
    }
}

pub(crate) fn group(obs: &[Observation]) -> Groups {
    let mut configs: Vec<TactileConfig> = obs.iter().map(|o| o.config).collect();
    configs.sort();
    configs.dedup();
    let mut scores = vec![Vec::new(); configs.len()];
    let mut sorted: Vec<&Observation> = obs.iter().collect();
    sorted.sort_by_key(|o| o.seed);
    for o in sorted {
        if let Ok(i) = configs.binary_search(&o.config) {
            scores[i].push(o.score);
        }
    }
    Groups { configs, scores }
}

/// Region means of the study's estimator from per-configuration means with weights (how often
/// each configuration counts). Regions in no or every weighted configuration are `None`.
fn study_means(configs: &[TactileConfig], means: &[f64], weights: &[f64]) -> [Option<f64>; REGION_COUNT] {
    let used = weights.iter().filter(|w| **w > 0.0).count();
    let mut out = [None; REGION_COUNT];
    for (r, slot) in out.iter_mut().enumerate() {
        let (mut s, mut w, mut n) = (0.0, 0.0, 0);
        for ((c, m), wt) in configs.iter().zip(means).zip(weights) {
            if *wt > 0.0 && c.contains(r) {
                s += m * wt;
                w += wt;
                n += 1;
            }
        }
        if n > 0 && n < used {
            *slot = Some(s / w);
        }
    }
    out
}

/// Min-max normalisation of the present values.
fn normalise(values: &[Option<f64>]) -> Vec<Option<f64>> {
    let present: Vec<f64> = values.iter().flatten().copied().collect();
    let (lo, hi) = present.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    values
        .iter()
        .map(|v| v.map(|v| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }))
        .collect()
}

/// The study's estimator on its own (no intervals): mean score of the configurations containing
/// each region (a configuration's score is the mean over its seeds), normalised 0 to 1.
pub fn study_estimator(obs: &[Observation]) -> StudyImportance {
    let g = group(obs);
    let means: Vec<f64> = g.scores.iter().map(|s| stats::mean(s)).collect();
    let ones = vec![1.0; g.configs.len()];
    let m = study_means(&g.configs, &means, &ones);
    let present: Vec<f64> = m.iter().flatten().copied().collect();
    let (lo, hi) = present.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    StudyImportance {
        mean_score: m.to_vec(),
        normalised: normalise(&m),
        normalised_ci: vec![None; REGION_COUNT],
        configs_per_region: (0..REGION_COUNT).map(|r| g.configs.iter().filter(|c| c.contains(r)).count()).collect(),
        range_pct_of_min: (present.len() >= 2 && lo > 0.0).then(|| (hi - lo) / lo * 100.0),
        configs_used: g.configs.len(),
        runs_used: obs.len(),
    }
}

/// A least-squares fit of the additive model.
#[derive(Debug, Clone)]
pub(crate) struct Fit {
    /// Centred effects, NaN where not estimable.
    pub effects: [f64; REGION_COUNT],
    /// Raw coefficients (intercept first, then estimable regions in catalog order).
    pub coef: Vec<f64>,
    /// Estimable regions.
    pub columns: Vec<usize>,
}

impl Fit {
    pub fn predict(&self, c: TactileConfig) -> f64 {
        self.coef[0] + self.columns.iter().enumerate().filter(|(_, r)| c.contains(**r)).map(|(j, _)| self.coef[j + 1]).sum::<f64>()
    }
}

/// Fit from per-configuration sufficient statistics: `n[c]` runs with score sum `sum[c]`.
pub(crate) fn fit_additive(configs: &[TactileConfig], n: &[f64], sum: &[f64]) -> Option<Fit> {
    let used = n.iter().filter(|w| **w > 0.0).count();
    if used == 0 {
        return None;
    }
    let columns: Vec<usize> = (0..REGION_COUNT)
        .filter(|&r| {
            let k = configs.iter().zip(n).filter(|(c, w)| **w > 0.0 && c.contains(r)).count();
            k > 0 && k < used
        })
        .collect();
    let p = columns.len() + 1;
    let mut xtx = vec![0.0; p * p];
    let mut xty = vec![0.0; p];
    let mut x = vec![0.0; p];
    for ((c, w), s) in configs.iter().zip(n).zip(sum) {
        if *w <= 0.0 {
            continue;
        }
        x[0] = 1.0;
        for (j, r) in columns.iter().enumerate() {
            x[j + 1] = if c.contains(*r) { 1.0 } else { 0.0 };
        }
        for i in 0..p {
            if x[i] == 0.0 {
                continue;
            }
            xty[i] += s;
            for j in 0..p {
                xtx[i * p + j] += w * x[j];
            }
        }
    }
    let trace: f64 = (0..p).map(|i| xtx[i * p + i]).sum();
    let ridge = 1e-9 * trace / p as f64;
    for i in 1..p {
        xtx[i * p + i] += ridge;
    }
    let coef = stats::solve_spd(&xtx, &xty, p)?;
    let mean_beta = if columns.is_empty() { 0.0 } else { coef[1..].iter().sum::<f64>() / columns.len() as f64 };
    let mut effects = [f64::NAN; REGION_COUNT];
    for (j, r) in columns.iter().enumerate() {
        effects[*r] = coef[j + 1] - mean_beta;
    }
    Some(Fit { effects, coef, columns })
}

fn rank_desc(values: &[f64; REGION_COUNT]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..REGION_COUNT).filter(|r| values[*r].is_finite()).collect();
    idx.sort_by(|a, b| values[*b].total_cmp(&values[*a]).then(a.cmp(b)));
    idx
}

fn normalise_arr(values: &[f64; REGION_COUNT]) -> [f64; REGION_COUNT] {
    let opts: Vec<Option<f64>> = values.iter().map(|v| v.is_finite().then_some(*v)).collect();
    let n = normalise(&opts);
    let mut out = [f64::NAN; REGION_COUNT];
    for (o, v) in out.iter_mut().zip(n) {
        *o = v.unwrap_or(f64::NAN);
    }
    out
}

fn ci_of(values: &[f64]) -> Option<(f64, f64)> {
    Some((stats::quantile(values, 0.025)?, stats::quantile(values, 0.975)?))
}

/// Point estimates of the additive model only (centred effects, NaN where not estimable); used
/// by the power benchmark, where the bootstrap is not needed.
pub fn additive_effects(obs: &[Observation]) -> Option<[f64; REGION_COUNT]> {
    group(obs).fit().map(|f| f.effects)
}

/// How well the fit explains the runs.
struct Goodness {
    /// Mean score of the runs.
    grand: f64,
    /// Residual sum of squares.
    ss_res: f64,
    /// Total sum of squares around the mean.
    ss_tot: f64,
}

impl Goodness {
    fn of(obs: &[Observation], fit: &Fit) -> Goodness {
        let all: Vec<f64> = obs.iter().map(|o| o.score).collect();
        let grand = stats::mean(&all);
        let (mut ss_res, mut ss_tot) = (0.0, 0.0);
        for o in obs {
            let r = o.score - fit.predict(o.config);
            ss_res += r * r;
            ss_tot += (o.score - grand) * (o.score - grand);
        }
        Goodness { grand, ss_res, ss_tot }
    }
}

/// The residuals a bootstrap replicate draws from, with the design kept fixed: each replicate
/// gives every configuration its fitted score plus a configuration residual drawn with
/// replacement (its share beyond seed noise) plus, per run, a seed residual drawn with
/// replacement. Residuals are inflated for the degrees of freedom the fit used.
struct Residuals {
    /// Fitted score per configuration.
    pred: Vec<f64>,
    /// Seed residuals (runs around their configuration's mean).
    within: Vec<f64>,
    /// Configuration residuals (means around the fit, beyond seed noise).
    between: Vec<f64>,
}

impl Residuals {
    fn of(g: &Groups, fit: &Fit, parameters: usize) -> Residuals {
        let nc = g.configs.len();
        let pred: Vec<f64> = g.configs.iter().map(|c| fit.predict(*c)).collect();
        let mut within: Vec<f64> = Vec::new();
        for s in &g.scores {
            if s.len() >= 2 {
                let m = stats::mean(s);
                let f = (s.len() as f64 / (s.len() - 1) as f64).sqrt();
                within.extend(s.iter().map(|v| (v - m) * f));
            }
        }
        let var_w = if within.is_empty() { 0.0 } else { within.iter().map(|v| v * v).sum::<f64>() / within.len() as f64 };
        let mut between: Vec<f64> = g.scores.iter().zip(&pred).map(|(s, p)| stats::mean(s) - p).collect();
        let inflate = if nc > parameters { (nc as f64 / (nc - parameters) as f64).sqrt() } else { 1.0 };
        between.iter_mut().for_each(|e| *e *= inflate);
        let var_b = between.iter().map(|v| v * v).sum::<f64>() / nc as f64;
        let inv_n = g.scores.iter().map(|s| 1.0 / s.len() as f64).sum::<f64>() / nc as f64;
        let tau2 = if within.is_empty() { var_b } else { (var_b - var_w * inv_n).max(0.0) };
        let shrink = if var_b > 0.0 { (tau2 / var_b).sqrt() } else { 0.0 };
        between.iter_mut().for_each(|e| *e *= shrink);
        Residuals { pred, within, between }
    }

    /// One replicate: the score sum of every configuration over as many runs as it has.
    fn draw(&self, g: &Groups, rng: &mut SplitMix64) -> Vec<f64> {
        let nc = g.configs.len();
        let mut bs = vec![0.0; nc];
        for ((sum, runs), pred) in bs.iter_mut().zip(&g.scores).zip(&self.pred) {
            let e = self.between[rng.below(nc)];
            for _ in 0..runs.len() {
                let w = if self.within.is_empty() { 0.0 } else { self.within[rng.below(self.within.len())] };
                *sum += pred + e + w;
            }
        }
        bs
    }
}

/// Two regions by name.
type RegionPair = (String, String);

/// What the bootstrap replicates give, per replicate and region.
struct Replicates {
    /// Replicates drawn.
    count: usize,
    /// Centred effects.
    effects: Vec<[f64; REGION_COUNT]>,
    /// Normalised effects.
    effects_norm: Vec<[f64; REGION_COUNT]>,
    /// The study's estimator, normalised.
    study_norm: Vec<[f64; REGION_COUNT]>,
    /// Replicates in which each region is among the top k.
    top: [usize; REGION_COUNT],
}

impl Replicates {
    fn draw(g: &Groups, residuals: &Residuals, opts: &ImportanceOptions) -> Replicates {
        let b = opts.bootstrap;
        let nc = g.configs.len();
        let (n, _) = g.counts_and_sums();
        let mut rng = SplitMix64::new(opts.seed);
        let mut reps = Replicates { count: b, effects: vec![[f64::NAN; REGION_COUNT]; b], effects_norm: vec![[f64::NAN; REGION_COUNT]; b], study_norm: vec![[f64::NAN; REGION_COUNT]; b], top: [0; REGION_COUNT] };
        let ones = vec![1.0; nc];
        for rep in 0..b {
            let bs = residuals.draw(g, &mut rng);
            if let Some(f) = fit_additive(&g.configs, &n, &bs) {
                reps.effects[rep] = f.effects;
                reps.effects_norm[rep] = normalise_arr(&f.effects);
                for r in rank_desc(&f.effects).into_iter().take(opts.top_k) {
                    reps.top[r] += 1;
                }
            }
            let means: Vec<f64> = bs.iter().zip(&n).map(|(s, n)| s / n).collect();
            let sm = study_means(&g.configs, &means, &ones);
            let sm: [f64; REGION_COUNT] = std::array::from_fn(|r| sm[r].unwrap_or(f64::NAN));
            reps.study_norm[rep] = normalise_arr(&sm);
        }
        reps
    }

    /// The 95 % interval of region `r` in `values` (one of the per-replicate tables), if any
    /// replicates were drawn.
    fn ci(&self, values: &[[f64; REGION_COUNT]], r: usize) -> Option<(f64, f64)> {
        if self.count == 0 {
            return None;
        }
        ci_of(&values.iter().map(|v| v[r]).collect::<Vec<f64>>())
    }

    /// The pairs of regions (in ranking order) whose difference in effect is not significant
    /// (its 95 % interval holds 0): every such pair, and the neighbours in the ranking among them.
    fn not_significant(&self, ranking: &[usize], names: &[&str]) -> (Vec<RegionPair>, Vec<RegionPair>) {
        let mut pairs = Vec::new();
        let mut adjacent = Vec::new();
        if self.count == 0 {
            return (pairs, adjacent);
        }
        for (i, &a) in ranking.iter().enumerate() {
            for &c in &ranking[i + 1..] {
                let d: Vec<f64> = self.effects.iter().map(|v| v[a] - v[c]).collect();
                if let Some((lo, hi)) = ci_of(&d)
                    && lo <= 0.0
                    && hi >= 0.0
                {
                    pairs.push((names[a].to_string(), names[c].to_string()));
                }
            }
        }
        for w in ranking.windows(2) {
            let pair = (names[w[0]].to_string(), names[w[1]].to_string());
            if pairs.contains(&pair) {
                adjacent.push(pair);
            }
        }
        (pairs, adjacent)
    }
}

/// The additive model's estimate of every region, with the replicates' intervals.
fn region_estimates(fit: &Fit, reps: &Replicates, ranking: &[usize], names: &[&str]) -> Vec<RegionEstimate> {
    let norm = normalise_arr(&fit.effects);
    (0..REGION_COUNT)
        .map(|r| {
            let ok = fit.effects[r].is_finite();
            RegionEstimate {
                region: names[r].to_string(),
                estimable: ok,
                effect: ok.then_some(fit.effects[r]),
                ci: if ok { reps.ci(&reps.effects, r) } else { None },
                normalised: ok.then_some(norm[r]),
                normalised_ci: if ok { reps.ci(&reps.effects_norm, r) } else { None },
                p_top_k: (ok && reps.count > 0).then(|| reps.top[r] as f64 / reps.count as f64),
                rank: ranking.iter().position(|x| *x == r).map(|p| p + 1),
            }
        })
        .collect()
}

/// Both estimators with bootstrap intervals.
pub fn importance(obs: &[Observation], opts: &ImportanceOptions) -> Result<Importance, String> {
    if obs.is_empty() {
        return Err("no scores to analyse".into());
    }
    if let Some(o) = obs.iter().find(|o| !o.score.is_finite()) {
        return Err(format!("the score of `{}` seed {} is not a finite number", o.config, o.seed));
    }
    let g = group(obs);
    let fit = g.fit().ok_or("the additive model could not be fitted")?;
    let goodness = Goodness::of(obs, &fit);
    let parameters = fit.columns.len() + 1;
    let dof = obs.len().saturating_sub(parameters).max(1);
    let reps = Replicates::draw(&g, &Residuals::of(&g, &fit, parameters), opts);

    let mut study = study_estimator(obs);
    for r in 0..REGION_COUNT {
        if study.normalised[r].is_some() {
            study.normalised_ci[r] = reps.ci(&reps.study_norm, r);
        }
    }
    let names: Vec<&str> = regions::names().collect();
    let ranking = rank_desc(&fit.effects);
    let (not_sig, not_sig_adjacent) = reps.not_significant(&ranking, &names);
    let nc = g.configs.len();
    Ok(Importance {
        study,
        additive: AdditiveImportance {
            regions: region_estimates(&fit, &reps, &ranking, &names),
            fitted_mean: goodness.grand,
            residual_sd: (goodness.ss_res / dof as f64).sqrt(),
            r_squared: if goodness.ss_tot > 0.0 { 1.0 - goodness.ss_res / goodness.ss_tot } else { 0.0 },
            runs_used: obs.len(),
            configs_used: nc,
            parameters,
            identified: nc >= parameters,
            bootstrap: opts.bootstrap,
            top_k: opts.top_k,
            not_significant_adjacent: not_sig_adjacent,
            not_significant_pairs: not_sig,
        },
    })
}

/// Every configuration's mean score over its seeds with a 95 % t-interval, best first.
pub fn config_scores(obs: &[Observation]) -> Vec<ConfigScore> {
    let g = group(obs);
    let fit = g.fit();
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
                predicted: fit.as_ref().map(|f| f.predict(*c)),
            }
        })
        .collect();
    out.sort_by(|a, b| b.mean.total_cmp(&a.mean).then(a.config.cmp(&b.config)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use tactile_core::design::{generate, DesignConfig};

    fn cfg(names: &[&str]) -> TactileConfig {
        TactileConfig::from_names(names.iter().copied()).expect("known")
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
    pub(crate) fn planted() -> [f64; REGION_COUNT] {
        let shape = [0.612, 0.0, 0.693, 0.484, 0.610, 0.106, 0.351, 0.833, 0.882, 0.047, 0.471, 0.568, 0.643, 0.672, 0.197, 0.676, 0.813, 0.391, 1.0];
        std::array::from_fn(|r| shape[r] * 4.6)
    }

    fn simulate(configs: &[TactileConfig], seeds: u64, beta: &[f64; REGION_COUNT], noise: f64, inter: f64, rng: &mut SplitMix64) -> Vec<Observation> {
        let mut out = Vec::new();
        for c in configs {
            let base = 20.0 + c.indices().iter().map(|r| beta[*r]).sum::<f64>() + inter * rng.normal();
            for seed in 0..seeds {
                out.push(Observation { config: *c, seed, score: base + noise * rng.normal() });
            }
        }
        out
    }

    fn design(count: usize, seed: u64) -> Vec<TactileConfig> {
        let t: toml::Table = format!("kind = 'subsets'\nk = 5\ncount = {count}\nseed = {seed}").parse().expect("toml");
        generate(&DesignConfig::from_table(t).expect("design")).expect("generate").into_iter().map(|c| c.config).collect()
    }

    #[test]
    fn additive_model_recovers_the_planted_ranking() {
        let beta = planted();
        let mut rng = SplitMix64::new(7);
        let obs = simulate(&design(76, 1), 3, &beta, 0.3, 0.0, &mut rng);
        let imp = importance(&obs, &ImportanceOptions { bootstrap: 100, top_k: 5, seed: 1 }).expect("fit");
        let a = &imp.additive;
        assert_eq!(a.runs_used, 228);
        assert!(a.identified);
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
        // The study's estimator ranks roughly right, too, on this easy case.
        assert!(imp.study.normalised[truth[0]].unwrap_or(0.0) > 0.7);
    }

    #[test]
    fn additive_intervals_cover_the_true_effects_at_about_the_nominal_rate() {
        let beta = planted();
        let mean_beta = beta.iter().sum::<f64>() / REGION_COUNT as f64;
        let configs = design(38, 2);
        let mut rng = SplitMix64::new(11);
        let (mut covered, mut total) = (0, 0);
        for sweep in 0..24 {
            let obs = simulate(&configs, 2, &beta, 1.0, 0.0, &mut rng);
            let imp = importance(&obs, &ImportanceOptions { bootstrap: 200, top_k: 5, seed: sweep }).expect("fit");
            for (r, e) in imp.additive.regions.iter().enumerate() {
                let (lo, hi) = e.ci.expect("interval");
                total += 1;
                if lo <= beta[r] - mean_beta && beta[r] - mean_beta <= hi {
                    covered += 1;
                }
            }
        }
        let rate = covered as f64 / total as f64;
        eprintln!("coverage of 95 % intervals: {rate:.3} ({covered}/{total})");
        // 456 intervals, correlated within a sweep (measured: 0.963).
        assert!((0.88..=0.99).contains(&rate), "coverage {rate:.3} ({covered}/{total})");
    }

    #[test]
    fn fixed_regions_are_not_estimable_and_pairs_are_flagged() {
        let t: toml::Table = "kind = 'fixed-plus'\nfixed = ['fingertips']\nk = 3\ncount = 28".parse().expect("toml");
        let configs: Vec<TactileConfig> = generate(&DesignConfig::from_table(t).expect("d")).expect("g").into_iter().map(|c| c.config).collect();
        let mut rng = SplitMix64::new(3);
        // No effects at all: everything is noise, so most pairs are not significant.
        let obs = simulate(&configs, 1, &[0.0; REGION_COUNT], 1.0, 0.0, &mut rng);
        let imp = importance(&obs, &ImportanceOptions { bootstrap: 100, top_k: 3, seed: 0 }).expect("fit");
        let tips = regions::names().filter(|n| n.ends_with("dis")).count();
        assert_eq!(imp.additive.regions.iter().filter(|r| !r.estimable).count(), tips);
        assert_eq!(imp.study.normalised.iter().filter(|v| v.is_none()).count(), tips);
        assert!(imp.additive.not_significant_pairs.len() > 60, "{}", imp.additive.not_significant_pairs.len());
        assert!(!imp.additive.not_significant_adjacent.is_empty());
        let best = config_scores(&obs);
        assert_eq!(best.len(), 28);
        assert!(best.windows(2).all(|w| w[0].mean >= w[1].mean));
    }
}
