//! Learning curves of one run: reading `metrics.jsonl`, the moving average, the run's score and
//! the epochs it takes a curve to reach a level.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The study's moving-average window (epochs).
pub const DEFAULT_WINDOW: usize = 50;

/// The share of a run's epochs, counted from its end, that [`ScoreKind::Tail`] averages.
pub const TAIL_SHARE: f64 = 0.25;

/// Which number of a curve is the run's score. Each is a weighted sum of the per-epoch values;
/// [`weights`] gives the weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ScoreKind {
    /// Where training ended: the mean of the raw curve over the last [`TAIL_SHARE`] of the
    /// epochs (at least one), every epoch of that tail weighted the same and none before it.
    #[default]
    Tail,
    /// The earlier default: the mean of the smoothed curve (the study smooths its curves with a
    /// 50-epoch window but defines no per-run number). It weighs the whole run, early epochs most
    /// (with the window clipped at the start, epoch 1 counts `H_w` times a middle epoch) and the
    /// last `w - 1` epochs less than a middle one: a measure of learning over the run, not of
    /// where it ended.
    Mean,
    /// The last value of the smoothed curve: the mean of the last `w` epochs.
    Final,
    /// The area under the smoothed curve (sum over epochs, successes x epochs): [`ScoreKind::Mean`]
    /// times the epochs, so longer runs score more.
    Auc,
}

impl ScoreKind {
    /// Every kind, the default first.
    pub const ALL: [ScoreKind; 4] = [ScoreKind::Tail, ScoreKind::Mean, ScoreKind::Final, ScoreKind::Auc];

    /// Parse `tail`, `mean`, `final` or `auc`.
    pub fn parse(s: &str) -> Option<ScoreKind> {
        ScoreKind::ALL.into_iter().find(|k| k.as_str() == s)
    }

    /// Its name.
    pub fn as_str(self) -> &'static str {
        match self {
            ScoreKind::Tail => "tail",
            ScoreKind::Mean => "mean",
            ScoreKind::Final => "final",
            ScoreKind::Auc => "auc",
        }
    }

    /// The names, for error messages: `` `tail`, `mean`, `final` or `auc` ``.
    pub fn names() -> String {
        let n: Vec<String> = ScoreKind::ALL.iter().map(|k| format!("`{}`", k.as_str())).collect();
        format!("{} or {}", n[..n.len() - 1].join(", "), n[n.len() - 1])
    }

    /// What the score means, in a sentence.
    pub fn meaning(self, window: usize) -> String {
        match self {
            ScoreKind::Tail => format!(
                "the mean consecutive successes over the last {:.0} % of training (where the run ended; every epoch of that tail weighs the same)",
                TAIL_SHARE * 100.0
            ),
            ScoreKind::Mean => format!(
                "the mean of the curve smoothed over {window} epochs (the earlier default; learning over the whole run, early epochs weighed most)"
            ),
            ScoreKind::Final => format!(
                "the last value of the curve smoothed over {window} epochs (the mean of the last {window} epochs)"
            ),
            ScoreKind::Auc => format!(
                "the area under the curve smoothed over {window} epochs (successes x epochs; grows with the run's length)"
            ),
        }
    }
}

/// Epochs in the tail of a curve of `n` epochs ([`TAIL_SHARE`] of them, at least one).
pub fn tail_len(n: usize) -> usize {
    (((n as f64) * TAIL_SHARE).round() as usize).clamp(1, n.max(1))
}

/// Trailing moving average; the window is clipped at the start (the first value is the first
/// point). The worker uses this one through the native module.
pub fn moving_average(curve: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut out = Vec::with_capacity(curve.len());
    let mut acc = 0.0;
    for (i, x) in curve.iter().enumerate() {
        acc += x;
        if i >= window {
            acc -= curve[i - window];
        }
        out.push(acc / (i + 1).min(window) as f64);
    }
    out
}

/// May a finished run without a readable curve be scored by its worker's `result.json` score?
/// Only when that is the same number: the worker's score is of `kind` (`result.json`'s
/// `score_kind`; `mean` where it has none), the same kind as `score`, and, for a score that
/// depends on the smoothing window, with the worker's window ([`DEFAULT_WINDOW`]).
pub fn worker_score_stands_in(kind: Option<&str>, score: ScoreKind, window: usize) -> bool {
    kind.unwrap_or("mean") == score.as_str() && (score == ScoreKind::Tail || window == DEFAULT_WINDOW)
}

/// The score of a raw curve: reduced by `kind` (smoothed with `window` for every kind but
/// [`ScoreKind::Tail`]). `None` for an empty curve.
pub fn score(curve: &[f64], window: usize, kind: ScoreKind) -> Option<f64> {
    if curve.is_empty() {
        return None;
    }
    if kind == ScoreKind::Tail {
        let tail = &curve[curve.len() - tail_len(curve.len())..];
        return Some(tail.iter().sum::<f64>() / tail.len() as f64);
    }
    let sm = moving_average(curve, window);
    Some(match kind {
        ScoreKind::Mean => sm.iter().sum::<f64>() / sm.len() as f64,
        ScoreKind::Final => sm[sm.len() - 1],
        _ => sm.iter().sum::<f64>(),
    })
}

/// The weight of each epoch in the score of a curve of `n` epochs: every score is linear in the
/// curve, `score = sum_t weights[t] * c_t`.
pub fn weights(n: usize, window: usize, kind: ScoreKind) -> Vec<f64> {
    let mut unit = vec![0.0; n];
    (0..n)
        .map(|t| {
            unit[t] = 1.0;
            let w = score(&unit, window, kind).unwrap_or(0.0);
            unit[t] = 0.0;
            w
        })
        .collect()
}

/// What is wrong with the length of a run's curve.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "flag", rename_all = "snake_case")]
pub enum CurveFlag {
    /// Fewer epochs than the moving-average window: every smoothed value averages a clipped
    /// window, and `final` is the mean of the whole curve.
    ShorterThanWindow {
        /// Epochs in the curve.
        epochs: usize,
        /// The window.
        window: usize,
    },
    /// Fewer epochs than the plan's budget: the run stopped early (or its metrics were cut), so
    /// its score is from an earlier stage of training than the others'.
    ShorterThanPlanned {
        /// Epochs in the curve.
        epochs: usize,
        /// Epochs planned.
        planned: u64,
    },
}

impl std::fmt::Display for CurveFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CurveFlag::ShorterThanWindow { epochs, window } => {
                write!(f, "{epochs} epochs, fewer than the {window}-epoch smoothing window")
            }
            CurveFlag::ShorterThanPlanned { epochs, planned } => write!(f, "{epochs} of {planned} planned epochs"),
        }
    }
}

/// The flags of a curve of `epochs` epochs, smoothed over `window`, of a run planned for
/// `planned` epochs (0: unknown).
pub fn flags(epochs: usize, planned: u64, window: usize) -> Vec<CurveFlag> {
    let mut out = Vec::new();
    if epochs < window {
        out.push(CurveFlag::ShorterThanWindow { epochs, window });
    }
    if planned > 0 && (epochs as u64) < planned {
        out.push(CurveFlag::ShorterThanPlanned { epochs, planned });
    }
    out
}

/// What `result.json` records of a run's consecutive-successes curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveSummary {
    /// The default score ([`ScoreKind::default`]) of the curve.
    pub score: f64,
    /// Which score `score` is.
    pub score_kind: ScoreKind,
    /// Moving-average window (epochs).
    pub smoothing_window: usize,
    /// Last raw value.
    pub final_consecutive_successes: f64,
    /// Last smoothed value.
    pub smoothed_final: f64,
    /// Area under the smoothed curve per epoch ([`ScoreKind::Mean`], the earlier default score).
    pub auc_per_epoch: f64,
}

/// The summary the worker writes into `result.json`, computed here so that the worker and the
/// report score a curve the same way. Zeros for an empty curve.
pub fn summarize(curve: &[f64], window: usize) -> CurveSummary {
    let sm = moving_average(curve, window);
    let n = sm.len().max(1) as f64;
    CurveSummary {
        score: score(curve, window, ScoreKind::default()).unwrap_or(0.0),
        score_kind: ScoreKind::default(),
        smoothing_window: window,
        final_consecutive_successes: curve.last().copied().unwrap_or(0.0),
        smoothed_final: sm.last().copied().unwrap_or(0.0),
        auc_per_epoch: sm.iter().sum::<f64>() / n,
    }
}

/// Where a curve ends: the mean of its last epochs with a 95 % batch-means interval.
///
/// Consecutive epochs of one run are correlated, so the epochs are not independent samples: the
/// tail is cut into `batches` consecutive batches and the interval is Student's t on the batch
/// means (the batch-means method). It describes the level this one run reached, with the
/// epoch-to-epoch noise of its policy; it says nothing about another seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EndLevel {
    /// Mean over the tail.
    pub mean: f64,
    /// Standard error from the batch means.
    pub se: f64,
    /// Batches (the degrees of freedom are `batches - 1`).
    pub batches: usize,
    /// Epochs in the tail.
    pub epochs: usize,
}

impl EndLevel {
    /// The 95 % interval.
    pub fn interval(&self) -> (f64, f64) {
        let h = crate::stats::t975(self.batches - 1) * self.se;
        (self.mean - h, self.mean + h)
    }

    /// `other - self` with a 95 % Welch interval (Welch-Satterthwaite degrees of freedom).
    pub fn difference(&self, other: &EndLevel) -> (f64, (f64, f64)) {
        let d = other.mean - self.mean;
        let h = crate::stats::welch_half_width(
            self.se * self.se,
            (self.batches - 1) as f64,
            other.se * other.se,
            (other.batches - 1) as f64,
        );
        (d, (d - h, d + h))
    }
}

/// The level of the last `share` of `curve` in `batches` batches; `None` when the tail has fewer
/// than two epochs per batch.
pub fn end_level(curve: &[f64], share: f64, batches: usize) -> Option<EndLevel> {
    let tail = ((curve.len() as f64) * share).round() as usize;
    let per = tail / batches.max(2);
    if batches < 2 || per < 2 {
        return None;
    }
    let used = &curve[curve.len() - per * batches..];
    let means: Vec<f64> = used.chunks(per).map(crate::stats::mean).collect();
    Some(EndLevel {
        mean: crate::stats::mean(&means),
        se: crate::stats::sd(&means) / (batches as f64).sqrt(),
        batches,
        epochs: used.len(),
    })
}

/// First epoch (1-based) at which `curve` reaches `level`, if it does.
pub fn epochs_to_reach(curve: &[f64], level: f64) -> Option<usize> {
    curve.iter().position(|v| *v >= level).map(|i| i + 1)
}

/// The consecutive-successes curve of a `metrics.jsonl` file, one value per epoch in epoch order.
/// A torn last line (a crash while writing) and repeated epochs (first kept) are tolerated; an
/// unreadable line elsewhere is an error with its line number.
pub fn read_metrics(path: &Path) -> Result<Vec<f64>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_metrics(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// [`read_metrics`] on text. An epoch whose `consecutive_successes` is absent, null or not a
/// number, and epochs missing between the first and the last, are errors that name them: a
/// missing value is not a zero.
pub fn parse_metrics(text: &str) -> Result<Vec<f64>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let mut points: Vec<(u64, f64)> = Vec::new();
    let mut holes: Vec<String> = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: serde_json::Value = match serde_json::from_str(line) {
            Ok(v) => v,
            Err(_) if i + 1 == lines.len() => break,
            Err(e) => return Err(format!("line {}: not JSON ({e})", i + 1)),
        };
        let Some(epoch) = v.get("epoch").and_then(serde_json::Value::as_u64) else {
            return Err(format!("line {}: no `epoch`", i + 1));
        };
        if points.iter().any(|(e, _)| *e == epoch) {
            continue;
        }
        match v.get("consecutive_successes").and_then(serde_json::Value::as_f64) {
            Some(cs) => points.push((epoch, cs)),
            None => holes.push(format!("line {} (epoch {epoch})", i + 1)),
        }
    }
    if !holes.is_empty() {
        return Err(format!(
            "`consecutive_successes` is missing (absent, null or not a number) on {} line(s): {}; the run has no \
                curve (a missing value is not read as 0): rerun it, or repair the file",
            holes.len(),
            holes.iter().take(5).cloned().collect::<Vec<_>>().join(", ") + if holes.len() > 5 { ", ..." } else { "" }
        ));
    }
    points.sort_by_key(|p| p.0);
    let gaps: Vec<String> = points
        .windows(2)
        .filter(|w| w[1].0 > w[0].0 + 1)
        .map(
            |w| if w[1].0 == w[0].0 + 2 { format!("{}", w[0].0 + 1) } else { format!("{}-{}", w[0].0 + 1, w[1].0 - 1) },
        )
        .collect();
    if !gaps.is_empty() {
        return Err(format!(
            "epochs {} have no line: the curve has holes (a missing epoch is not read as 0); rerun the run, or repair the file",
            gaps.join(", ")
        ));
    }
    Ok(points.into_iter().map(|p| p.1).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_workers_score_stands_in_only_where_it_is_the_same_number() {
        assert!(worker_score_stands_in(Some("tail"), ScoreKind::Tail, DEFAULT_WINDOW));
        assert!(worker_score_stands_in(Some("tail"), ScoreKind::Tail, 10), "the tail does not depend on the window");
        assert!(
            worker_score_stands_in(None, ScoreKind::Mean, DEFAULT_WINDOW),
            "no score_kind: the earlier default, mean"
        );
        assert!(!worker_score_stands_in(Some("mean"), ScoreKind::Mean, 10), "mean over another window");
        assert!(!worker_score_stands_in(Some("tail"), ScoreKind::Mean, DEFAULT_WINDOW));
        assert!(!worker_score_stands_in(None, ScoreKind::Tail, DEFAULT_WINDOW));
    }

    #[test]
    fn moving_average_matches_the_worker() {
        assert_eq!(moving_average(&[1.0, 2.0, 3.0, 4.0], 2), vec![1.0, 1.5, 2.5, 3.5]);
        assert_eq!(score(&[1.0, 2.0, 3.0, 4.0], 2, ScoreKind::Mean), Some(2.125));
        assert_eq!(score(&[1.0, 2.0, 3.0, 4.0], 2, ScoreKind::Final), Some(3.5));
        assert_eq!(score(&[1.0, 2.0, 3.0, 4.0], 2, ScoreKind::Auc), Some(8.5));
        assert_eq!(epochs_to_reach(&[0.0, 1.0, 2.0], 1.0), Some(2));
        assert_eq!(epochs_to_reach(&[0.0], 1.0), None);
    }

    #[test]
    fn the_default_score_does_not_weigh_early_epochs_more_than_late_ones() {
        // The study's budget: 3000 epochs, window 50.
        let (n, w) = (3000, 50);
        let h50: f64 = (1..=w).map(|i| 1.0 / i as f64).sum();
        let mean = weights(n, w, ScoreKind::Mean);
        let mid = mean[n / 2];
        assert!(
            (mean[0] / mid - h50).abs() < 1e-9,
            "epoch 1 weighs H_50 = {h50:.3} middle epochs under `mean`: {}",
            mean[0] / mid
        );
        assert!(
            (mean[n - 1] / mid - 1.0 / w as f64).abs() < 1e-9,
            "the last epoch weighs 1/50 of a middle one under `mean`"
        );
        let d = weights(n, w, ScoreKind::default());
        assert_eq!(ScoreKind::default(), ScoreKind::Tail);
        assert!(d[0] <= d[n - 1], "the default weighs epoch 1 ({}) no more than the last epoch ({})", d[0], d[n - 1]);
        assert_eq!(d[..n - 750].iter().filter(|x| **x != 0.0).count(), 0, "nothing before the last quarter counts");
        assert!(
            d[n - 750..].iter().all(|x| (x - 1.0 / 750.0).abs() < 1e-12),
            "every epoch of the last quarter weighs 1/750"
        );
        let f = weights(n, w, ScoreKind::Final);
        assert!(f[0] == 0.0 && (f[n - 1] - 1.0 / w as f64).abs() < 1e-12);
        for k in ScoreKind::ALL {
            assert_eq!(ScoreKind::parse(k.as_str()), Some(k), "every kind is selectable by name");
        }
        assert_eq!(ScoreKind::names(), "`tail`, `mean`, `final` or `auc`");
    }

    #[test]
    fn tail_is_the_mean_of_the_last_quarter() {
        let c: Vec<f64> = (1..=8).map(f64::from).collect();
        assert_eq!(score(&c, 50, ScoreKind::Tail), Some(7.5), "the last 2 of 8 epochs");
        assert_eq!(score(&[3.0], 50, ScoreKind::Tail), Some(3.0), "at least one epoch");
        assert_eq!(summarize(&c, 50).score, 7.5, "result.json's score is the default");
        assert_eq!(summarize(&c, 50).score_kind, ScoreKind::Tail);
    }

    #[test]
    fn short_curves_are_flagged() {
        assert_eq!(
            flags(30, 100, 50),
            vec![
                CurveFlag::ShorterThanWindow { epochs: 30, window: 50 },
                CurveFlag::ShorterThanPlanned { epochs: 30, planned: 100 }
            ]
        );
        assert_eq!(flags(100, 100, 50), vec![]);
        assert_eq!(flags(120, 0, 50), vec![], "planned unknown");
        assert_eq!(flags(80, 100, 50)[0].to_string(), "80 of 100 planned epochs");
    }

    #[test]
    fn a_missing_metric_is_an_error_not_a_zero() {
        let null = "{\"epoch\":1,\"consecutive_successes\":1.0}\n{\"epoch\":2,\"consecutive_successes\":null}\n{\"epoch\":3,\"consecutive_successes\":1.0}\n";
        let e = parse_metrics(null).expect_err("null is missing");
        assert!(e.contains("line 2 (epoch 2)") && e.contains("not read as 0"), "{e}");
        let absent = "{\"epoch\":1,\"consecutive_successes\":1.0}\n{\"epoch\":2}\n";
        assert!(parse_metrics(absent).expect_err("absent").contains("epoch 2"));
        let gap = "{\"epoch\":1,\"consecutive_successes\":1.0}\n{\"epoch\":4,\"consecutive_successes\":1.0}\n";
        assert!(parse_metrics(gap).expect_err("a hole").contains("epochs 2-3"));
    }

    #[test]
    fn end_level_uses_batch_means_of_the_tail() {
        let flat: Vec<f64> = (0..100).map(|i| if i < 80 { 0.0 } else { 2.0 + (i % 2) as f64 }).collect();
        let e = end_level(&flat, 0.2, 5).expect("tail of 20 epochs");
        assert_eq!((e.epochs, e.batches), (20, 5));
        assert!((e.mean - 2.5).abs() < 1e-12 && e.se.abs() < 1e-12, "{e:?}");
        let noisy: Vec<f64> = (0..100).map(|i| ((i * 7919) % 13) as f64 / 13.0).collect();
        let n = end_level(&noisy, 0.2, 5).expect("tail");
        let (lo, hi) = n.interval();
        assert!(lo < n.mean && n.mean < hi);
        let (d, (dlo, dhi)) = n.difference(&e);
        assert!(d > 0.0 && dlo > 0.0 && dhi > dlo, "a clear difference: {d} [{dlo}, {dhi}]");
        let (d0, (lo0, hi0)) = n.difference(&n);
        assert!(d0 == 0.0 && lo0 < 0.0 && hi0 > 0.0, "no difference with itself");
        assert!(end_level(&flat[..8], 0.2, 5).is_none(), "too short");
    }

    #[test]
    fn metrics_tolerate_a_torn_last_line_and_repeats() {
        let t = "{\"epoch\":2,\"consecutive_successes\":2.0}\n{\"epoch\":1,\"consecutive_successes\":1.0}\n{\"epoch\":2,\"consecutive_successes\":9.0}\n{\"epoch\":3,\"cons";
        assert_eq!(parse_metrics(t), Ok(vec![1.0, 2.0]));
        assert!(parse_metrics("nope\n{\"epoch\":1}").expect_err("an error").contains("line 1"));
    }
}
