//! The study's claims as tested claims: the convergence speed-up against the no-touch baseline
//! with an interval and censoring, and the object x region interaction ("importance depends on
//! the object") with a permutation test.
//!
//! **Speed-up.** B1's end level `L` is the mean of the last [`curve::TAIL_SHARE`] of its mean
//! smoothed curve and its start `S` the first value of that curve; the target is
//! `S + share x (L - S)` (by default 80 % of the way from where B1 starts to where it ends). A
//! configuration's time is the first epoch its mean smoothed curve reaches the target, and the
//! speed-up is B1's time divided by the configuration's. The target lies below B1's end level, so
//! B1 reaches it whether it has levelled off or still rises; a configuration that never reaches it
//! is censored: its time is more than its epochs and its speed-up less than B1's time over them.
//! The interval is a percentile bootstrap: with two or more seeds of both B1 and the
//! configuration, seeds are resampled with replacement within each of the two (stratified by
//! configuration) and everything is recomputed; with one seed, the curves' residuals around a
//! centred moving average are resampled in blocks of the window (a moving-block bootstrap), so the
//! interval then covers the epoch-to-epoch noise of these runs, not another seed's training. A
//! replicate in which the configuration never reaches the target counts as a speed-up of 0.
//!
//! **Interaction.** For the configurations every object of a sweep has runs of, the scores are
//! averaged over seeds into a table `y[object][configuration]` and each object's row is centred
//! (object main effects removed). The additive model `y = sum_r beta_r x_r` is fitted once for all
//! objects (common effects) and once per object; the statistic is the reduction in residual sum
//! of squares from the common to the per-object fits, `D = sum_o |P (y_o - ybar)|^2` (`P` the
//! projection onto the design's column space, `ybar` the mean row), i.e. how far the per-object
//! effect vectors spread beyond the common one. Its null distribution comes from permuting the
//! object labels within each configuration: with no interaction the centred scores of one
//! configuration are exchangeable across objects. A difference in scale between objects (one
//! object's effects twice another's) counts as an interaction.

use crate::curve;
use crate::importance::Observation;
use crate::stats;
use serde::Serialize;
use tactile_core::TactileConfig;
use tactile_core::regions::REGION_COUNT;
use tactile_core::rng::SplitMix64;

/// The share of B1's rise from its start to its end level that the speed-up's target sits at.
pub const SPEEDUP_SHARE: f64 = 0.8;

/// How the speed-up is computed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedOptions {
    /// The target as a share of B1's rise ([`SPEEDUP_SHARE`]).
    pub share: f64,
    /// The moving-average window of the curves (epochs).
    pub window: usize,
    /// Bootstrap replicates of the interval (0: none).
    pub bootstrap: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
    /// Confidence level of the interval.
    pub level: f64,
}

impl Default for SpeedOptions {
    fn default() -> Self {
        SpeedOptions { share: SPEEDUP_SHARE, window: curve::DEFAULT_WINDOW, bootstrap: 1000, seed: 0, level: 0.95 }
    }
}

/// B1's curve reduced to the speed-up's target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    /// First value of B1's mean smoothed curve.
    pub start: f64,
    /// Mean of the last [`curve::TAIL_SHARE`] of it.
    pub end: f64,
    /// `start + share x (end - start)`.
    pub level: f64,
    /// The share.
    pub share: f64,
    /// First epoch (1-based) B1's mean smoothed curve reaches `level`.
    pub baseline_epochs: usize,
    /// Epochs of B1's mean curve.
    pub epochs: usize,
}

/// B1's target from its mean smoothed curve; `None` when B1 did not rise (its end level is not
/// above its start), where a speed-up means nothing.
pub fn target(b1_mean_smoothed: &[f64], share: f64) -> Option<Target> {
    let n = b1_mean_smoothed.len();
    if n < 2 {
        return None;
    }
    let start = b1_mean_smoothed[0];
    let tail = &b1_mean_smoothed[n - curve::tail_len(n)..];
    let end = stats::mean(tail);
    if end.is_nan() || end <= start {
        return None;
    }
    let level = start + share * (end - start);
    let baseline_epochs = curve::epochs_to_reach(b1_mean_smoothed, level)?;
    Some(Target { start, end, level, share, baseline_epochs, epochs: n })
}

/// A configuration's speed against B1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Speedup {
    /// First epoch its mean smoothed curve reaches the target; `None`: never (censored).
    pub epochs_to_target: Option<usize>,
    /// Epochs of its mean curve (the censoring bound: "more than this").
    pub epochs: usize,
    /// B1's epochs to the target over this configuration's; `None` when censored.
    pub speedup: Option<f64>,
    /// When censored: the speed-up is below this (B1's epochs over this configuration's epochs).
    pub speedup_below: Option<f64>,
    /// Bootstrap percentile interval of the speed-up (censored replicates count as 0).
    pub ci: Option<(f64, f64)>,
    /// Share of the replicates in which the configuration never reached the target.
    pub censored_share: Option<f64>,
    /// What the interval resamples: `seeds` (stratified by configuration), `epoch blocks` (one
    /// seed: the runs' epoch-to-epoch noise only), or why there is none.
    pub interval: String,
}

impl Speedup {
    /// `2.1x [1.4, 3.0]`; a configuration that never reaches the target `> 150 epochs (< 0.8x)`,
    /// with an interval only where some replicate reached it; `(one seed)` after an interval that
    /// covers one seed's epoch-to-epoch noise only.
    pub fn display(&self) -> String {
        let point = match (self.speedup, self.speedup_below) {
            (Some(s), _) => format!("{s:.1}x"),
            (None, Some(b)) => format!("> {} epochs (< {b:.1}x)", self.epochs),
            _ => "-".into(),
        };
        let one_seed = if self.interval.starts_with("seeds") { "" } else { " (one seed)" };
        match self.ci {
            Some((_, hi)) if self.speedup.is_none() && hi <= 0.0 => point,
            Some((lo, hi)) => format!("{point} [{lo:.1}, {hi:.1}]{one_seed}"),
            None => point,
        }
    }
}

/// Epoch-wise mean of the smoothed curves, truncated to the shortest.
fn mean_smoothed(raw: &[&[f64]], window: usize) -> Vec<f64> {
    let sm: Vec<Vec<f64>> = raw.iter().map(|c| curve::moving_average(c, window)).collect();
    let len = sm.iter().map(Vec::len).min().unwrap_or(0);
    (0..len).map(|t| sm.iter().map(|c| c[t]).sum::<f64>() / sm.len() as f64).collect()
}

/// The speed-up of one draw: `Some(ratio)` (0 when the configuration never reaches the target),
/// `None` when B1 did not rise in it.
fn ratio(b1: &[&[f64]], c: &[&[f64]], opts: &SpeedOptions) -> Option<f64> {
    let t = target(&mean_smoothed(b1, opts.window), opts.share)?;
    Some(
        curve::epochs_to_reach(&mean_smoothed(c, opts.window), t.level)
            .map_or(0.0, |e| t.baseline_epochs as f64 / e as f64),
    )
}

/// A curve split into a centred moving average of `window` epochs and the residuals around it,
/// for the moving-block bootstrap.
struct Decomposed {
    trend: Vec<f64>,
    resid: Vec<f64>,
    block: usize,
}

impl Decomposed {
    fn of(c: &[f64], window: usize) -> Decomposed {
        let n = c.len();
        let h = window / 2;
        let mut prefix = vec![0.0; n + 1];
        for (i, x) in c.iter().enumerate() {
            prefix[i + 1] = prefix[i] + x;
        }
        let trend: Vec<f64> = (0..n)
            .map(|t| {
                let (a, b) = (t.saturating_sub(h), (t + h + 1).min(n));
                (prefix[b] - prefix[a]) / (b - a) as f64
            })
            .collect();
        let resid = c.iter().zip(&trend).map(|(x, m)| x - m).collect();
        Decomposed { trend, resid, block: window.clamp(1, n.max(1)) }
    }

    /// The trend plus residuals drawn in blocks of `window` consecutive epochs.
    fn resample(&self, rng: &mut SplitMix64) -> Vec<f64> {
        let n = self.trend.len();
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let s = rng.below(n - self.block + 1);
            for r in &self.resid[s..s + self.block] {
                if out.len() == n {
                    break;
                }
                out.push(self.trend[out.len()] + r);
            }
        }
        out
    }
}

/// The speed-up of the configuration with raw curves `c` (one per seed) against B1's `b1`, with
/// its interval; `None` when either has no curve or B1 did not rise.
pub fn speedup(b1: &[&[f64]], c: &[&[f64]], opts: &SpeedOptions) -> Option<Speedup> {
    if b1.is_empty() || c.is_empty() {
        return None;
    }
    let t = target(&mean_smoothed(b1, opts.window), opts.share)?;
    let m = mean_smoothed(c, opts.window);
    let reach = curve::epochs_to_reach(&m, t.level);
    let seeds = b1.len() >= 2 && c.len() >= 2;
    let mut rng = SplitMix64::new(opts.seed ^ 0x0073_7065_6564);
    let mut draws = Vec::with_capacity(opts.bootstrap);
    let (db, dc): (Vec<Decomposed>, Vec<Decomposed>) = if seeds {
        (Vec::new(), Vec::new())
    } else {
        (
            b1.iter().map(|x| Decomposed::of(x, opts.window)).collect(),
            c.iter().map(|x| Decomposed::of(x, opts.window)).collect(),
        )
    };
    for _ in 0..opts.bootstrap {
        let (rb, rc): (Vec<Vec<f64>>, Vec<Vec<f64>>) = if seeds {
            (
                (0..b1.len()).map(|_| b1[rng.below(b1.len())].to_vec()).collect(),
                (0..c.len()).map(|_| c[rng.below(c.len())].to_vec()).collect(),
            )
        } else {
            (db.iter().map(|d| d.resample(&mut rng)).collect(), dc.iter().map(|d| d.resample(&mut rng)).collect())
        };
        let (rb, rc): (Vec<&[f64]>, Vec<&[f64]>) =
            (rb.iter().map(Vec::as_slice).collect(), rc.iter().map(Vec::as_slice).collect());
        if let Some(r) = ratio(&rb, &rc, opts) {
            draws.push(r);
        }
    }
    let a = (1.0 - opts.level) / 2.0;
    let ci = if draws.len() >= 20 { stats::quantile(&draws, a).zip(stats::quantile(&draws, 1.0 - a)) } else { None };
    let interval = if opts.bootstrap == 0 {
        "none (no bootstrap replicates asked for)".to_string()
    } else if ci.is_none() {
        format!("none (B1 rose in only {} of {} replicates)", draws.len(), opts.bootstrap)
    } else if seeds {
        format!("seeds resampled within B1 and within the configuration ({} replicates)", draws.len())
    } else {
        format!(
            "epoch blocks of {} epochs resampled around each curve's trend ({} replicates): one seed, so the \
                epoch-to-epoch noise of these runs only, not another seed's training",
            opts.window,
            draws.len()
        )
    };
    Some(Speedup {
        epochs_to_target: reach,
        epochs: m.len(),
        speedup: reach.map(|e| t.baseline_epochs as f64 / e as f64),
        speedup_below: if reach.is_none() { Some(t.baseline_epochs as f64 / m.len().max(1) as f64) } else { None },
        ci,
        censored_share: (!draws.is_empty())
            .then(|| draws.iter().filter(|r| **r == 0.0).count() as f64 / draws.len() as f64),
        interval: if ci.is_some() { interval } else { interval.replace("none", "no interval") },
    })
}

/// The probability of improvement of one configuration over another (rliable's): the chance
/// that a run of the first, drawn at random, scores above a run of the second.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Improvement {
    /// `P(X > Y)` over every pair of seeds (ties count one half).
    pub p: f64,
    /// Percentile bootstrap interval, seeds resampled within each configuration; `None` when
    /// either has one seed.
    pub ci: Option<(f64, f64)>,
    /// Seeds of the configuration and of the one it is compared with.
    pub seeds: (usize, usize),
}

fn p_greater(x: &[f64], y: &[f64]) -> f64 {
    let s: f64 = x
        .iter()
        .map(|a| {
            y.iter()
                .map(|b| {
                    if a > b {
                        1.0
                    } else if a == b {
                        0.5
                    } else {
                        0.0
                    }
                })
                .sum::<f64>()
        })
        .sum();
    s / (x.len() * y.len()) as f64
}

/// The probability that a run with scores `x` beats one with scores `y`; `None` when either has
/// none.
pub fn improvement(x: &[f64], y: &[f64], bootstrap: usize, seed: u64, level: f64) -> Option<Improvement> {
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let ci = if x.len() >= 2 && y.len() >= 2 && bootstrap > 0 {
        let mut rng = SplitMix64::new(seed ^ 0x0070_726f_6269);
        let draws: Vec<f64> = (0..bootstrap)
            .map(|_| {
                let rx: Vec<f64> = (0..x.len()).map(|_| x[rng.below(x.len())]).collect();
                let ry: Vec<f64> = (0..y.len()).map(|_| y[rng.below(y.len())]).collect();
                p_greater(&rx, &ry)
            })
            .collect();
        let a = (1.0 - level) / 2.0;
        stats::quantile(&draws, a).zip(stats::quantile(&draws, 1.0 - a))
    } else {
        None
    };
    Some(Improvement { p: p_greater(x, y), ci, seeds: (x.len(), y.len()) })
}

/// The object x region interaction test of one sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Interaction {
    /// What it tests, in words.
    pub tests: String,
    /// The objects compared.
    pub objects: Vec<String>,
    /// Configurations with runs on every object (the rows used).
    pub configs_used: usize,
    /// Rank of the design (intercept and region indicators) on them.
    pub design_rank: usize,
    /// The reduction in residual sum of squares from common to per-object region effects.
    pub statistic: f64,
    /// `statistic / ((objects - 1) rank)` over the per-object residual mean square, where the
    /// per-object fits leave residual degrees of freedom.
    pub f: Option<f64>,
    /// Share of the region-explained variation that is object-specific: `D / (D + objects x
    /// |P ybar|^2)`.
    pub object_specific_share: f64,
    /// Permutation p-value: share of within-configuration permutations of the object labels with
    /// a statistic at least as large (counting the observed one).
    pub p_value: Option<f64>,
    /// Permutations drawn.
    pub permutations: usize,
}

/// The projection of `y` onto the column space of `[1, x_r]` over `configs`.
struct Projection {
    z: Vec<Vec<f64>>,
    pinv: stats::PseudoInverse,
}

impl Projection {
    fn of(configs: &[TactileConfig]) -> Projection {
        let z: Vec<Vec<f64>> = configs
            .iter()
            .map(|c| {
                std::iter::once(1.0).chain((0..REGION_COUNT).map(|r| if c.contains(r) { 1.0 } else { 0.0 })).collect()
            })
            .collect();
        let p = REGION_COUNT + 1;
        let mut g = vec![0.0; p * p];
        for row in &z {
            for i in 0..p {
                for j in 0..p {
                    g[i * p + j] += row[i] * row[j];
                }
            }
        }
        Projection { z, pinv: stats::PseudoInverse::of(&g, p) }
    }

    /// `|P y|^2`.
    fn explained(&self, y: &[f64]) -> f64 {
        let p = REGION_COUNT + 1;
        let zty: Vec<f64> = (0..p).map(|i| self.z.iter().zip(y).map(|(row, v)| row[i] * v).sum()).collect();
        self.pinv.form(&zty, &zty)
    }
}

/// `sum_o |P (y_o - ybar)|^2` and `|P ybar|^2` of a table `y[object][config]`.
fn reduction(proj: &Projection, y: &[Vec<f64>]) -> (f64, f64) {
    let c = y[0].len();
    let ybar: Vec<f64> = (0..c).map(|j| y.iter().map(|row| row[j]).sum::<f64>() / y.len() as f64).collect();
    let d = y.iter().map(|row| proj.explained(&row.iter().zip(&ybar).map(|(a, b)| a - b).collect::<Vec<_>>())).sum();
    (d, proj.explained(&ybar))
}

/// The interaction test on `per_object` scores (object name, its runs); `Err` says why it
/// cannot be computed (fewer than two objects, too few shared configurations).
pub fn interaction(
    per_object: &[(String, Vec<Observation>)],
    permutations: usize,
    seed: u64,
) -> Result<Interaction, String> {
    if per_object.len() < 2 {
        return Err(format!(
            "the object x region interaction needs two or more objects; there is {}",
            per_object.len()
        ));
    }
    let mut shared: Vec<TactileConfig> = per_object[0].1.iter().map(|o| o.config).filter(|c| !c.is_empty()).collect();
    shared.sort();
    shared.dedup();
    shared.retain(|c| per_object.iter().all(|(_, obs)| obs.iter().any(|o| o.config == *c)));
    let proj = Projection::of(&shared);
    let rank = proj.pinv.rank;
    if shared.len() <= rank.max(2) {
        return Err(format!(
            "the object x region interaction needs more configurations shared by every object than the design's rank \
                ({rank}); {} are shared: run the same design on every object",
            shared.len()
        ));
    }
    let mut y: Vec<Vec<f64>> = per_object
        .iter()
        .map(|(_, obs)| {
            let row: Vec<f64> = shared
                .iter()
                .map(|c| {
                    let v: Vec<f64> = obs.iter().filter(|o| o.config == *c).map(|o| o.score).collect();
                    stats::mean(&v)
                })
                .collect();
            let m = stats::mean(&row);
            row.into_iter().map(|v| v - m).collect()
        })
        .collect();
    if y.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the object x region interaction: a score is not a finite number".into());
    }
    let (d, common) = reduction(&proj, &y);
    let (objects, configs) = (y.len(), shared.len());
    let total: f64 = y.iter().flatten().map(|v| v * v).sum();
    let rss_per_object = (total - objects as f64 * common - d).max(0.0);
    let df2 = objects * (configs - rank);
    let df1 = (objects - 1) * (rank - 1).max(1);
    let f = (df2 > 0 && rss_per_object > 0.0).then(|| (d / df1 as f64) / (rss_per_object / df2 as f64));
    let mut rng = SplitMix64::new(seed ^ 0x0069_6e74_6572);
    let mut at_least = 0;
    for _ in 0..permutations {
        for j in 0..configs {
            let mut col: Vec<f64> = y.iter().map(|row| row[j]).collect();
            rng.shuffle(&mut col);
            for (row, v) in y.iter_mut().zip(col) {
                row[j] = v;
            }
        }
        if reduction(&proj, &y).0 >= d * (1.0 - 1e-12) {
            at_least += 1;
        }
    }
    Ok(Interaction {
        tests: "whether region importance depends on the object: per-object region effects against common ones, on \
            the configurations every object ran, each object's scores centred"
            .into(),
        objects: per_object.iter().map(|(n, _)| n.clone()).collect(),
        configs_used: configs,
        design_rank: rank,
        statistic: d,
        f,
        object_specific_share: if d + objects as f64 * common > 0.0 { d / (d + objects as f64 * common) } else { 0.0 },
        p_value: (permutations > 0).then(|| (1 + at_least) as f64 / (1 + permutations) as f64),
        permutations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate;

    fn rise(n: usize, level: f64, tau: f64) -> Vec<f64> {
        (1..=n).map(|e| level * (1.0 - (-(e as f64) / tau).exp())).collect()
    }

    fn opts() -> SpeedOptions {
        SpeedOptions { bootstrap: 200, window: 10, ..SpeedOptions::default() }
    }

    #[test]
    fn speedup_on_a_plateau_is_the_ratio_of_times_to_80_percent() {
        // Both level off at 10 long before the end: the study's "epochs to B1's final value" is
        // wherever the plateau first touches its last value; 80 % of the rise is on the rise.
        let b1 = rise(600, 10.0, 60.0);
        let c = rise(600, 10.0, 20.0);
        let s = speedup(&[&b1], &[&c], &opts()).expect("a speed-up");
        let sm_b = curve::moving_average(&b1, 10);
        let t = target(&sm_b, 0.8).expect("target");
        assert!((t.end - 10.0).abs() < 0.01 && t.baseline_epochs > 90 && t.baseline_epochs < 110, "{t:?}");
        let sp = s.speedup.expect("reached");
        assert!((sp - 3.0).abs() < 0.3, "time constants 60 vs 20: about 3x, found {sp}");
        let (lo, hi) = s.ci.expect("block interval");
        assert!(lo <= sp && sp <= hi, "{s:?}");
        assert!(s.interval.contains("epoch blocks"), "{}", s.interval);
        assert_eq!(s.display().split(' ').next(), Some(format!("{sp:.1}x").as_str()));
    }

    #[test]
    fn speedup_while_b1_still_rises_is_not_the_run_length() {
        // B1 still rises at the end (tau = 400 over 300 epochs): its last value is first reached at
        // the last epoch, so the old speed-up was 300 / t. The target sits below B1's end level.
        let b1 = rise(300, 10.0, 400.0);
        let c = rise(300, 10.0, 100.0);
        let t = target(&curve::moving_average(&b1, 10), 0.8).expect("target");
        assert!(t.baseline_epochs < 300, "B1 reaches 80 % of its rise before its end: {t:?}");
        let s = speedup(&[&b1], &[&c], &opts()).expect("speed-up");
        assert!(
            s.speedup.expect("reached") > 1.0
                && s.speedup.expect("reached") < 300.0 / s.epochs_to_target.expect("reached") as f64
        );
    }

    #[test]
    fn a_configuration_that_never_reaches_the_target_is_censored() {
        let b1 = rise(300, 10.0, 30.0);
        let never = rise(300, 5.0, 30.0);
        let s = speedup(&[&b1], &[&never], &opts()).expect("speed-up");
        assert_eq!((s.epochs_to_target, s.speedup), (None, None));
        let below = s.speedup_below.expect("a bound");
        assert_eq!(s.display(), format!("> 300 epochs (< {below:.1}x)"), "never reached: no [0.0, 0.0] interval");
        assert_eq!(s.censored_share, Some(1.0));
        assert!(target(&[3.0; 50], 0.8).is_none(), "a B1 that does not rise gives no target");
    }

    #[test]
    fn several_seeds_give_a_seed_interval_that_covers_the_spread() {
        let b1: Vec<Vec<f64>> = [55.0, 60.0, 65.0].iter().map(|tau| rise(600, 10.0, *tau)).collect();
        let c: Vec<Vec<f64>> = [15.0, 20.0, 30.0].iter().map(|tau| rise(600, 10.0, *tau)).collect();
        let (b, cc): (Vec<&[f64]>, Vec<&[f64]>) =
            (b1.iter().map(Vec::as_slice).collect(), c.iter().map(Vec::as_slice).collect());
        let s = speedup(&b, &cc, &opts()).expect("speed-up");
        let (lo, hi) = s.ci.expect("interval");
        assert!(s.interval.starts_with("seeds"), "{}", s.interval);
        assert!(lo < 2.6 && hi > 3.2 && lo < hi, "the seeds' times spread from about 2x to 4x: [{lo}, {hi}]");
    }

    #[test]
    fn probability_of_improvement_counts_pairs_of_seeds() {
        let p = improvement(&[3.0, 4.0, 5.0], &[1.0, 2.0, 2.5], 200, 0, 0.95).expect("p");
        assert_eq!((p.p, p.seeds), (1.0, (3, 3)));
        assert_eq!(p.ci, Some((1.0, 1.0)), "every resample of these seeds has X above Y");
        let q = improvement(&[1.0, 3.0], &[2.0, 2.0], 200, 0, 0.95).expect("p");
        assert_eq!(q.p, 0.5);
        let (lo, hi) = q.ci.expect("two seeds each");
        assert!(lo == 0.0 && hi == 1.0, "[{lo}, {hi}]");
        let one = improvement(&[2.0], &[2.0], 200, 0, 0.95).expect("p");
        assert_eq!((one.p, one.ci), (0.5, None), "ties count one half; one seed gives no interval");
        assert!(improvement(&[], &[1.0], 10, 0, 0.95).is_none());
    }

    fn objects(betas: [[f64; REGION_COUNT]; 2], rng: &mut SplitMix64) -> Vec<(String, Vec<Observation>)> {
        let configs = simulate::subsets(5, 38, 0);
        betas
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let mut obs = simulate::sweep(&configs, 1, b, simulate::Noise::study(5.0), rng);
                for o in &mut obs {
                    o.score += 5.0 * i as f64; // objects differ in level: not an interaction
                }
                (format!("object{i}"), obs)
            })
            .collect()
    }

    #[test]
    fn the_interaction_test_holds_its_level_and_finds_planted_differences() {
        let same = simulate::scaled(simulate::STUDY_SHAPE, 5);
        let other = simulate::scaled(simulate::even_shape(), 5);
        let mut rng = SplitMix64::new(7);
        let (sweeps, perms) = (20, 199);
        let (mut small_null, mut small_alt) = (0, 0);
        for s in 0..sweeps {
            let p0 = interaction(&objects([same, same], &mut rng), perms, s).expect("test").p_value.expect("p");
            let p1 = interaction(&objects([same, other], &mut rng), perms, s).expect("test").p_value.expect("p");
            small_null += usize::from(p0 < 0.05);
            small_alt += usize::from(p1 < 0.05);
        }
        eprintln!(
            "interaction test, {sweeps} simulated sweeps (2 objects x 38 configurations, 5 % seed noise): p < 0.05 in \
                {small_null} with identical effects, {small_alt} with different ones"
        );
        assert!(small_null <= 3, "identical effects: p < 0.05 in {small_null} of {sweeps} sweeps");
        assert!(small_alt >= 17, "different effects: p < 0.05 in only {small_alt} of {sweeps} sweeps");
        let one = objects([same, same], &mut rng);
        assert!(interaction(&one[..1], 10, 0).expect_err("one object").contains("two or more objects"));
    }

    /// A run of `config` planned for 200 epochs with a curve rising to `level` with time constant `tau`.
    fn run(
        config: TactileConfig,
        label: &str,
        seed: u64,
        role: crate::sweep::Role,
        level: f64,
        tau: f64,
    ) -> crate::sweep::RunData {
        crate::sweep::RunData {
            run_id: format!("{label}-{seed}"),
            config,
            label: label.into(),
            seed,
            done: true,
            status: "done".into(),
            epochs_total: 200,
            curve: Some(rise(200, level, tau)),
            result_score: None,
            problem: None,
            result_score_kind: None,
            role,
            torn_metrics_line: None,
        }
    }

    fn experiment(sweep: &str, object: &str, runs: Vec<crate::sweep::RunData>) -> crate::sweep::Experiment {
        crate::sweep::Experiment {
            name: format!("{sweep}/{object}"),
            sweep: sweep.into(),
            object: object.into(),
            runs,
            touch: None,
            regime: None,
            sensing: None,
        }
    }

    /// B1, B2 (a baseline), the four latitude rows, and 24 subsets configurations whose level
    /// follows `beta`.
    fn study_like(sweep: &str, object: &str, beta: &[f64; REGION_COUNT]) -> crate::sweep::Experiment {
        use crate::sweep::Role;
        let mut runs = vec![run(TactileConfig::NONE, "B1", 0, Role::Baseline, 10.0, 60.0)];
        let b2 = TactileConfig::from_names(["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]).unwrap();
        runs.push(run(b2, "B2", 0, Role::Baseline, 40.0, 20.0));
        for (l, c) in tactile_core::design::latitude_groups(tactile_core::regions::index_of("THprox")) {
            if c == b2 {
                continue; // the distal row is B2
            }
            runs.push(run(c, l.as_str(), 0, Role::Latitude, 50.0, 20.0));
        }
        for c in simulate::subsets(5, 24, 3) {
            if c == b2 {
                continue;
            }
            runs.push(run(c, &c.to_string(), 0, Role::Importance, simulate::truth(c, beta), 20.0));
        }
        experiment(sweep, object, runs)
    }

    #[test]
    fn table_two_holds_only_importance_designs_and_the_report_tests_the_claims() {
        use crate::report::{ReportOptions, analyze};
        let beta = simulate::scaled(simulate::STUDY_SHAPE, 5);
        let other = simulate::scaled(simulate::even_shape(), 5);
        let mut explicit = study_like("shapes", "cube", &beta);
        explicit.runs.retain(|r| r.role != crate::sweep::Role::Importance);
        for r in &mut explicit.runs {
            if r.role == crate::sweep::Role::Latitude {
                r.role = crate::sweep::Role::Listed;
            }
        }
        let mut tennis = study_like("s", "tennis", &beta);
        // One run stopped early: flagged, not silently compared.
        tennis.runs[1].curve.as_mut().unwrap().truncate(30);
        let exps = vec![tennis, study_like("s", "golf", &other), explicit];
        let opts = ReportOptions {
            importance: crate::importance::ImportanceOptions { bootstrap: 99, ..Default::default() },
            ..ReportOptions::default()
        };
        let rep = analyze(&exps, &opts).expect("report");
        let t = &rep.experiments[0];
        let designed = exps[0].runs.iter().filter(|r| r.role == crate::sweep::Role::Importance).count();
        assert!(t.importance_design);
        assert_eq!(
            t.importance.as_ref().unwrap().additive.runs_used,
            designed,
            "B2 and the latitude rows are not in the importance runs"
        );
        assert!(
            !rep.experiments[2].importance_design && rep.experiments[2].importance.is_some(),
            "an explicit sweep still has its own analysis"
        );
        assert_eq!(
            rep.table2.header,
            vec!["region", "s (tennis)", "s (golf)"],
            "no Table II column for the sweep without an importance design"
        );
        assert!(rep.table2.rows.iter().any(|r| r[0] == "range permutation p"), "the range's test is in Table II");
        // Short curves are flagged with what is short.
        assert_eq!(t.short_curves.len(), 1, "{:?}", t.short_curves);
        assert_eq!(t.short_curves[0].label, "B2");
        assert!(
            t.notes
                .iter()
                .any(|n| n.contains("30 of 200 planned epochs")
                    && n.contains("fewer than the 50-epoch smoothing window")),
            "{:?}",
            t.notes
        );
        // The speed-up: B2 rises three times faster than B1; the latitude rows too.
        let b2 = t.configs.iter().find(|c| c.label == "B2").unwrap();
        assert!(b2.speed.is_some() && b2.speedup.is_some(), "{b2:?}");
        let imp = b2.improvement_over_b1.as_ref().expect("against B1");
        assert_eq!(
            (imp.p, imp.ci, imp.seeds),
            (1.0, None, (1, 1)),
            "B2 ends above B1; one seed each gives no interval"
        );
        assert!(
            t.configs.iter().find(|c| c.label == "B1").unwrap().improvement_over_b1.is_none(),
            "B1 is not compared with itself"
        );
        let distal = t.configs.iter().find(|c| c.label == "middle").unwrap();
        let sp = distal.speedup.expect("reached");
        assert!(sp > 1.5, "{distal:?}");
        // Tennis and golf have different planted effects: the interaction is found; the
        // single-object explicit sweep is not tested.
        assert_eq!(rep.interactions.len(), 1, "{:?}", rep.interactions);
        let i = rep.interactions[0].test.as_ref().expect("tested");
        assert_eq!(i.objects, vec!["tennis", "golf"]);
        assert!(i.p_value.unwrap() < 0.05, "{i:?}");
        let text = crate::report::interaction_sentence(&rep.interactions[0]);
        assert!(text.contains("permutation p = 0.010"), "{text}");
    }
}
