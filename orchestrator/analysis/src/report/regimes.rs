//! Touch across observation regimes: does a configuration's gain over B1 change as vision gets
//! poorer? One test of the regime x touch interaction, not a verdict per regime.
//!
//! A sweep whose plan has `[[regime]]` tables runs every configuration under each regime with the
//! same seeds. Within a regime, a configuration's gain is paired by seed: `d_s = score(config, s)
//! - score(B1, s)`, and the gain is the mean of `d_s` with a 95 % t-interval over the seeds both
//! finished (the Welch interval of the unpaired difference is given beside it). Across regimes
//! (in plan order, e.g. vision poorer in steps) two statistics of the `d` values:
//!
//! - **trend**: the least-squares slope of `d` on the regime's position (0, 1, 2, ...): how much
//!   the gain changes per step along the regimes, with a t-interval (`n - 2` degrees of freedom)
//!   and a permutation p-value;
//! - **heterogeneity**: the between-regime sum of squares of the mean gains, `sum_g n_g (dbar_g -
//!   dbar)^2`, with a permutation p-value.
//!
//! The permutations shuffle the `d` values across regimes (regime sizes kept): with no
//! interaction the gain has one distribution in every regime, so they are exchangeable.

use super::findings::{ConfigSummary, ExperimentReport, Level, Permuted, RegimeGain, Table, TouchAcrossRegimes, Trend};
use crate::stats;
use tactile_core::rng::SplitMix64;

impl Level {
    /// The mean of `v` with its 95 % t-interval and sd.
    pub(crate) fn of(v: &[f64]) -> Level {
        let (mean, ci) = stats::mean_ci(v);
        Level { mean, ci, seeds: v.len(), sd: stats::sd(v) }
    }
}

pub(crate) fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 3 {
        return None;
    }
    let (ma, mb) = (stats::mean(a), stats::mean(b));
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let (va, vb): (f64, f64) = (a.iter().map(|x| (x - ma).powi(2)).sum(), b.iter().map(|y| (y - mb).powi(2)).sum());
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

pub(crate) fn row(regime: &str, b1: &ConfigSummary, c: &ConfigSummary) -> (RegimeGain, Vec<f64>) {
    let scores = |s: &ConfigSummary| s.seed_scores.iter().map(|x| x.score).collect::<Vec<f64>>();
    let (vb, vc) = (scores(b1), scores(c));
    let pairs = c.paired_with(b1);
    let seeds: Vec<u64> = pairs.iter().map(|p| p.0).collect();
    let (pb, pa): (Vec<f64>, Vec<f64>) = pairs.iter().map(|p| (p.1, p.2)).unzip();
    let d: Vec<f64> = pa.iter().zip(&pb).map(|(a, b)| a - b).collect();
    let welch = (vb.len() >= 2 && vc.len() >= 2).then(|| {
        let var = |v: &[f64]| stats::sd(v).powi(2) / v.len() as f64;
        let diff = stats::mean(&vc) - stats::mean(&vb);
        let h = stats::welch_half_width(var(&vb), (vb.len() - 1) as f64, var(&vc), (vc.len() - 1) as f64);
        (diff, (diff - h, diff + h))
    });
    let gain = RegimeGain {
        regime: regime.to_string(),
        b1: Level::of(&vb),
        config: Level::of(&vc),
        paired: (!d.is_empty()).then(|| Level::of(&d)),
        paired_seeds: seeds,
        welch,
        seed_correlation: correlation(&pa, &pb),
        improvement: c.improvement_over_b1.clone(),
        speedup: c.speed.clone(),
    };
    (gain, d)
}

/// The slope of `d` on `x` and its residual variance estimate.
pub(crate) fn slope(x: &[f64], d: &[f64]) -> (f64, f64, f64) {
    let (mx, md) = (stats::mean(x), stats::mean(d));
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let b = if sxx > 0.0 { x.iter().zip(d).map(|(a, y)| (a - mx) * (y - md)).sum::<f64>() / sxx } else { 0.0 };
    let rss: f64 = x.iter().zip(d).map(|(a, y)| (y - md - b * (a - mx)).powi(2)).sum();
    (b, rss, sxx)
}

pub(crate) fn between(groups: &[usize], d: &[f64], count: usize) -> f64 {
    let m = stats::mean(d);
    (0..count)
        .map(|g| {
            let v: Vec<f64> = d.iter().zip(groups).filter(|(_, k)| **k == g).map(|(x, _)| *x).collect();
            if v.is_empty() { 0.0 } else { v.len() as f64 * (stats::mean(&v) - m).powi(2) }
        })
        .sum()
}

/// The trend and heterogeneity tests of paired gains `per[g]` (regime `g` in order).
pub fn tests(per: &[Vec<f64>], permutations: usize, seed: u64) -> (Option<Trend>, Option<Permuted>) {
    let groups: Vec<usize> = per.iter().enumerate().flat_map(|(g, v)| std::iter::repeat_n(g, v.len())).collect();
    let mut d: Vec<f64> = per.iter().flatten().copied().collect();
    let filled = per.iter().filter(|v| !v.is_empty()).count();
    if filled < 2 || d.len() < 3 || d.iter().any(|v| !v.is_finite()) {
        return (None, None);
    }
    let x: Vec<f64> = groups.iter().map(|g| *g as f64).collect();
    let (b, rss, sxx) = slope(&x, &d);
    let n = d.len();
    let ci = (n > 2 && sxx > 0.0).then(|| {
        let h = stats::t975(n - 2) * (rss / (n - 2) as f64 / sxx).sqrt();
        (b - h, b + h)
    });
    let q = between(&groups, &d, per.len());
    let mut rng = SplitMix64::new(seed ^ 0x7265_6769_6d65);
    let (mut at_b, mut at_q) = (0usize, 0usize);
    for _ in 0..permutations {
        rng.shuffle(&mut d);
        if slope(&x, &d).0.abs() >= b.abs() * (1.0 - 1e-12) {
            at_b += 1;
        }
        if between(&groups, &d, per.len()) >= q * (1.0 - 1e-12) {
            at_q += 1;
        }
    }
    let p = |k: usize| (1 + k) as f64 / (1 + permutations) as f64;
    (
        Some(Trend { slope: b, ci, test: Permuted { statistic: b, p_value: p(at_b), permutations } }),
        Some(Permuted { statistic: q, p_value: p(at_q), permutations }),
    )
}

pub(crate) fn interval(ci: Option<(f64, f64)>) -> String {
    ci.map_or_else(|| "no interval".to_string(), |(lo, hi)| format!("[{lo:+.2}, {hi:+.2}]"))
}

pub(crate) fn sentence(t: &TouchAcrossRegimes, regimes: &str) -> String {
    let per: Vec<String> = t
        .rows
        .iter()
        .map(|r| match &r.paired {
            Some(p) => format!("{} {:+.2} {} ({} seeds)", r.regime, p.mean, interval(p.ci), p.seeds),
            None => format!("{} not measured", r.regime),
        })
        .collect();
    let mut s = format!("{} - B1, paired by seed (95 % t-intervals): {}", t.label, per.join("; "));
    match &t.trend {
        Some(tr) => {
            let verdict = match tr.ci {
                Some((lo, _)) if lo > 0.0 => "the gain grows along the regimes",
                Some((_, hi)) if hi < 0.0 => "the gain shrinks along the regimes",
                _ => "a change of the gain along the regimes is not told apart from none",
            };
            s += &format!(
                ". Along the regimes ({regimes}) the gain changes by {:+.2} {} per step (permutation p = {:.3}): {verdict}",
                tr.slope,
                interval(tr.ci),
                tr.test.p_value
            );
        }
        None => s += ". The change along the regimes needs paired gains in two or more regimes",
    }
    if let Some(h) = &t.heterogeneity {
        s += &format!("; the regimes' gains differ at all with permutation p = {:.3}", h.p_value);
    }
    s
}

/// For every sweep and object with two or more regimes, every configuration with touch that runs
/// in two or more of them, against the B1 of each regime.
pub fn across(reports: &[ExperimentReport], permutations: usize, seed: u64) -> Vec<TouchAcrossRegimes> {
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for r in reports.iter().filter(|r| r.regime.is_some()) {
        if !keys.contains(&(r.sweep.as_str(), r.object.as_str())) {
            keys.push((r.sweep.as_str(), r.object.as_str()));
        }
    }
    let mut out = Vec::new();
    for (sweep, object) in keys {
        let exps: Vec<&ExperimentReport> =
            reports.iter().filter(|r| r.sweep == sweep && r.object == object && r.regime.is_some()).collect();
        if exps.len() < 2 {
            continue;
        }
        let names: Vec<&str> = exps.iter().filter_map(|e| e.regime.as_deref()).collect();
        let mut labels: Vec<(&str, &str)> = Vec::new();
        for e in &exps {
            for c in e.configs.iter().filter(|c| !c.regions.is_empty()) {
                if !labels.iter().any(|(id, _)| *id == c.config) {
                    labels.push((c.config.as_str(), c.label.as_str()));
                }
            }
        }
        for (id, label) in labels {
            let mut rows = Vec::new();
            let mut per = Vec::new();
            for e in &exps {
                let (Some(b1), Some(c)) = (e.b1(), e.configs.iter().find(|c| c.config == id)) else { continue };
                let (r, d) = row(e.regime.as_deref().unwrap_or_default(), b1, c);
                rows.push(r);
                per.push(d);
            }
            if rows.len() < 2 {
                continue;
            }
            let (trend, heterogeneity) = tests(&per, permutations, seed);
            let mut t = TouchAcrossRegimes {
                sweep: sweep.into(),
                object: object.into(),
                label: label.into(),
                config: id.into(),
                rows,
                trend,
                heterogeneity,
                sentence: String::new(),
            };
            t.sentence = sentence(&t, &names.join(" → "));
            out.push(t);
        }
    }
    out
}

/// A number for a CSV cell (4 decimals), empty when there is none.
pub(crate) fn num(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map_or_else(String::new, |x| format!("{x:.4}"))
}

/// Every row of every comparison as one table (numbers in their own columns, for CSV).
pub fn table(all: &[TouchAcrossRegimes]) -> Table {
    let lo = |ci: Option<(f64, f64)>| num(ci.map(|c| c.0));
    let hi = |ci: Option<(f64, f64)>| num(ci.map(|c| c.1));
    let mut rows = Vec::new();
    for t in all {
        for r in &t.rows {
            let p = r.paired.as_ref();
            let imp = r.improvement.as_ref();
            let sp = r.speedup.as_ref();
            rows.push(vec![
                t.sweep.clone(),
                t.object.clone(),
                t.label.clone(),
                r.regime.clone(),
                num(Some(r.b1.mean)),
                lo(r.b1.ci),
                hi(r.b1.ci),
                r.b1.seeds.to_string(),
                num(Some(r.config.mean)),
                lo(r.config.ci),
                hi(r.config.ci),
                r.config.seeds.to_string(),
                num(p.map(|p| p.mean)),
                lo(p.and_then(|p| p.ci)),
                hi(p.and_then(|p| p.ci)),
                r.paired_seeds.len().to_string(),
                num(r.welch.map(|w| w.0)),
                lo(r.welch.map(|w| w.1)),
                hi(r.welch.map(|w| w.1)),
                num(r.seed_correlation),
                num(imp.map(|i| i.p)),
                lo(imp.and_then(|i| i.ci)),
                hi(imp.and_then(|i| i.ci)),
                sp.map_or_else(String::new, |s| s.display()),
                num(sp.and_then(|s| s.speedup)),
                lo(sp.and_then(|s| s.ci)),
                hi(sp.and_then(|s| s.ci)),
            ]);
        }
    }
    let header = [
        "sweep",
        "object",
        "config",
        "regime",
        "b1",
        "b1_lo",
        "b1_hi",
        "b1_seeds",
        "score",
        "score_lo",
        "score_hi",
        "seeds",
        "gain_paired",
        "gain_lo",
        "gain_hi",
        "paired_seeds",
        "gain_welch",
        "welch_lo",
        "welch_hi",
        "seed_correlation",
        "p_improvement",
        "p_improvement_lo",
        "p_improvement_hi",
        "speedup_shown",
        "speedup",
        "speedup_lo",
        "speedup_hi",
    ];
    Table {
        caption: "Touch across regimes: each configuration's score and its gain over B1 per regime (gain paired by \
            seed with a 95 % t-interval; the unpaired difference with its Welch interval; the probability of improvement with its bootstrap interval; the convergence speed-up with its bootstrap interval over seeds)".into(),
        header: header.map(String::from).to_vec(),
        rows,
    }
}

/// The trend tests as one table.
pub fn trend_table(all: &[TouchAcrossRegimes]) -> Table {
    let rows = all
        .iter()
        .map(|t| {
            let tr = t.trend.as_ref();
            vec![
                t.sweep.clone(),
                t.object.clone(),
                t.label.clone(),
                t.rows.iter().map(|r| r.regime.as_str()).collect::<Vec<_>>().join(" > "),
                num(tr.map(|x| x.slope)),
                num(tr.and_then(|x| x.ci).map(|c| c.0)),
                num(tr.and_then(|x| x.ci).map(|c| c.1)),
                num(tr.map(|x| x.test.p_value)),
                num(t.heterogeneity.as_ref().map(|h| h.p_value)),
                tr.map_or(0, |x| x.test.permutations).to_string(),
            ]
        })
        .collect();
    Table {
        caption: "Does the gain change along the regimes? Least-squares slope of the paired gains on the regime's \
            position (per step, 95 % t-interval), its permutation p-value, and the permutation p-value of any difference between the regimes".into(),
        header: ["sweep", "object", "config", "regimes", "slope", "slope_lo", "slope_hi", "trend_p", "heterogeneity_p", "permutations"].map(String::from).to_vec(),
        rows,
    }
}

/// The paired gains of one comparison as a forest plot (one row per regime).
pub fn forest(t: &TouchAcrossRegimes, score_meaning: &str) -> crate::plots::RankPlot {
    crate::plots::RankPlot {
        title: format!(
            "{} - B1 per regime ({}{})",
            t.label,
            t.sweep,
            if t.object.is_empty() { String::new() } else { format!(", {}", t.object) }
        ),
        x_label: format!("gain over B1 on the score, paired by seed ({score_meaning})"),
        footnote: format!(
            "points: mean gain over the seeds both finished; bars: 95 % t-interval over seeds. {}",
            t.sentence
        ),
        top_k: 0,
        rows: t
            .rows
            .iter()
            .map(|r| crate::plots::RankRow {
                name: r.regime.clone(),
                effect: r.paired.as_ref().map(|p| p.mean),
                ci: r.paired.as_ref().and_then(|p| p.ci),
                rank_set: None,
                p_top_k: None,
                note: None,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_growing_gain_has_a_positive_slope_and_a_small_p() {
        // Gains 0, 1, 2 per regime with seed noise: slope 1 per step.
        let noise = [0.1, -0.1, 0.05, -0.05, 0.0];
        let per: Vec<Vec<f64>> = (0..3).map(|g| noise.iter().map(|e| g as f64 + e).collect()).collect();
        let (trend, het) = tests(&per, 999, 1);
        let t = trend.expect("a trend");
        assert!((t.slope - 1.0).abs() < 1e-9, "{t:?}");
        let (lo, hi) = t.ci.expect("an interval");
        assert!(lo > 0.8 && hi < 1.2, "{t:?}");
        assert!(t.test.p_value < 0.01 && het.expect("a test").p_value < 0.01);
    }

    #[test]
    fn a_constant_gain_is_not_a_trend() {
        let per = vec![vec![1.0, 2.0, 0.5, 1.5, 1.2], vec![1.1, 0.4, 2.1, 1.3, 0.9], vec![0.8, 1.6, 1.4, 1.0, 1.9]];
        let (trend, het) = tests(&per, 999, 1);
        let t = trend.expect("a trend");
        let (lo, hi) = t.ci.expect("an interval");
        assert!(lo < 0.0 && hi > 0.0, "{t:?}");
        assert!(t.test.p_value > 0.2 && het.expect("a test").p_value > 0.2, "{t:?}");
        // By hand: regime means 1.24, 1.16, 1.34; the slope is (1.34 - 1.24) / 2 = 0.05.
        assert!((t.slope - 0.05).abs() < 1e-9, "{t:?}");
    }

    #[test]
    fn one_regime_or_too_few_gains_test_nothing() {
        assert_eq!(tests(&[vec![1.0, 2.0, 3.0]], 99, 0), (None, None));
        assert_eq!(tests(&[vec![1.0], vec![]], 99, 0), (None, None));
        assert!(correlation(&[1.0, 2.0], &[2.0, 1.0]).is_none());
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap() - 1.0).abs() < 1e-12);
    }
}
