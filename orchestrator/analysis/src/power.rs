//! Power before compute: from a finished pilot store's seed-to-seed variation, the smallest
//! differences a plan can detect, and the seeds a given difference needs.
//!
//! **Pilot.** Every run is scored as the report scores it. The seed-to-seed standard deviation
//! `sigma` is pooled over the cells (configuration, object, regime) with two or more seeds:
//! `sigma^2 = sum (n_c - 1) s_c^2 / sum (n_c - 1)`. Where B1 and another configuration share
//! seeds, the standard deviation of the paired differences `sigma_d` is pooled the same way (what
//! common seeds buy: `sigma_d^2 = 2 sigma^2 (1 - rho)`).
//!
//! **Detectable effects** (two-sided 5 % test, 80 % power; the normal approximation to the power of
//! a t-test, `MDE = (t_0.975(df) + z_0.8) SE`, slightly optimistic at a few degrees of freedom):
//!
//! - a difference of two configurations with `n` seeds each: unpaired `SE = sigma sqrt(2 / n)`,
//!   `df = 2n - 2`; paired by seed `SE = sigma_d / sqrt(n)`, `df = n - 1`. With one seed a plan has
//!   no variance estimate of its own: the test then takes `sigma` as known (`z_0.975`), which is the
//!   most a one-seed design could do;
//! - a region's centred effect (its effect minus the mean of the 19, as the report gives it) in the
//!   additive model fitted to the plan's configurations with touch, every configuration `n` times:
//!   `SE_r = sigma sqrt(c_r' (X'X)^+ c_r)`, `df` the residual degrees of freedom (`z` when there are
//!   none); and the difference of two regions' effects, which is what a ranking needs;
//! - the study's estimator (a region's mean score over the configurations that hold it): the
//!   difference of two regions' values, `Var = sigma^2 (1/m_r + 1/m_q - 2 m_rq / (m_r m_q))` with
//!   `m` the runs holding the region(s).
//!
//! Lack of fit of the additive model (configuration effects beyond the sum of region effects) is
//! not in `sigma`: the region figures are the best case.

use crate::report::{self, ReportOptions};
use crate::stats;
use crate::sweep::Experiment;
use serde::Serialize;
use tactile_core::TactileConfig;
use tactile_core::regions::REGION_COUNT;

/// `z_0.8`, the standard normal's 0.8 quantile.
pub const Z80: f64 = 0.841_621;
/// `z_0.975`.
pub const Z975: f64 = 1.959_964;

/// What a pilot store says about the noise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pilot {
    /// The store.
    pub source: String,
    /// Finished runs scored.
    pub runs: usize,
    /// Pooled seed-to-seed standard deviation of the score.
    pub sigma: f64,
    /// Its degrees of freedom.
    pub df: usize,
    /// Cells (configuration, object, regime) with two or more seeds.
    pub cells: usize,
    /// The smallest and largest cell standard deviation.
    pub cell_sd_range: (f64, f64),
    /// Mean score over every run (to read `sigma` as a share of it).
    pub mean_score: f64,
    /// Pooled standard deviation of differences to B1 paired by seed, and its degrees of freedom.
    pub sigma_paired: Option<(f64, usize)>,
    /// Standard deviation of the configuration means over the cells (their spread, seed noise
    /// included).
    pub config_sd: f64,
}

/// Pool `(n - 1) s^2` over groups of values.
fn pooled<'a>(groups: impl Iterator<Item = &'a [f64]>) -> Option<(f64, usize, usize, (f64, f64))> {
    let (mut ss, mut df, mut cells) = (0.0, 0usize, 0usize);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for g in groups.filter(|g| g.len() >= 2) {
        let s = stats::sd(g);
        ss += s * s * (g.len() - 1) as f64;
        df += g.len() - 1;
        cells += 1;
        lo = lo.min(s);
        hi = hi.max(s);
    }
    (df > 0).then(|| ((ss / df as f64).sqrt(), df, cells, (lo, hi)))
}

/// The pilot's noise from its experiments, scored with `opts`.
pub fn pilot(experiments: &[Experiment], source: &str, opts: &ReportOptions) -> Result<Pilot, String> {
    let rep = report::analyze(experiments, opts)?;
    // Each run once: in a sweep with sensing models, the runs without touch are in every model's
    // experiment, and count with the first.
    let mut cells: Vec<Vec<f64>> = Vec::new();
    let elsewhere = report::findings::untouched_counted_elsewhere(&rep.experiments);
    for (e, shared_elsewhere) in rep.experiments.iter().zip(elsewhere) {
        for c in e.configs.iter().filter(|c| !(shared_elsewhere && c.regions.is_empty())) {
            cells.push(c.seed_scores.iter().map(|s| s.score).collect());
        }
    }
    let Some((sigma, df, n_cells, range)) = pooled(cells.iter().map(Vec::as_slice)) else {
        return Err(format!(
            "{source}: no configuration has two or more finished seeds, so the pilot says nothing about seed-to-seed \
                variation; run a pilot with several seeds per configuration (`[sweep] seeds = [0, 1, 2]`)"
        ));
    };
    let mut diffs: Vec<Vec<f64>> = Vec::new();
    for e in &rep.experiments {
        let Some(b1) = e.b1() else { continue };
        for c in e.configs.iter().filter(|c| c.config != b1.config) {
            diffs.push(c.paired_with(b1).iter().map(|(_, y, x)| x - y).collect());
        }
    }
    let all: Vec<f64> = cells.iter().flatten().copied().collect();
    let means: Vec<f64> = cells.iter().filter(|c| !c.is_empty()).map(|c| stats::mean(c)).collect();
    Ok(Pilot {
        source: source.to_string(),
        runs: all.len(),
        sigma,
        df,
        cells: n_cells,
        cell_sd_range: range,
        mean_score: stats::mean(&all),
        sigma_paired: pooled(diffs.iter().map(Vec::as_slice)).map(|(s, df, _, _)| (s, df)),
        config_sd: stats::sd(&means),
    })
}

/// The critical value plus `z_0.8` at `df` degrees of freedom (`z` when there are none).
fn multiplier(df: usize) -> f64 {
    if df == 0 { Z975 + Z80 } else { stats::t975(df) + Z80 }
}

/// The smallest difference of two configurations with `n` seeds each that a two-sided 5 % test
/// finds with 80 % power: unpaired, and paired by seed where the pilot has paired differences.
pub fn two_configs(p: &Pilot, n: usize) -> (f64, Option<f64>) {
    let n = n.max(1);
    let unpaired = multiplier(2 * n - 2) * p.sigma * (2.0 / n as f64).sqrt();
    let paired = p.sigma_paired.map(|(s, _)| multiplier(n - 1) * s / (n as f64).sqrt());
    (unpaired, paired)
}

/// Detectable region effects of a design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionPower {
    /// Runs of the design (configurations with touch x seeds).
    pub runs: usize,
    /// Regions whose effect the design identifies.
    pub estimable: usize,
    /// Residual degrees of freedom of the additive model.
    pub df: usize,
    /// The smallest detectable region effect: the best-measured region's, the median region's
    /// and the worst-measured one's.
    pub effect: Option<(f64, f64, f64)>,
    /// The median over pairs of regions of the smallest detectable difference of their effects.
    pub pair_difference: Option<f64>,
    /// The same for the study's estimator (a region's mean score over the runs that hold it).
    pub study_pair_difference: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    stats::quantile(&v, 0.5)
}

/// Detectable region effects of `configs` (those with touch), each run with `n` seeds, at the
/// pilot's `sigma`.
pub fn regions(p: &Pilot, configs: &[TactileConfig], n: usize) -> RegionPower {
    let touched: Vec<TactileConfig> = configs.iter().copied().filter(|c| !c.is_empty()).collect();
    let n = n.max(1);
    let runs = touched.len() * n;
    let dim = REGION_COUNT + 1;
    let mut g = vec![0.0; dim * dim];
    for c in &touched {
        let x: Vec<f64> =
            std::iter::once(1.0).chain((0..REGION_COUNT).map(|r| if c.contains(r) { 1.0 } else { 0.0 })).collect();
        for i in 0..dim {
            for j in 0..dim {
                g[i * dim + j] += n as f64 * x[i] * x[j];
            }
        }
    }
    let pinv = stats::PseudoInverse::of(&g, dim);
    // A region's centred effect (its effect minus the mean of the 19), as the report gives it: the
    // contrast e_r - 1/19 over the region coefficients. Estimable when the contrast has no part in
    // the null space of X'X.
    let centred = |r: usize| -> Vec<f64> {
        (0..dim)
            .map(|i| {
                if i == 0 {
                    0.0
                } else if i == r + 1 {
                    1.0 - 1.0 / REGION_COUNT as f64
                } else {
                    -1.0 / REGION_COUNT as f64
                }
            })
            .collect()
    };
    let difference = |r: usize, q: usize| -> Vec<f64> {
        (0..dim)
            .map(|i| {
                if i == r + 1 {
                    1.0
                } else if i == q + 1 {
                    -1.0
                } else {
                    0.0
                }
            })
            .collect()
    };
    let estimable = |v: &[f64]| {
        (0..dim).map(|i| (0..dim).map(|j| pinv.null[i * dim + j] * v[j]).sum::<f64>().powi(2)).sum::<f64>() < 1e-12
    };
    let est: Vec<usize> = (0..REGION_COUNT).filter(|r| !touched.is_empty() && estimable(&centred(*r))).collect();
    let df = runs.saturating_sub(pinv.rank);
    let k = multiplier(df) * p.sigma;
    let mut singles: Vec<f64> = est.iter().map(|&r| k * pinv.form(&centred(r), &centred(r)).max(0.0).sqrt()).collect();
    singles.sort_by(f64::total_cmp);
    let mut pairs = Vec::new();
    for (a, &r) in est.iter().enumerate() {
        for &q in &est[a + 1..] {
            let v = difference(r, q);
            if estimable(&v) {
                pairs.push(k * pinv.form(&v, &v).max(0.0).sqrt());
            }
        }
    }
    let m = |r: usize| touched.iter().filter(|c| c.contains(r)).count() as f64 * n as f64;
    let mut study = Vec::new();
    let k_study = multiplier(runs.saturating_sub(1)) * p.sigma;
    for r in 0..REGION_COUNT {
        for q in (r + 1)..REGION_COUNT {
            let (mr, mq) = (m(r), m(q));
            if mr == 0.0 || mq == 0.0 {
                continue;
            }
            let both = touched.iter().filter(|c| c.contains(r) && c.contains(q)).count() as f64 * n as f64;
            let var = 1.0 / mr + 1.0 / mq - 2.0 * both / (mr * mq);
            // Two regions in exactly the same configurations have the same value whatever their
            // effects: no difference between them can be detected.
            if var > 1e-12 {
                study.push(k_study * var.sqrt());
            }
        }
    }
    RegionPower {
        runs,
        estimable: est.len(),
        df,
        effect: (!singles.is_empty())
            .then(|| (singles[0], median(singles.clone()).unwrap_or(f64::NAN), singles[singles.len() - 1])),
        pair_difference: median(pairs),
        study_pair_difference: median(study),
    }
}

/// The seeds per configuration a difference `effect` between two configurations needs (unpaired,
/// paired), searching up to `most`.
pub fn seeds_for(p: &Pilot, effect: f64, most: usize) -> (Option<usize>, Option<usize>) {
    let unpaired = (1..=most).find(|&n| two_configs(p, n).0 <= effect);
    let paired = p.sigma_paired.and((1..=most).find(|&n| two_configs(p, n).1.is_some_and(|d| d <= effect)));
    (unpaired, paired)
}

/// The seeds per configuration a median region effect `effect` needs in a design of `configs`.
pub fn seeds_for_regions(p: &Pilot, configs: &[TactileConfig], effect: f64, most: usize) -> Option<usize> {
    (1..=most).find(|&n| regions(p, configs, n).effect.is_some_and(|(_, med, _)| med <= effect))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pilot_with(sigma: f64, paired: Option<f64>) -> Pilot {
        Pilot {
            source: "t".into(),
            runs: 10,
            sigma,
            df: 8,
            cells: 2,
            cell_sd_range: (sigma, sigma),
            mean_score: 5.0,
            sigma_paired: paired.map(|s| (s, 4)),
            config_sd: 0.0,
        }
    }

    #[test]
    fn two_configs_by_hand() {
        let p = pilot_with(2.0, Some(1.0));
        // n = 5: unpaired (t_8 + z) 2 sqrt(2/5); paired (t_4 + z) 1 / sqrt 5.
        let (u, d) = two_configs(&p, 5);
        assert!((u - (2.306 + Z80) * 2.0 * (0.4f64).sqrt()).abs() < 1e-9, "{u}");
        assert!((d.unwrap() - (2.776 + Z80) / 5f64.sqrt()).abs() < 1e-9);
        // One seed: sigma taken as known.
        let (u1, _) = two_configs(&p, 1);
        assert!((u1 - (Z975 + Z80) * 2.0 * 2f64.sqrt()).abs() < 1e-9);
        // More seeds detect less; the seeds an effect needs are the first n that reach it.
        assert!(two_configs(&p, 20).0 < u);
        let (nu, np) = seeds_for(&p, u, 100);
        assert_eq!(nu, Some(5));
        assert!(np.unwrap() < 5, "pairing with a smaller sigma needs fewer seeds");
    }

    #[test]
    fn regions_of_a_balanced_design() {
        let p = pilot_with(1.0, None);
        // Every single region alone: the centred effects are estimable (each configuration's
        // difference from the mean), with one seed there is no residual df and z is used.
        let singles: Vec<TactileConfig> = (0..REGION_COUNT).map(|r| TactileConfig::from_indices([r])).collect();
        let r1 = regions(&p, &singles, 1);
        assert_eq!((r1.runs, r1.df, r1.estimable), (19, 0, 19));
        // Two regions' effects differ as their two configurations: sigma sqrt(2).
        assert!((r1.pair_difference.unwrap() - (Z975 + Z80) * 2f64.sqrt()).abs() < 1e-9, "{r1:?}");
        // The study's estimator here is the same difference.
        let s = r1.study_pair_difference.unwrap();
        assert!((s - multiplier(18) * 2f64.sqrt()).abs() < 1e-9, "{s}");
        // Regions that always appear together cannot be told apart by the study's estimator.
        let together = regions(&p, &[TactileConfig::from_indices([0, 1]), TactileConfig::from_indices([0, 1, 2])], 1);
        assert!(together.study_pair_difference.is_some_and(|d| d > 0.0), "{together:?}");
        let same = regions(&p, &[TactileConfig::from_indices([0, 1]), TactileConfig::from_indices([0, 1, 2, 3])], 1);
        assert!(
            same.study_pair_difference.is_some_and(|d| d > 0.0),
            "only pairs with different memberships count: {same:?}"
        );
        // A region in no configuration is not estimable.
        let some = regions(&p, &singles[..10], 1);
        assert_eq!(
            some.estimable, 0,
            "with regions left out, no region's centred effect is (the mean of the 19 is not)"
        );
        // With B1-free pairs added the design identifies the effects, and more seeds shrink them.
        let mut design = singles.clone();
        design.extend((0..REGION_COUNT).map(|r| TactileConfig::from_indices([r, (r + 1) % REGION_COUNT])));
        let a = regions(&p, &design, 1);
        let b = regions(&p, &design, 4);
        assert_eq!(a.estimable, REGION_COUNT);
        let (amin, amed, amax) = a.effect.unwrap();
        assert!(amin <= amed && amed <= amax);
        assert!(b.effect.unwrap().1 < amed / 1.5, "four seeds halve the standard error");
        assert!(seeds_for_regions(&p, &design, b.effect.unwrap().1, 50).unwrap() <= 4);
    }
}
