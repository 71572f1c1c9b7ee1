//! Sensing models compared: which kind of sensor, not only where. A sweep whose plan has
//! `[[sensing]]` tables runs every configuration with touch under each model with the same seeds,
//! and the configurations without touch once, as every model's control. Per sweep and object:
//!
//! - **per configuration**: its score under each model, its gain over B1 paired by seed (as across
//!   regimes) and its difference to the reference model (the study's `wrench6` where the plan has
//!   it, else the first model), paired by seed with a 95 % t-interval; a model is *within the
//!   tolerance* when that interval's lower end lies above minus the tolerance (a share of the
//!   reference's score), and the cheapest such model is the configuration's answer;
//! - **the cost-score plane**: every (configuration, model) at its sensor cost (the sum of its
//!   regions' costs, given in the plan), B1 at cost 0, and the points no other point beats at no
//!   greater cost (the Pareto front, on the mean score);
//! - **the ranking of regions**, where the design identifies two or more centred region effects
//!   under every model (the additive model of [`crate::model`] fitted per model):
//!   - *rank agreement*: Kendall's tau-b between each model's effects and the reference's, with a
//!     95 % percentile interval over bootstrap resamples of the seeds (one resample serves every
//!     model, so the pairing by seed is kept);
//!   - *the interaction test*: on the runs, the additive model with a seed effect, a shift per
//!     model and one region effect per region and model, against the same with region effects
//!     shared by the models; the F statistic of the difference, with a Freedman-Lane permutation
//!     p-value (the smaller model's residuals permuted over its fitted values);
//!   - *per region*: each model's centred effect, its difference to the reference's with a
//!     bootstrap interval, and the cheapest model within the tolerance.

use super::findings::{
    ConfigSummary, EncodingInteraction, ExperimentReport, Level, ModelEffect, ParetoPoint, Permuted, RankAgreement,
    RegionEncoding, SensingComparison, SensingConfig, SensingRanking, SensingRow, Table,
};
use super::regimes::{self, interval, num};
use crate::model::{Groups, Model};
use crate::stats::{self, PseudoInverse};
use crate::sweep::SensingCell;
use tactile_core::TactileConfig;
use tactile_core::regions::{self, REGION_COUNT};
use tactile_core::rng::SplitMix64;

/// The tolerance as a share of the reference model's mean score over its configurations with touch.
pub const TOLERANCE_SHARE: f64 = 0.10;

/// One run: its configuration, its model (`None`: no touch), seed and score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensedRun {
    /// Configuration.
    pub config: TactileConfig,
    /// Index of its model (`None` for a configuration without touch).
    pub model: Option<usize>,
    /// Seed.
    pub seed: u64,
    /// Score.
    pub score: f64,
}

/// Kendall's tau-b of two equally long vectors (`None` below two values or without any order).
pub fn kendall_tau(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len());
    let (mut concordant, mut discordant, mut ties_a, mut ties_b) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        for j in i + 1..n {
            let (da, db) = (a[i] - a[j], b[i] - b[j]);
            match (da == 0.0, db == 0.0) {
                (true, true) => {}
                (true, false) => ties_a += 1.0,
                (false, true) => ties_b += 1.0,
                (false, false) if da * db > 0.0 => concordant += 1.0,
                (false, false) => discordant += 1.0,
            }
        }
    }
    let denom = ((concordant + discordant + ties_a) * (concordant + discordant + ties_b)).sqrt();
    (n >= 2 && denom > 0.0).then(|| (concordant - discordant) / denom)
}

/// The centred region effects of model `m`'s runs (with the runs without touch), NaN where the
/// design does not identify them.
fn effects(runs: &[SensedRun], m: usize) -> [f64; REGION_COUNT] {
    let g = Groups::of(
        runs.iter().filter(|r| r.model == Some(m) || r.model.is_none()).map(|r| (r.config, r.seed, r.score)),
    );
    if g.configs.len() < 2 {
        return [f64::NAN; REGION_COUNT];
    }
    let model = Model::fit(&g);
    model.effects(&model.coef)
}

/// The runs of the seeds `draw` (with repeats), each repeat a seed of its own.
fn resample(runs: &[SensedRun], seeds: &[u64], draw: &[usize]) -> Vec<SensedRun> {
    draw.iter()
        .enumerate()
        .flat_map(|(k, &i)| {
            runs.iter().filter(move |r| r.seed == seeds[i]).map(move |r| SensedRun { seed: k as u64, ..*r })
        })
        .collect()
}

/// The hat matrix `X (X^T X)^+ X^T` (row-major `n x n`) and the rank of `x` (rows of width `p`).
fn hat(x: &[Vec<f64>]) -> (Vec<f64>, usize) {
    let (n, p) = (x.len(), x.first().map_or(0, Vec::len));
    let mut xtx = vec![0.0; p * p];
    for row in x {
        for i in 0..p {
            for j in 0..p {
                xtx[i * p + j] += row[i] * row[j];
            }
        }
    }
    let info = PseudoInverse::of(&xtx, p);
    let mut h = vec![0.0; n * n];
    let applied: Vec<Vec<f64>> = x.iter().map(|row| info.apply(row)).collect();
    for a in 0..n {
        for b in 0..n {
            h[a * n + b] = x[a].iter().zip(&applied[b]).map(|(u, v)| u * v).sum();
        }
    }
    (h, info.rank)
}

fn project(h: &[f64], y: &[f64]) -> Vec<f64> {
    let n = y.len();
    (0..n).map(|a| (0..n).map(|b| h[a * n + b] * y[b]).sum()).collect()
}

fn rss(y: &[f64], fitted: &[f64]) -> f64 {
    y.iter().zip(fitted).map(|(a, b)| (a - b).powi(2)).sum()
}

/// The region x model interaction test on the runs (module doc), or why there is none.
pub fn interaction(
    runs: &[SensedRun],
    models: usize,
    permutations: usize,
    seed: u64,
) -> Result<EncodingInteraction, String> {
    let mut seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let touched: Vec<&SensedRun> = runs.iter().filter(|r| r.model.is_some()).collect();
    let varying: Vec<usize> = (0..REGION_COUNT)
        .filter(|&i| touched.iter().any(|r| r.config.contains(i)) && touched.iter().any(|r| !r.config.contains(i)))
        .collect();
    if varying.is_empty() {
        return Err("no region is in some configurations with touch and not in others, so region effects under \
            each model cannot be told from the model's own shift"
            .into());
    }
    let base = |r: &SensedRun| -> Vec<f64> {
        let mut row = vec![1.0];
        row.extend(seeds.iter().skip(1).map(|s| f64::from(u8::from(r.seed == *s))));
        row.extend((0..models).map(|k| f64::from(u8::from(r.model == Some(k)))));
        row
    };
    let x = |r: &SensedRun, m: usize| f64::from(u8::from(r.config.contains(varying[m])));
    let small: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            let mut row = base(r);
            row.extend((0..varying.len()).map(|m| x(r, m)));
            row
        })
        .collect();
    let large: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            let mut row = base(r);
            for k in 0..models {
                row.extend((0..varying.len()).map(|m| if r.model == Some(k) { x(r, m) } else { 0.0 }));
            }
            row
        })
        .collect();
    let (h0, rank0) = hat(&small);
    let (h1, rank1) = hat(&large);
    let df = rank1.saturating_sub(rank0);
    if df == 0 {
        return Err("the design identifies no region effect that could differ between the models".into());
    }
    let n = runs.len();
    let df_residual = n.saturating_sub(rank1);
    let statistic = |y: &[f64]| {
        let (r0, r1) = (rss(y, &project(&h0, y)), rss(y, &project(&h1, y)));
        if df_residual > 0 && r1 > 0.0 { ((r0 - r1) / df as f64) / (r1 / df_residual as f64) } else { r0 - r1 }
    };
    let y: Vec<f64> = runs.iter().map(|r| r.score).collect();
    if y.iter().any(|v| !v.is_finite()) {
        return Err("a score is not finite".into());
    }
    let f = statistic(&y);
    let fitted0 = project(&h0, &y);
    let mut resid: Vec<f64> = y.iter().zip(&fitted0).map(|(a, b)| a - b).collect();
    let mut rng = SplitMix64::new(seed ^ 0x0073_656e_7369_6e67);
    let mut at = 0usize;
    for _ in 0..permutations {
        rng.shuffle(&mut resid);
        let ys: Vec<f64> = fitted0.iter().zip(&resid).map(|(a, b)| a + b).collect();
        if statistic(&ys) >= f * (1.0 - 1e-12) {
            at += 1;
        }
    }
    Ok(EncodingInteraction {
        f,
        df,
        df_residual,
        test: Permuted { statistic: f, p_value: (1 + at) as f64 / (1 + permutations) as f64, permutations },
    })
}

/// Rank agreement and per-region answers under the models `cells` (a run's `model` indexes them),
/// or why the design cannot give them.
pub fn ranking(
    runs: &[SensedRun],
    cells: &[&SensingCell],
    reference: usize,
    tolerance: f64,
    resamples: usize,
    seed: u64,
) -> Result<SensingRanking, String> {
    let labels: Vec<String> = cells.iter().map(|c| c.label.clone()).collect();
    let point: Vec<[f64; REGION_COUNT]> = (0..labels.len()).map(|m| effects(runs, m)).collect();
    let common: Vec<usize> = (0..REGION_COUNT).filter(|&r| point.iter().all(|e| e[r].is_finite())).collect();
    if common.len() < 2 {
        return Err(format!(
            "the design identifies {} centred region effect(s) under every model; ranking regions needs two or more \
                (cross a region design, such as `subsets` or leave-one-out configurations, with the models)",
            common.len()
        ));
    }
    let mut seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut rng = SplitMix64::new(seed ^ 0x0072_616e_6b73);
    let mut taus: Vec<Vec<f64>> = vec![Vec::new(); labels.len()];
    let mut diffs: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); REGION_COUNT]; labels.len()];
    for _ in 0..resamples {
        let draw: Vec<usize> = (0..seeds.len()).map(|_| rng.below(seeds.len())).collect();
        let sample = resample(runs, &seeds, &draw);
        let e: Vec<[f64; REGION_COUNT]> = (0..labels.len()).map(|m| effects(&sample, m)).collect();
        for m in (0..labels.len()).filter(|m| *m != reference) {
            let (a, b): (Vec<f64>, Vec<f64>) = common.iter().map(|&r| (e[m][r], e[reference][r])).unzip();
            if a.iter().chain(&b).all(|v| v.is_finite())
                && let Some(t) = kendall_tau(&a, &b)
            {
                taus[m].push(t);
            }
            for &r in &common {
                let d = e[m][r] - e[reference][r];
                if d.is_finite() {
                    diffs[m][r].push(d);
                }
            }
        }
    }
    let pct = |v: &[f64]| (v.len() >= 20).then(|| (stats::quantile(v, 0.025), stats::quantile(v, 0.975)));
    let pct = |v: &[f64]| pct(v).and_then(|(a, b)| Some((a?, b?)));
    let agreement = (0..labels.len())
        .filter(|m| *m != reference)
        .filter_map(|m| {
            let (a, b): (Vec<f64>, Vec<f64>) = common.iter().map(|&r| (point[m][r], point[reference][r])).unzip();
            Some(RankAgreement {
                model: labels[m].clone(),
                tau: kendall_tau(&a, &b)?,
                ci: pct(&taus[m]),
                regions: common.len(),
                resamples: taus[m].len(),
            })
        })
        .collect();
    let names = regions::regions();
    let region_rows = common
        .iter()
        .map(|&r| {
            let effects: Vec<ModelEffect> = (0..labels.len())
                .map(|m| (labels[m].clone(), point[m][r], if m == reference { None } else { pct(&diffs[m][r]) }))
                .collect();
            let config = TactileConfig::from_indices([r]);
            let cheapest = effects
                .iter()
                .enumerate()
                .filter(|(m, (_, _, ci))| *m == reference || ci.is_some_and(|c| c.0 > -tolerance))
                .filter_map(|(m, (l, _, _))| Some((l.clone(), cells[m].cost_of(config)?)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(l, _)| l);
            RegionEncoding { region: names[r].name.to_string(), effects, cheapest }
        })
        .collect();
    Ok(SensingRanking { agreement, interaction: None, interaction_problem: None, regions: region_rows })
}

fn level_of_pairs(a: &ConfigSummary, b: &ConfigSummary) -> Option<Level> {
    let d: Vec<f64> = a.paired_with(b).iter().map(|(_, other, this)| this - other).collect();
    (!d.is_empty()).then(|| Level::of(&d))
}

/// The Pareto front on the mean score: sorted by cost (cheaper first, then better), a point is on
/// it when it scores more than every point before it.
pub fn mark_front(points: &mut [ParetoPoint]) {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        points[a].cost.total_cmp(&points[b].cost).then(points[b].score.mean.total_cmp(&points[a].score.mean))
    });
    let mut best = f64::NEG_INFINITY;
    for i in order {
        points[i].on_front = points[i].score.mean > best;
        best = best.max(points[i].score.mean);
    }
}

/// The comparison of the models of every sweep and object with two or more of them.
pub fn across(reports: &[ExperimentReport], permutations: usize, seed: u64) -> Vec<SensingComparison> {
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for r in reports.iter().filter(|r| r.sensing.is_some()) {
        if !keys.contains(&(r.sweep.as_str(), r.object.as_str())) {
            keys.push((r.sweep.as_str(), r.object.as_str()));
        }
    }
    keys.into_iter()
        .filter_map(|(sweep, object)| {
            let exps: Vec<&ExperimentReport> =
                reports.iter().filter(|r| r.sweep == sweep && r.object == object && r.sensing.is_some()).collect();
            (exps.len() >= 2).then(|| compare(sweep, object, &exps, permutations, seed))
        })
        .collect()
}

fn compare(sweep: &str, object: &str, exps: &[&ExperimentReport], permutations: usize, seed: u64) -> SensingComparison {
    let cells: Vec<&SensingCell> = exps.iter().filter_map(|e| e.sensing.as_ref()).collect();
    let labels: Vec<String> = cells.iter().map(|c| c.label.clone()).collect();
    let reference = cells.iter().position(|c| c.encoding.as_deref() == Some("wrench6")).unwrap_or(0);
    let mut ids: Vec<(&str, &str)> = Vec::new();
    for e in exps {
        for c in e.configs.iter().filter(|c| !c.regions.is_empty()) {
            if !ids.iter().any(|(id, _)| *id == c.config) {
                ids.push((c.config.as_str(), c.label.as_str()));
            }
        }
    }
    let ref_scores: Vec<f64> = exps[reference]
        .configs
        .iter()
        .filter(|c| !c.regions.is_empty())
        .flat_map(|c| c.seed_scores.iter().map(|s| s.score))
        .collect();
    let tolerance = TOLERANCE_SHARE * stats::mean(&ref_scores).abs();
    let tolerance = if tolerance.is_finite() { tolerance } else { 0.0 };
    let mut configs = Vec::new();
    let mut pareto = Vec::new();
    let costs_everywhere = cells.iter().all(|c| c.cost.is_some() || !c.region_cost.is_empty());
    if let Some(b1) = exps.iter().find_map(|e| e.b1()) {
        let scores: Vec<f64> = b1.seed_scores.iter().map(|s| s.score).collect();
        if !scores.is_empty() {
            pareto.push(ParetoPoint {
                label: b1.label.clone(),
                model: None,
                cost: 0.0,
                score: Level::of(&scores),
                on_front: false,
            });
        }
    }
    for (id, label) in &ids {
        let config = TactileConfig::parse_id(id).unwrap_or_default();
        let reference_summary = exps[reference].configs.iter().find(|c| c.config == *id);
        let mut rows = Vec::new();
        for (m, e) in exps.iter().enumerate() {
            let (Some(b1), Some(c)) = (e.b1(), e.configs.iter().find(|c| c.config == *id)) else { continue };
            if c.seed_scores.is_empty() {
                continue;
            }
            let (gain, _) = regimes::row(&labels[m], b1, c);
            let vs_reference = if m == reference { None } else { reference_summary.and_then(|r| level_of_pairs(c, r)) };
            let within_tolerance = if m == reference {
                Some(true)
            } else {
                vs_reference.as_ref().and_then(|v| v.ci).map(|(lo, _)| lo > -tolerance)
            };
            let cost = cells[m].cost_of(config);
            if costs_everywhere && let Some(cost) = cost {
                pareto.push(ParetoPoint {
                    label: label.to_string(),
                    model: Some(labels[m].clone()),
                    cost,
                    score: gain.config.clone(),
                    on_front: false,
                });
            }
            rows.push(SensingRow {
                model: labels[m].clone(),
                encoding: cells[m].encoding.clone(),
                cost,
                gain,
                vs_reference,
                within_tolerance,
            });
        }
        let cheapest = rows
            .iter()
            .filter(|r| r.within_tolerance == Some(true))
            .filter_map(|r| Some((r.model.clone(), r.cost?)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(l, _)| l);
        configs.push(SensingConfig { label: label.to_string(), config: id.to_string(), rows, cheapest });
    }
    if !costs_everywhere {
        pareto.clear();
    }
    mark_front(&mut pareto);
    pareto.sort_by(|a, b| a.cost.total_cmp(&b.cost).then(b.score.mean.total_cmp(&a.score.mean)));
    // The runs, each once: those without touch from the first model's experiment.
    let mut runs = Vec::new();
    for (m, e) in exps.iter().enumerate() {
        for c in &e.configs {
            let Some(config) = TactileConfig::parse_id(&c.config) else { continue };
            if config.is_empty() && m > 0 {
                continue;
            }
            let model = (!config.is_empty()).then_some(m);
            runs.extend(c.seed_scores.iter().map(|s| SensedRun { config, model, seed: s.seed, score: s.score }));
        }
    }
    let (ranking, ranking_problem) = match ranking(&runs, &cells, reference, tolerance, permutations.min(1000), seed) {
        Ok(mut r) => {
            match interaction(&runs, labels.len(), permutations, seed) {
                Ok(t) => r.interaction = Some(t),
                Err(e) => r.interaction_problem = Some(e),
            }
            (Some(r), None)
        }
        Err(e) => (None, Some(e)),
    };
    let mut out = SensingComparison {
        sweep: sweep.into(),
        object: object.into(),
        models: labels.clone(),
        reference: labels[reference].clone(),
        tolerance,
        tolerance_share: TOLERANCE_SHARE,
        configs,
        pareto,
        ranking,
        ranking_problem,
        sentence: String::new(),
    };
    out.sentence = sentence(&out);
    out
}

/// The answer in a few sentences.
pub fn sentence(s: &SensingComparison) -> String {
    lines(s).join(". ") + "."
}

/// The answer, one sentence per configuration, the front and the ranking.
pub fn lines(s: &SensingComparison) -> Vec<String> {
    let mut parts = Vec::new();
    for c in &s.configs {
        let per: Vec<String> = c
            .rows
            .iter()
            .map(|r| {
                let vs = r.vs_reference.as_ref().map_or_else(String::new, |v| {
                    format!(", {:+.2} {} against {}", v.mean, interval(v.ci), s.reference)
                });
                format!("{} {:.2} {}{vs}", r.model, r.gain.config.mean, interval(r.gain.config.ci))
            })
            .collect();
        let mut p = format!("{}: {}", c.label, per.join("; "));
        let gains: Vec<String> = c
            .rows
            .iter()
            .filter_map(|r| r.gain.paired.as_ref().map(|g| format!("{} {:+.2} {}", r.model, g.mean, interval(g.ci))))
            .collect();
        if !gains.is_empty() {
            p += &format!(". Gain over B1, paired by seed: {}", gains.join("; "));
        }
        p += &match &c.cheapest {
            Some(m) if *m == s.reference => format!(
                ". No cheaper model is shown to be within {:.2} ({:.0} % of {}'s score) of {}; the intervals are too wide or lie below",
                s.tolerance,
                100.0 * s.tolerance_share,
                s.reference,
                s.reference
            ),
            Some(m) => format!(
                ". The cheapest model shown to be within {:.2} ({:.0} % of its score) of {}: {m}",
                s.tolerance,
                100.0 * s.tolerance_share,
                s.reference
            ),
            None => ". The plan gives no costs, so no model is cheapest".to_string(),
        };
        parts.push(p);
    }
    let front: Vec<String> = s
        .pareto
        .iter()
        .filter(|p| p.on_front)
        .map(|p| {
            format!(
                "{}{} (cost {}, {:.2})",
                p.label,
                p.model.as_ref().map_or(String::new(), |m| format!(" {m}")),
                p.cost,
                p.score.mean
            )
        })
        .collect();
    if !front.is_empty() {
        parts.push(format!("Pareto front of cost against the mean score: {}", front.join(", ")));
    }
    match (&s.ranking, &s.ranking_problem) {
        (Some(r), _) => {
            let agree: Vec<String> = r
                .agreement
                .iter()
                .map(|a| format!("{} tau {:+.2} {} over {} regions", a.model, a.tau, interval(a.ci), a.regions))
                .collect();
            let mut p = format!(
                "Does the ranking of regions depend on the model? Rank agreement with {}: {}",
                s.reference,
                agree.join("; ")
            );
            match (&r.interaction, &r.interaction_problem) {
                (Some(t), _) => {
                    p += &format!(
                        "; region x model interaction F = {:.2} on {} and {} df, permutation p = {:.3}",
                        t.f, t.df, t.df_residual, t.test.p_value
                    )
                }
                (None, Some(e)) => p += &format!("; no interaction test: {e}"),
                (None, None) => {}
            }
            parts.push(p);
        }
        (None, Some(e)) => parts.push(format!("The ranking of regions across models is not answered: {e}")),
        (None, None) => {}
    }
    parts
}

fn lo(ci: Option<(f64, f64)>) -> String {
    num(ci.map(|c| c.0))
}

fn hi(ci: Option<(f64, f64)>) -> String {
    num(ci.map(|c| c.1))
}

/// Every configuration under every model as one table.
pub fn table(all: &[SensingComparison]) -> Table {
    let mut rows = Vec::new();
    for s in all {
        for c in &s.configs {
            for r in &c.rows {
                let g = &r.gain;
                let p = g.paired.as_ref();
                let v = r.vs_reference.as_ref();
                rows.push(vec![
                    s.sweep.clone(),
                    s.object.clone(),
                    c.label.clone(),
                    r.model.clone(),
                    r.encoding.clone().unwrap_or_default(),
                    num(r.cost),
                    num(Some(g.config.mean)),
                    lo(g.config.ci),
                    hi(g.config.ci),
                    g.config.seeds.to_string(),
                    num(p.map(|p| p.mean)),
                    lo(p.and_then(|p| p.ci)),
                    hi(p.and_then(|p| p.ci)),
                    num(v.map(|v| v.mean)),
                    lo(v.and_then(|v| v.ci)),
                    hi(v.and_then(|v| v.ci)),
                    r.within_tolerance.map_or_else(String::new, |w| w.to_string()),
                    num(g.improvement.as_ref().map(|i| i.p)),
                    if c.cheapest.as_deref() == Some(r.model.as_str()) { "yes".into() } else { String::new() },
                ]);
            }
        }
    }
    let header = [
        "sweep",
        "object",
        "config",
        "model",
        "encoding",
        "cost",
        "score",
        "score_lo",
        "score_hi",
        "seeds",
        "gain_b1",
        "gain_b1_lo",
        "gain_b1_hi",
        "vs_reference",
        "vs_reference_lo",
        "vs_reference_hi",
        "within_tolerance",
        "p_improvement",
        "cheapest_within_tolerance",
    ];
    Table {
        caption: "Sensing models: each configuration's score under each model (95 % t-interval over seeds), its gain \
            over B1 and its difference to the reference model (wrench6), both paired by seed; within the tolerance: \
            the difference's interval lies above minus 10 % of the reference's score; the cheapest such model"
            .into(),
        header: header.map(String::from).to_vec(),
        rows,
    }
}

/// Rank agreement and the interaction test as one table.
pub fn ranking_table(all: &[SensingComparison]) -> Table {
    let mut rows = Vec::new();
    for s in all {
        let Some(r) = &s.ranking else {
            rows.push(vec![
                s.sweep.clone(),
                s.object.clone(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                s.ranking_problem.clone().unwrap_or_default(),
            ]);
            continue;
        };
        let t = r.interaction.as_ref();
        for a in &r.agreement {
            rows.push(vec![
                s.sweep.clone(),
                s.object.clone(),
                a.model.clone(),
                num(Some(a.tau)),
                lo(a.ci),
                hi(a.ci),
                a.regions.to_string(),
                a.resamples.to_string(),
                num(t.map(|t| t.f)),
                t.map_or_else(String::new, |t| format!("{}/{}", t.df, t.df_residual)),
                num(t.map(|t| t.test.p_value)),
                r.interaction_problem.clone().unwrap_or_default(),
            ]);
        }
    }
    Table {
        caption: "Does the ranking of regions depend on the sensing model? Kendall's tau-b between each model's \
            centred region effects and the reference's (95 % interval over bootstrap resamples of the seeds), and the \
            region x model interaction (F, its degrees of freedom, Freedman-Lane permutation p-value)"
            .into(),
        header: [
            "sweep",
            "object",
            "model",
            "tau",
            "tau_lo",
            "tau_hi",
            "regions",
            "resamples",
            "interaction_f",
            "df",
            "interaction_p",
            "note",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }
}

/// Per region: each model's centred effect, its difference to the reference and the cheapest model.
pub fn regions_table(all: &[SensingComparison]) -> Table {
    let mut rows = Vec::new();
    for s in all {
        for r in s.ranking.iter().flat_map(|r| &r.regions) {
            for (model, effect, ci) in &r.effects {
                rows.push(vec![
                    s.sweep.clone(),
                    s.object.clone(),
                    r.region.clone(),
                    model.clone(),
                    num(Some(*effect)),
                    lo(*ci),
                    hi(*ci),
                    if r.cheapest.as_deref() == Some(model.as_str()) { "yes".into() } else { String::new() },
                ]);
            }
        }
    }
    Table {
        caption:
            "Per region and sensing model: the centred region effect, the bootstrap interval of its difference to \
            the reference's, and the cheapest model within the tolerance"
                .into(),
        header: ["sweep", "object", "region", "model", "effect", "vs_reference_lo", "vs_reference_hi", "cheapest"]
            .map(String::from)
            .to_vec(),
        rows,
    }
}

/// Each model's gain over B1 for one configuration as a forest plot.
pub fn forest(s: &SensingComparison, c: &SensingConfig, score_meaning: &str) -> crate::plots::RankPlot {
    crate::plots::RankPlot {
        title: format!("{} - B1 under each sensing model ({}, {})", c.label, s.sweep, s.object),
        x_label: "gain over B1 on the score, paired by seed".into(),
        footnote: format!(
            "score: {score_meaning}. Points: mean gain over the seeds both finished; bars: 95 % t-interval over \
                seeds; B1 has no sensor and is the same runs for every model. {}",
            c.rows
                .iter()
                .filter_map(|r| r.cost.map(|k| format!("{} costs {k}", r.model)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        top_k: 0,
        rows: c
            .rows
            .iter()
            .map(|r| crate::plots::RankRow {
                name: r.model.clone(),
                effect: r.gain.paired.as_ref().map(|p| p.mean),
                ci: r.gain.paired.as_ref().and_then(|p| p.ci),
                rank_set: None,
                p_top_k: None,
                note: None,
            })
            .collect(),
    }
}

/// The cost-score plane of one comparison.
pub fn cost_plot(s: &SensingComparison, score_meaning: &str) -> crate::plots::CostPlot {
    crate::plots::CostPlot {
        title: format!("Sensor cost against score ({}, {})", s.sweep, s.object),
        x_label: "sensor cost of the configuration (the plan's costs, summed over its regions)".into(),
        y_label: "score".into(),
        footnote: format!(
            "score: {score_meaning}. Points: mean over seeds; bars: 95 % t-interval over seeds; filled and joined: the \
                Pareto front on the mean (nothing cheaper or as cheap scores more). A front point whose interval \
                overlaps a cheaper point's is not shown to be better than it. Points whose label would overlap \
                another are unlabelled; sensing_models.csv has every point."
        ),
        points: s
            .pareto
            .iter()
            .map(|p| crate::plots::CostPoint {
                name: p.model.as_ref().map_or_else(|| p.label.clone(), |m| format!("{} {m}", p.label)),
                cost: p.cost,
                score: p.score.mean,
                ci: p.score.ci,
                on_front: p.on_front,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unpriced(label: &str) -> SensingCell {
        SensingCell { label: label.into(), encoding: None, cost: None, region_cost: vec![] }
    }

    fn cfg(names: &[&str]) -> TactileConfig {
        TactileConfig::from_names(names.iter().copied()).expect("known")
    }

    /// Leave-one-out over three fingertips with B1, four seeds, under two models; `effects[m][r]`
    /// is region r's effect under model m, `noise` the seed-to-seed spread.
    fn sweep(effects: [[f64; 3]; 2], noise: f64) -> Vec<SensedRun> {
        let tips = ["FFdis", "MFdis", "THdis"];
        let configs: Vec<Vec<usize>> = vec![vec![0, 1, 2], vec![1, 2], vec![0, 2], vec![0, 1], vec![0], vec![2]];
        let mut rng = SplitMix64::new(7);
        let mut runs = Vec::new();
        for seed in 0..4u64 {
            let shift = noise * (rng.next_f64() - 0.5);
            runs.push(SensedRun { config: TactileConfig::default(), model: None, seed, score: 1.0 + shift });
            for (m, eff) in effects.iter().enumerate() {
                for c in &configs {
                    let score = 1.0 + shift + c.iter().map(|&i| eff[i]).sum::<f64>() + noise * (rng.next_f64() - 0.5);
                    let names: Vec<&str> = c.iter().map(|&i| tips[i]).collect();
                    runs.push(SensedRun { config: cfg(&names), model: Some(m), seed, score });
                }
            }
        }
        runs
    }

    #[test]
    fn kendall_tau_counts_pairs() {
        assert_eq!(kendall_tau(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
        assert_eq!(kendall_tau(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        // Pairs: (1,2) concordant, (1,3) concordant, (2,3) discordant: (2 - 1) / 3.
        assert!((kendall_tau(&[1.0, 2.0, 3.0], &[1.0, 3.0, 2.0]).unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(kendall_tau(&[1.0], &[1.0]), None);
        assert_eq!(kendall_tau(&[1.0, 1.0], &[2.0, 2.0]), None);
    }

    #[test]
    fn a_reversed_ranking_is_an_interaction_and_disagrees() {
        let runs = sweep([[1.0, 0.5, 0.0], [0.0, 0.5, 1.0]], 0.1);
        let t = interaction(&runs, 2, 499, 1).expect("a test");
        assert!(t.test.p_value < 0.01, "{t:?}");
        assert_eq!(t.df, 3, "B1 and singletons identify three region effects per model; all three can differ");
        let cells = [unpriced("wrench6"), unpriced("binary")];
        let r = ranking(&runs, &[&cells[0], &cells[1]], 0, 0.1, 200, 1).expect("identified");
        let a = &r.agreement[0];
        assert_eq!((a.model.as_str(), a.regions), ("binary", 3));
        assert!((a.tau + 1.0).abs() < 1e-9, "{a:?}");
        let (lo, hi) = a.ci.expect("an interval");
        assert!(hi < 0.0 && lo >= -1.0, "{a:?}");
    }

    #[test]
    fn a_shared_ranking_is_no_interaction_and_agrees() {
        // The second model only shifts every score: the same region effects.
        let mut runs = sweep([[1.0, 0.5, 0.0], [1.0, 0.5, 0.0]], 0.3);
        for r in runs.iter_mut().filter(|r| r.model == Some(1)) {
            r.score -= 0.4;
        }
        let t = interaction(&runs, 2, 499, 1).expect("a test");
        assert!(t.test.p_value > 0.05, "{t:?}");
        let cells = [
            SensingCell {
                label: "wrench6".into(),
                encoding: Some("wrench6".into()),
                cost: Some(10.0),
                region_cost: vec![],
            },
            SensingCell {
                label: "binary".into(),
                encoding: Some("binary".into()),
                cost: Some(1.0),
                region_cost: vec![],
            },
        ];
        let r = ranking(&runs, &[&cells[0], &cells[1]], 0, 0.5, 200, 1).expect("identified");
        assert!(r.agreement[0].tau > 0.9, "{:?}", r.agreement);
        // Centred effects are the same under both, so binary is within the tolerance and cheaper.
        assert!(r.regions.iter().all(|x| x.cheapest.as_deref() == Some("binary")), "{:?}", r.regions);
    }

    #[test]
    fn one_region_set_answers_no_ranking() {
        let runs: Vec<SensedRun> = (0..3u64)
            .flat_map(|seed| {
                let b2 = cfg(&["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]);
                [
                    SensedRun { config: TactileConfig::default(), model: None, seed, score: 1.0 },
                    SensedRun { config: b2, model: Some(0), seed, score: 1.5 + seed as f64 * 0.1 },
                    SensedRun { config: b2, model: Some(1), seed, score: 1.2 },
                ]
            })
            .collect();
        assert!(interaction(&runs, 2, 99, 0).unwrap_err().contains("no region is in some"));
        let cells = [unpriced("a"), unpriced("b")];
        let e = ranking(&runs, &[&cells[0], &cells[1]], 0, 0.1, 50, 0).unwrap_err();
        assert!(e.contains("identifies 0 centred region effect"), "{e}");
    }

    #[test]
    fn the_front_keeps_what_nothing_cheaper_beats() {
        let p = |cost: f64, mean: f64| ParetoPoint {
            label: format!("{cost}"),
            model: None,
            cost,
            score: Level { mean, ci: None, seeds: 1, sd: 0.0 },
            on_front: false,
        };
        let mut pts = vec![p(0.0, 1.0), p(5.0, 2.0), p(2.5, 0.5), p(10.0, 1.9), p(50.0, 2.5), p(5.0, 1.5)];
        mark_front(&mut pts);
        let on: Vec<f64> = pts.iter().filter(|x| x.on_front).map(|x| x.cost).collect();
        assert_eq!(on, [0.0, 5.0, 50.0]);
    }
}
