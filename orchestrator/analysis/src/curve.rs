//! Learning curves of one run: reading `metrics.jsonl`, the moving average, the run's score and
//! the epochs it takes a curve to reach a level.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The study's moving-average window (epochs).
pub const DEFAULT_WINDOW: usize = 50;

/// Which number of a smoothed curve is the run's score.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ScoreKind {
    /// The study's: the mean of the smoothed consecutive-successes curve.
    #[default]
    Mean,
    /// The last value of the smoothed curve.
    Final,
    /// The area under the smoothed curve (sum over epochs, successes x epochs).
    Auc,
}

impl ScoreKind {
    /// Parse `mean`, `final` or `auc`.
    pub fn parse(s: &str) -> Option<ScoreKind> {
        match s {
            "mean" => Some(ScoreKind::Mean),
            "final" => Some(ScoreKind::Final),
            "auc" => Some(ScoreKind::Auc),
            _ => None,
        }
    }

    /// Its name.
    pub fn as_str(self) -> &'static str {
        match self {
            ScoreKind::Mean => "mean",
            ScoreKind::Final => "final",
            ScoreKind::Auc => "auc",
        }
    }
}

/// Trailing moving average; the window is clipped at the start (the first value is the first
/// point), as in the worker's `metrics.moving_average`.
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

/// The score of a raw curve: smoothed with `window`, then reduced by `kind`. `None` for an empty curve.
pub fn score(curve: &[f64], window: usize, kind: ScoreKind) -> Option<f64> {
    if curve.is_empty() {
        return None;
    }
    let sm = moving_average(curve, window);
    Some(match kind {
        ScoreKind::Mean => sm.iter().sum::<f64>() / sm.len() as f64,
        ScoreKind::Final => sm[sm.len() - 1],
        ScoreKind::Auc => sm.iter().sum::<f64>(),
    })
}

/// What `result.json` records of a run's consecutive-successes curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveSummary {
    /// [`ScoreKind::Mean`] of the curve smoothed with `smoothing_window`.
    pub score: f64,
    /// Moving-average window (epochs).
    pub smoothing_window: usize,
    /// Last raw value.
    pub final_consecutive_successes: f64,
    /// Last smoothed value.
    pub smoothed_final: f64,
    /// Area under the smoothed curve per epoch.
    pub auc_per_epoch: f64,
}

/// The summary the worker writes into `result.json`, computed here so that the worker and the
/// report score a curve the same way. Zeros for an empty curve.
pub fn summarize(curve: &[f64], window: usize) -> CurveSummary {
    let sm = moving_average(curve, window);
    let n = sm.len().max(1) as f64;
    CurveSummary {
        score: score(curve, window, ScoreKind::Mean).unwrap_or(0.0),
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
        let (va, vb) = (self.se * self.se, other.se * other.se);
        let se = (va + vb).sqrt();
        let df_a = (self.batches - 1) as f64;
        let df_b = (other.batches - 1) as f64;
        let df = if va + vb > 0.0 { (va + vb).powi(2) / (va * va / df_a + vb * vb / df_b) } else { df_a + df_b };
        let h = crate::stats::t975(df.floor().max(1.0) as usize) * se;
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
    Some(EndLevel { mean: crate::stats::mean(&means), se: crate::stats::sd(&means) / (batches as f64).sqrt(), batches, epochs: used.len() })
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

/// [`read_metrics`] on text.
pub fn parse_metrics(text: &str) -> Result<Vec<f64>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let mut points: Vec<(u64, f64)> = Vec::new();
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
        let cs = v.get("consecutive_successes").and_then(serde_json::Value::as_f64).unwrap_or(0.0);
        if !points.iter().any(|(e, _)| *e == epoch) {
            points.push((epoch, cs));
        }
    }
    points.sort_by_key(|p| p.0);
    Ok(points.into_iter().map(|p| p.1).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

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
