//! The answer of an experiment in a few lines, for the top of the report: does touch help
//! (B2 against B1, with an interval over seeds), how much faster it learns (the convergence
//! speed-up with its interval), which regions matter most (with their plausible ranks), and
//! "not significant at this budget" wherever the intervals say so.

use super::findings::{ConfigSummary, ExperimentReport, Headline, Progress, TouchEffect};
use crate::stats;
use tactile_core::TactileConfig;

/// A configuration's scores as the headline uses them: the mean over seeds, its 95 %
/// t-interval (two or more seeds) and the seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scores {
    /// Mean score over seeds.
    pub mean: f64,
    /// Its 95 % t-interval.
    pub ci: Option<(f64, f64)>,
    /// Seeds.
    pub seeds: usize,
}

impl Scores {
    /// Of a configuration's summary.
    pub fn of(c: &ConfigSummary) -> Scores {
        Scores { mean: c.score, ci: c.score_ci, seeds: c.runs }
    }

    /// Of per-seed scores.
    pub fn from_values(v: &[f64]) -> Scores {
        let (mean, ci) = stats::mean_ci(v);
        Scores { mean, ci, seeds: v.len() }
    }

    /// The variance of the mean (the t-interval's half-width over `t975(n - 1)` is its
    /// standard error), with two or more seeds.
    fn var_of_mean(&self) -> Option<f64> {
        self.ci.filter(|_| self.seeds >= 2).map(|(lo, hi)| ((hi - lo) / 2.0 / stats::t975(self.seeds - 1)).powi(2))
    }
}

/// B1 (no touch, or labelled B1) and B2 (labelled B2, or the five fingertips) of an experiment.
pub(crate) fn baselines(e: &ExperimentReport) -> (Option<&ConfigSummary>, Option<&ConfigSummary>) {
    let fingertips = TactileConfig::from_names(["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]).ok().map(|c| c.id());
    let b1 = e.b1();
    let b2 = e
        .configs
        .iter()
        .find(|c| c.label == "B2")
        .or_else(|| e.configs.iter().find(|c| Some(&c.config) == fingertips.as_ref()));
    (b1, b2)
}

/// B2 minus B1 with a 95 % Welch interval when both have two or more seeds.
pub fn touch_effect(b1: Scores, b2: Scores, score_meaning: &str) -> TouchEffect {
    let (m1, v1, n1) = (b1.mean, b1.var_of_mean(), b1.seeds);
    let (m2, v2, n2) = (b2.mean, b2.var_of_mean(), b2.seeds);
    let d = m2 - m1;
    let ci = match (v1, v2) {
        (Some(v1), Some(v2)) => {
            let h = stats::welch_half_width(v1, (n1 - 1) as f64, v2, (n2 - 1) as f64);
            Some((d - h, d + h))
        }
        _ => None,
    };
    let significant = ci.is_some_and(|(lo, hi)| lo > 0.0 || hi < 0.0);
    let sentence = match ci {
        Some((lo, hi)) => format!(
            "B2 (fingertips) - B1 (no touch): {d:+.2} [{lo:+.2}, {hi:+.2}] on the score ({score_meaning}; 95 % Welch \
                interval over {n2} and {n1} seeds): {}",
            if significant {
                if d > 0.0 { "touch helps at this budget" } else { "touch hurts at this budget" }
            } else {
                "not significant at this budget"
            }
        ),
        None => format!(
            "B2 (fingertips) - B1 (no touch): {d:+.2} on the score ({score_meaning}); not significant at this budget: \
                with {} seed(s) of B2 and {} of B1 there is no interval over seeds, and the difference cannot be told from seed-to-seed variation (add seeds)",
            n2, n1
        ),
    };
    TouchEffect { difference: d, ci, seeds: (n1, n2), significant, sentence, paired_seeds: Vec::new() }
}

/// B2 minus B1 paired by seed: `pairs` holds (seed, B1's score, B2's score) for the seeds both
/// finished (two or more); the difference is the mean of the per-seed differences with its 95 %
/// t-interval. The plans run the same seeds in every configuration, so a seed's shared network
/// initialisation and environment draws cancel (docs/analysis.md, "Variance you can buy down").
pub fn touch_effect_paired(pairs: &[(u64, f64, f64)], seeds: (usize, usize), score_meaning: &str) -> TouchEffect {
    let d: Vec<f64> = pairs.iter().map(|(_, b1, b2)| b2 - b1).collect();
    let (mean, ci) = stats::mean_ci(&d);
    let significant = ci.is_some_and(|(lo, hi)| lo > 0.0 || hi < 0.0);
    let sentence = match ci {
        Some((lo, hi)) => format!(
            "B2 (fingertips) - B1 (no touch): {mean:+.2} [{lo:+.2}, {hi:+.2}] on the score ({score_meaning}; 95 % \
                t-interval of the differences paired by seed, over {} seeds): {}",
            d.len(),
            if significant {
                if mean > 0.0 { "touch helps at this budget" } else { "touch hurts at this budget" }
            } else {
                "not significant at this budget"
            }
        ),
        None => format!(
            "B2 (fingertips) - B1 (no touch): {mean:+.2} on the score ({score_meaning}); not significant at this budget: one paired seed (add seeds)"
        ),
    };
    TouchEffect {
        difference: mean,
        ci,
        seeds,
        significant,
        sentence,
        paired_seeds: pairs.iter().map(|p| p.0).collect(),
    }
}

/// The speed-up of B2 over B1 in words.
fn speedup_sentence(b2: Option<&ConfigSummary>, e: &ExperimentReport) -> String {
    let Some(b2) = b2 else { return "convergence speed-up: no finished B2 run".into() };
    let Some(s) = &b2.speed else {
        return match &e.speed_target {
            None => "convergence speed-up: not available (no finished B1 run, or B1's curve does not rise)".into(),
            Some(_) => "convergence speed-up: not available for B2 (no curve)".into(),
        };
    };
    let share = e.speed_target.as_ref().map_or(80.0, |t| t.share * 100.0);
    let verdict = speed_verdict(s);
    format!(
        "convergence speed-up of B2 over B1 (epochs to {share:.0} % of B1's rise): {} (95 % bootstrap interval; {}): {verdict}",
        s.display(),
        s.interval
    )
}

/// What a speed-up and its interval say. An interval over one seed's epoch blocks says how
/// noisy these runs' curves are, not how another seed would train: it makes nothing significant.
fn speed_verdict(s: &crate::claims::Speedup) -> &'static str {
    let one_seed = !s.interval.starts_with("seeds");
    match (s.speedup, s.ci) {
        (_, Some(_)) if one_seed => {
            "not significant at this budget: the interval covers one seed's epoch-to-epoch noise, not seed-to-seed variation (add seeds)"
        }
        (Some(_), Some((lo, _))) if lo > 1.0 => "faster at this budget",
        (Some(_), Some((_, hi))) if hi < 1.0 => "slower at this budget",
        (_, Some(_)) => "not significant at this budget",
        (_, None) => "no interval (not significant at this budget)",
    }
}

/// The best regions in words: the additive model's top `k` with plausible ranks, and whether
/// the family-wise comparisons separate any two regions.
fn regions_sentence(e: &ExperimentReport, k: usize) -> (String, bool) {
    let Some(imp) = &e.importance else {
        return (
            "region importance: not available (it needs at least two finished configurations with touch)".into(),
            false,
        );
    };
    let a = &imp.additive;
    let mut ranked: Vec<_> = a.regions.iter().filter(|r| r.rank.is_some()).collect();
    ranked.sort_by_key(|r| r.rank);
    if ranked.is_empty() {
        return ("region importance: no region effect is estimable with this design".into(), false);
    }
    let top: Vec<String> = ranked
        .iter()
        .take(k)
        .map(|r| {
            let ranks = r.rank_set.map_or(String::new(), |(lo, hi)| {
                if lo == hi { format!(", rank {lo}") } else { format!(", plausible ranks {lo} to {hi}") }
            });
            let ci = r.ci.map_or(String::new(), |(lo, hi)| format!(" [{lo:+.2}, {hi:+.2}]"));
            format!("{} ({:+.2}{ci}{ranks})", r.region, r.effect.unwrap_or(f64::NAN))
        })
        .collect();
    let different = a.pairs.iter().filter(|p| p.different).count();
    let significant = a.family.as_ref().is_some_and(|f| f.any_different);
    let verdict = match &a.family {
        Some(f) if f.any_different => format!(
            "{different} of {} pairs of regions differ at a family-wise {:.0} % level",
            f.pairs,
            f.level * 100.0
        ),
        Some(f) => format!(
            "no two regions differ at a family-wise {:.0} % level: the ranking is not significant at this budget",
            f.level * 100.0
        ),
        None => {
            format!("pairs of regions not compared ({}): the ranking is not significant at this budget", a.intervals)
        }
    };
    (
        format!(
            "best regions (additive model, centred effect on the score with its 95 % interval): {}; {verdict}",
            top.join(", ")
        ),
        significant,
    )
}

/// The headline of experiment `e`, with the best `k` regions.
pub fn of(e: &ExperimentReport, k: usize, score_meaning: &str) -> Headline {
    let (b1, b2) = baselines(e);
    let touch = b1.zip(b2).map(|(b1, b2)| {
        let pairs = b2.paired_with(b1);
        if pairs.len() >= 2 {
            touch_effect_paired(&pairs, (b1.runs, b2.runs), score_meaning)
        } else {
            touch_effect(Scores::of(b1), Scores::of(b2), score_meaning)
        }
    });
    let (regions, regions_significant) = regions_sentence(e, k);
    Headline {
        experiment: e.name.clone(),
        progress: Progress::of(e),
        touch,
        speedup: speedup_sentence(b2, e),
        regions,
        regions_significant,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touch_effect_is_welch_over_seeds() {
        let t = touch_effect(Scores::from_values(&[1.0, 1.2, 0.8]), Scores::from_values(&[2.0, 2.3, 1.9, 2.2]), "tail");
        // By hand: d = 2.1 - 1.0; the variances of the means 0.04 / 3 and 0.1 / 3 / 4.
        let (v1, v2): (f64, f64) = (0.04 / 3.0, 0.1 / 3.0 / 4.0);
        let df = (v1 + v2).powi(2) / (v1 * v1 / 2.0 + v2 * v2 / 3.0);
        let h = stats::t975(df.floor() as usize) * (v1 + v2).sqrt();
        let (lo, hi) = t.ci.unwrap();
        assert!(
            (t.difference - 1.1).abs() < 1e-9 && (lo - (1.1 - h)).abs() < 1e-9 && (hi - (1.1 + h)).abs() < 1e-9,
            "{t:?} {h}"
        );
        assert!(t.significant && t.sentence.contains("touch helps at this budget"), "{}", t.sentence);
        let one = touch_effect(Scores::from_values(&[1.0]), Scores::from_values(&[3.0]), "tail");
        assert!(
            one.ci.is_none() && !one.significant && one.sentence.contains("not significant at this budget"),
            "{}",
            one.sentence
        );
        let overlap = touch_effect(Scores::from_values(&[1.0, 3.0]), Scores::from_values(&[1.5, 2.9]), "tail");
        assert!(
            !overlap.significant && overlap.sentence.contains("not significant at this budget"),
            "{}",
            overlap.sentence
        );
    }

    #[test]
    fn paired_differences_cancel_what_a_seed_shares() {
        // B1 and B2 share a large seed effect; B2 is 1 higher on every seed but one.
        let pairs = [(0, 5.0, 6.0), (1, 1.0, 2.0), (2, 9.0, 10.1), (3, 3.0, 3.9)];
        let t = touch_effect_paired(&pairs, (4, 4), "tail");
        let (lo, hi) = t.ci.unwrap();
        assert!((t.difference - 1.0).abs() < 1e-9 && lo > 0.8 && hi < 1.2 && t.significant, "{t:?}");
        assert_eq!(t.paired_seeds, [0, 1, 2, 3]);
        assert!(
            t.sentence.contains("paired by seed, over 4 seeds") && t.sentence.contains("touch helps"),
            "{}",
            t.sentence
        );
        // Unpaired, the seed effect swamps it.
        let w = touch_effect(
            Scores::from_values(&[5.0, 1.0, 9.0, 3.0]),
            Scores::from_values(&[6.0, 2.0, 10.1, 3.9]),
            "tail",
        );
        assert!(!w.significant && w.paired_seeds.is_empty(), "{w:?}");
    }

    #[test]
    fn a_speed_up_is_significant_only_over_seeds() {
        let s = |ci: (f64, f64), interval: &str| crate::claims::Speedup {
            epochs_to_target: Some(40),
            epochs: 150,
            speedup: Some(1.3),
            speedup_below: None,
            ci: Some(ci),
            censored_share: Some(0.0),
            interval: interval.into(),
        };
        assert_eq!(
            speed_verdict(&s((1.1, 1.6), "seeds resampled within B1 and within the configuration (1000 replicates)")),
            "faster at this budget"
        );
        assert_eq!(
            speed_verdict(&s((0.5, 0.9), "seeds resampled within B1 and within the configuration (1000 replicates)")),
            "slower at this budget"
        );
        assert_eq!(
            speed_verdict(&s((0.9, 1.6), "seeds resampled within B1 and within the configuration (1000 replicates)")),
            "not significant at this budget"
        );
        let one = speed_verdict(&s(
            (1.1, 1.6),
            "epoch blocks of 50 epochs resampled around each curve's trend (1000 replicates): one seed",
        ));
        assert!(one.starts_with("not significant at this budget") && one.contains("add seeds"), "{one}");
    }

    #[test]
    fn progress_counts_the_runs_to_come() {
        let p = Progress { planned: 52, used: 30, running: 2, waiting: 20, failed: 0 };
        assert!(p.in_progress());
        assert_eq!(p.sentence(), "30 of 52 runs done, 2 running, 20 waiting, 0 failed or unusable");
        assert_eq!(Progress { planned: 3, used: 3, ..Progress::default() }.sentence(), "3 of 3 runs done");
    }
}
