//! Uncertainty of the additive model: a studentized residual bootstrap with the design held
//! fixed, and what it gives: bootstrap-t intervals of every estimable effect, simultaneous
//! intervals and single-step adjusted p-values for every pair of regions (the maximum of the
//! pairs' |t| under the model's null, max-T), the 95 % sets of plausible ranks those intervals
//! imply, and how often each region is among the top `k` of a replicate.
//!
//! A replicate gives every configuration its fitted mean plus a standardised residual drawn
//! with replacement (`sqrt(w_c) r_c / sqrt(1 - h_c)`, rescaled by its weight), refits the model
//! and records the centred effects and the residual variance, so each replicate's differences
//! can be divided by its own standard error. Studentizing carries the few residual degrees of
//! freedom of a study-sized design (19 for 38 configurations of 5 of 19 regions) into the
//! intervals, where a percentile bootstrap would act as if the noise were known.

use crate::model::Model;
use crate::stats;
use serde::Serialize;
use tactile_core::regions::REGION_COUNT;
use tactile_core::rng::SplitMix64;

/// The bootstrap replicates of a fitted model.
#[derive(Debug, Clone)]
pub(crate) struct Replicates {
    /// Centred effects per replicate (NaN where not estimable).
    pub effects: Vec<[f64; REGION_COUNT]>,
    /// Residual variance per replicate.
    pub phi: Vec<f64>,
    /// Configuration means per replicate, through `keep` (what the caller wants of them).
    pub kept: Vec<[f64; REGION_COUNT]>,
}

/// Why a model has no bootstrap intervals.
pub(crate) fn why_no_intervals(model: &Model, count: usize) -> Option<String> {
    if count == 0 {
        return Some("no bootstrap replicates were asked for (--bootstrap 0)".into());
    }
    if model.df == 0 {
        return Some(format!(
            "the model is saturated ({} configurations, design rank {}): no residual degrees of freedom, so no \
                intervals and no pairwise tests; run more distinct configurations",
            model.configs.len(),
            model.rank()
        ));
    }
    let m = stats::mean(&model.means);
    let spread = model.means.iter().map(|y| (y - m).powi(2)).sum::<f64>() / model.means.len().max(1) as f64;
    if model.phi.is_nan() || model.phi <= 1e-20 * spread.max(f64::MIN_POSITIVE) {
        return Some("the configurations fit the additive model exactly (no residual variation): no intervals".into());
    }
    None
}

impl Replicates {
    /// `count` replicates seeded by `seed`; `keep` maps a replicate's configuration means to
    /// what the caller records of them (the study's region means). `None` when the model has no
    /// residual degrees of freedom or variation to draw from.
    pub fn draw(
        model: &Model,
        count: usize,
        seed: u64,
        keep: impl Fn(&[f64]) -> [f64; REGION_COUNT],
    ) -> Option<Replicates> {
        if why_no_intervals(model, count).is_some() {
            return None;
        }
        let fitted = model.fitted(&model.coef);
        let lev = model.leverages();
        let mut pool: Vec<f64> = Vec::new();
        for (((y, f), w), h) in model.means.iter().zip(&fitted).zip(&model.weights).zip(&lev) {
            if *h < 1.0 - 1e-9 {
                pool.push(w.sqrt() * (y - f) / (1.0 - h).sqrt());
            }
        }
        if pool.is_empty() {
            return None;
        }
        let centre = stats::mean(&pool);
        pool.iter_mut().for_each(|u| *u -= centre);
        let scale: Vec<f64> = model.weights.iter().map(|w| 1.0 / w.sqrt()).collect();
        let mut rng = SplitMix64::new(seed);
        let mut reps = Replicates {
            effects: Vec::with_capacity(count),
            phi: Vec::with_capacity(count),
            kept: Vec::with_capacity(count),
        };
        let mut y = vec![0.0; fitted.len()];
        for _ in 0..count {
            for ((yc, f), s) in y.iter_mut().zip(&fitted).zip(&scale) {
                *yc = f + s * pool[rng.below(pool.len())];
            }
            let coef = model.coef_of(&y);
            reps.effects.push(model.effects(&coef));
            reps.phi.push(model.phi_of(&y, &coef));
            reps.kept.push(keep(&y));
        }
        Some(reps)
    }

    /// Replicates drawn.
    pub fn count(&self) -> usize {
        self.effects.len()
    }

    /// The studentized statistic `(d_b - d) / (sqrt(phi_b) s)` of a contrast of effects
    /// (`value` of a replicate's effects) with estimate `d` and design factor `s`.
    fn t(&self, value: impl Fn(&[f64; REGION_COUNT]) -> f64, d: f64, s: f64) -> Vec<f64> {
        self.effects.iter().zip(&self.phi).map(|(e, phi)| (value(e) - d) / (phi.sqrt() * s)).collect()
    }

    /// The bootstrap-t interval at `level` of region `r`'s centred effect.
    pub fn effect_interval(&self, model: &Model, r: usize, level: f64) -> Option<(f64, f64)> {
        let c = model.contrasts[r].as_ref()?;
        let s = model.scale(c);
        let est = model.effects(&model.coef)[r];
        let t = self.t(|e| e[r], est, s);
        let (lo, hi) = (stats::quantile(&t, (1.0 - level) / 2.0)?, stats::quantile(&t, 1.0 - (1.0 - level) / 2.0)?);
        let se = model.phi.sqrt() * s;
        Some((est - hi * se, est - lo * se))
    }

    /// The percentile interval at `level` of column `r` of `table` (one row per replicate).
    pub fn percentile(table: &[[f64; REGION_COUNT]], r: usize, level: f64) -> Option<(f64, f64)> {
        let v: Vec<f64> = table.iter().map(|row| row[r]).collect();
        Some((stats::quantile(&v, (1.0 - level) / 2.0)?, stats::quantile(&v, 1.0 - (1.0 - level) / 2.0)?))
    }

    /// Share of replicates in which each region is among the `k` largest effects.
    pub fn top_k_frequency(&self, k: usize) -> [f64; REGION_COUNT] {
        let mut top = [0usize; REGION_COUNT];
        for e in &self.effects {
            for r in rank_desc(e).into_iter().take(k) {
                top[r] += 1;
            }
        }
        std::array::from_fn(|r| top[r] as f64 / self.count().max(1) as f64)
    }
}

/// Regions with a finite value, best first (ties by catalog order).
pub(crate) fn rank_desc(values: &[f64; REGION_COUNT]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..REGION_COUNT).filter(|r| values[*r].is_finite()).collect();
    idx.sort_by(|a, b| values[*b].total_cmp(&values[*a]).then(a.cmp(b)));
    idx
}

/// One pair of regions compared with family-wise error control.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairComparison {
    /// The region ranked higher.
    pub a: String,
    /// The region ranked lower.
    pub b: String,
    /// `effect(a) - effect(b)`.
    pub difference: f64,
    /// Simultaneous interval of the difference (every pair's holds at once at the level).
    pub ci: (f64, f64),
    /// Single-step max-T adjusted p-value (family-wise over every pair).
    pub p_adjusted: f64,
    /// The interval excludes 0: `a` is better than `b` with family-wise control.
    pub different: bool,
}

/// How the pairs were compared, and what it found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyWise {
    /// The method, in words.
    pub method: String,
    /// Family-wise confidence level.
    pub level: f64,
    /// The critical value of the maximum |t| over pairs.
    pub critical: f64,
    /// Pairs in the family.
    pub pairs: usize,
    /// Some pair is different.
    pub any_different: bool,
}

/// Every pair of regions in `ranking` (best first, estimable only) compared at once: the
/// critical value is the `level` quantile of the maximum |t| over the pairs under the model's
/// null distribution ([`null_max_t`], `draws` draws seeded by `seed`), and each pair's adjusted
/// p-value is the share of draws whose maximum reaches its |t| (single-step max-T).
pub(crate) fn compare_pairs(
    model: &Model,
    ranking: &[usize],
    level: f64,
    draws: usize,
    seed: u64,
) -> (Vec<PairComparison>, FamilyWise) {
    let names: Vec<&str> = tactile_core::regions::names().collect();
    let est = model.effects(&model.coef);
    let sd = model.phi.sqrt();
    let mut list: Vec<(usize, usize, f64, f64)> = Vec::new();
    for (i, &a) in ranking.iter().enumerate() {
        for &b in &ranking[i + 1..] {
            if let Some(c) = model.design.difference(a, b) {
                let s = model.scale(&c);
                if s > 0.0 {
                    list.push((a, b, est[a] - est[b], s));
                }
            }
        }
    }
    let max_t = null_max_t(model, &list, draws, seed);
    let critical = stats::quantile(&max_t, level).unwrap_or(f64::INFINITY);
    let finite = max_t.iter().filter(|v| v.is_finite()).count();
    let pairs: Vec<PairComparison> = list
        .iter()
        .map(|(a, b, d, s)| {
            let t = (d / (sd * s)).abs();
            let exceed = max_t.iter().filter(|m| **m >= t).count();
            let h = critical * sd * s;
            PairComparison {
                a: names[*a].to_string(),
                b: names[*b].to_string(),
                difference: *d,
                ci: (d - h, d + h),
                p_adjusted: (1 + exceed) as f64 / (1 + finite) as f64,
                different: t > critical,
            }
        })
        .collect();
    let any_different = pairs.iter().any(|p| p.different);
    let fw = FamilyWise {
        method: format!(
            "maximum |t| over every pair under the model's null (normal errors with the model's weights and its {} \
                residual degrees of freedom, {} simulated draws): simultaneous intervals and single-step max-T adjusted p-values",
            model.df,
            max_t.len()
        ),
        level,
        critical,
        pairs: pairs.len(),
        any_different,
    };
    (pairs, fw)
}

/// The maximum over the pairs `list` (`(a, b, estimate, design factor)`) of the studentized
/// difference `|(d_a - d_b) / (sqrt(phi) s)|` in `draws` draws of the model's null: every
/// configuration mean gets a normal error of variance `1 / w_c` and the model is refitted (the
/// statistic does not depend on the true effects or the noise's scale). This is the
/// multivariate t distribution of the pairs' statistics, with the design's correlations and its
/// residual degrees of freedom, found by simulation. A residual bootstrap does worse here: the
/// maximum of 171 statistics lives in the far tail, where the few residuals of a study-sized
/// design (38 configurations, 19 degrees of freedom) have nothing to resample, and the critical
/// value came out too small (null sweeps declared some pair different about twice as often as
/// the level allows).
fn null_max_t(model: &Model, list: &[(usize, usize, f64, f64)], draws: usize, seed: u64) -> Vec<f64> {
    if list.is_empty() || model.df == 0 {
        return Vec::new();
    }
    let mut rng = SplitMix64::new(seed ^ 0x6d61_785f_7400);
    let sd: Vec<f64> = model.weights.iter().map(|w| 1.0 / w.sqrt()).collect();
    let mut y = vec![0.0; sd.len()];
    (0..draws)
        .map(|_| {
            for (yc, s) in y.iter_mut().zip(&sd) {
                *yc = s * rng.normal();
            }
            let coef = model.coef_of(&y);
            let e = model.effects(&coef);
            let root = model.phi_of(&y, &coef).sqrt();
            list.iter().map(|(a, b, _, s)| ((e[*a] - e[*b]) / (root * s)).abs()).fold(0.0, f64::max)
        })
        .collect()
}

/// For every region of `ranking`, the plausible ranks the pair comparisons allow: from one
/// plus the regions significantly better to the count less the regions significantly worse.
/// Simultaneous at the pairs' level, since every pair's interval holds at once.
pub(crate) fn rank_sets(ranking: &[usize], pairs: &[PairComparison]) -> [Option<(usize, usize)>; REGION_COUNT] {
    let names: Vec<&str> = tactile_core::regions::names().collect();
    let m = ranking.len();
    let mut out = [None; REGION_COUNT];
    for &r in ranking {
        let n = names[r];
        let better = pairs.iter().filter(|p| p.different && p.b == n).count();
        let worse = pairs.iter().filter(|p| p.different && p.a == n).count();
        out[r] = Some((1 + better, m - worse));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Groups;
    use tactile_core::TactileConfig;
    use tactile_core::regions::index_of;

    fn region(n: &str) -> usize {
        index_of(n).expect("region")
    }

    /// `configs` random 5-of-19 configurations, `seeds` runs each, scoring `10 + effect` of their
    /// regions plus normal noise of sd `noise`.
    fn study_like(effect: impl Fn(usize) -> f64, configs: usize, seeds: u64, noise: f64) -> Model {
        let mut rng = SplitMix64::new(7);
        let mut obs = Vec::new();
        for _ in 0..configs {
            let mut pick: Vec<usize> = (0..REGION_COUNT).collect();
            for i in 0..5 {
                let j = i + rng.below(REGION_COUNT - i);
                pick.swap(i, j);
            }
            let c = TactileConfig::from_indices(pick[..5].iter().copied());
            let mean = 10.0 + pick[..5].iter().map(|&r| effect(r)).sum::<f64>();
            for s in 0..seeds {
                obs.push((c, s, mean + noise * rng.normal()));
            }
        }
        Model::fit(&Groups::of(obs))
    }

    #[test]
    fn no_intervals_without_replicates_residual_freedom_or_residual_variation() {
        let m = study_like(|_| 0.0, 60, 2, 0.5);
        assert!(why_no_intervals(&m, 0).expect("none").contains("--bootstrap 0"));
        assert_eq!(why_no_intervals(&m, 100), None);
        // Fewer configurations than effects: saturated.
        let saturated = study_like(|_| 0.0, 8, 1, 0.5);
        assert!(why_no_intervals(&saturated, 100).expect("saturated").contains("saturated"), "df {}", saturated.df);
        assert!(Replicates::draw(&saturated, 100, 1, |_| [0.0; REGION_COUNT]).is_none());
        // Exactly additive scores: nothing to resample.
        let exact = study_like(|r| r as f64 * 0.1, 60, 1, 0.0);
        assert!(why_no_intervals(&exact, 100).expect("exact").contains("exactly"));
    }

    #[test]
    fn the_bootstrap_t_interval_covers_the_planted_effect_and_narrows_with_less_noise() {
        let th = region("THdis");
        let planted = |r: usize| if r == th { 2.0 } else { 0.0 };
        let width = |noise: f64| {
            let m = study_like(planted, 60, 2, noise);
            let reps = Replicates::draw(&m, 400, 3, |_| [0.0; REGION_COUNT]).expect("replicates");
            assert_eq!(reps.count(), 400);
            let (lo, hi) = reps.effect_interval(&m, th, 0.95).expect("interval");
            // The centred effect of THdis: 2 less the mean of the 19 effects.
            let truth = 2.0 - 2.0 / REGION_COUNT as f64;
            assert!(lo < truth && truth < hi, "[{lo}, {hi}] misses {truth} at noise {noise}");
            hi - lo
        };
        let (wide, narrow) = (width(1.0), width(0.25));
        assert!(narrow < wide / 2.0, "{narrow} against {wide}");
    }

    #[test]
    fn top_k_frequencies_sum_to_k_and_find_the_planted_best() {
        let th = region("THdis");
        let m = study_like(|r| if r == th { 3.0 } else { 0.0 }, 60, 2, 0.3);
        let reps = Replicates::draw(&m, 200, 5, |_| [0.0; REGION_COUNT]).expect("replicates");
        let top = reps.top_k_frequency(5);
        assert!((top.iter().sum::<f64>() - 5.0).abs() < 1e-9, "{top:?}");
        assert!((top[th] - 1.0).abs() < 1e-12, "THdis is in every replicate's top 5: {}", top[th]);
    }

    #[test]
    fn pairs_with_a_clearly_better_region_differ_and_its_rank_set_is_first() {
        let th = region("THdis");
        let m = study_like(|r| if r == th { 3.0 } else { 0.0 }, 60, 2, 0.3);
        let ranking = rank_desc(&m.effects(&m.coef));
        assert_eq!(ranking[0], th);
        let (pairs, fw) = compare_pairs(&m, &ranking, 0.95, 2000, 11);
        assert_eq!(fw.pairs, pairs.len());
        assert_eq!(pairs.len(), ranking.len() * (ranking.len() - 1) / 2);
        for p in pairs.iter().filter(|p| p.a == "THdis") {
            assert!(p.different && p.ci.0 > 0.0 && p.p_adjusted < 0.01, "{p:?}");
        }
        // The others are alike: with family-wise control few of their pairs differ.
        let others = pairs.iter().filter(|p| p.a != "THdis");
        let false_differences = others.filter(|p| p.different).count();
        assert!(false_differences <= 2, "{false_differences} pairs of equal regions called different");
        let sets = rank_sets(&ranking, &pairs);
        assert_eq!(sets[th], Some((1, 1)));
        assert!(sets.iter().flatten().filter(|s| s.0 > 1).all(|s| s.0 == 2), "{sets:?}");
    }

    #[test]
    fn rank_sets_count_the_regions_significantly_better_and_worse() {
        let r = |n: &str| region(n);
        let ranking = vec![r("FFdis"), r("MFdis"), r("RFdis")];
        let pair = |a: &str, b: &str, different: bool| PairComparison {
            a: a.into(),
            b: b.into(),
            difference: 1.0,
            ci: (0.0, 2.0),
            p_adjusted: 0.5,
            different,
        };
        let pairs = vec![pair("FFdis", "MFdis", false), pair("FFdis", "RFdis", true), pair("MFdis", "RFdis", false)];
        let sets = rank_sets(&ranking, &pairs);
        assert_eq!(sets[r("FFdis")], Some((1, 2)));
        assert_eq!(sets[r("MFdis")], Some((1, 3)));
        assert_eq!(sets[r("RFdis")], Some((2, 3)));
        assert_eq!(sets[r("THdis")], None);
    }

    #[test]
    fn ranking_puts_the_largest_first_and_ties_in_catalog_order() {
        let mut v = [f64::NAN; REGION_COUNT];
        v[3] = 1.0;
        v[1] = 2.0;
        v[7] = 1.0;
        assert_eq!(rank_desc(&v), vec![1, 3, 7]);
    }
}
