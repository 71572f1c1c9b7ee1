//! The adaptive placement search: after each round of runs, refit the additive model
//! ([`crate::model`]), ask how sure it is of the best `top` regions, and either stop or choose
//! the next batch of configurations to separate them; and, from any runs, the best set of each
//! size built greedily region by region, with the Pareto front of predicted score against the
//! number of sensors.
//!
//! **How sure.** The fitted coefficients are drawn from their approximate posterior, normal
//! around the estimate with covariance `phi * (Z^T W Z)^+`, where `phi` is itself drawn from its
//! scaled inverse chi-square with the model's residual degrees of freedom (so few degrees of
//! freedom widen the draws as a t distribution would). In each draw the best `top` pool regions
//! are the truth of that draw; the estimated set counts as separated in it when its summed
//! effect falls short of that draw's best set by at most `tolerance` successes. The share of
//! draws where it does is the probability that the estimated set is the best one within the
//! tolerance; the search stops when it reaches `confidence`.
//!
//! **What next.** The draws where the estimated set fails name the pairs at fault: a region
//! inside the estimated set and one outside that the draw's best set holds instead. Each such
//! pair `(i, j)` weighs by the share of draws that fault it; the next configurations are chosen
//! one at a time to reduce `sum w_ij Var(beta_i - beta_j)` most (greedy variance reduction, the
//! information matrix updated by Sherman-Morrison after each pick), among every configuration
//! of `k` pool regions not yet planned (a deterministic sample of them when there are too many,
//! with configurations built around the most ambiguous pairs added).
//!
//! Everything is deterministic given the observations, the configurations planned so far and
//! the design's `seed`.

use crate::importance::Observation;
use crate::model::{Design, Groups, Model, RegionStatus};
use crate::stats;
use serde::Serialize;
use tactile_core::TactileConfig;
use tactile_core::design::AdaptiveParams;
use tactile_core::regions::{self, REGION_COUNT};
use tactile_core::rng::SplitMix64;

/// Posterior draws behind the stop rule and the pair weights.
pub const DRAWS: usize = 1000;
/// Most candidate configurations scored per pick (all of them when there are fewer).
pub const CANDIDATES: usize = 1500;

/// How the search draws and scores (the defaults are what `tactile run` uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SearchOptions {
    /// Posterior draws.
    pub draws: usize,
    /// Most candidate configurations per pick.
    pub candidates: usize,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions { draws: DRAWS, candidates: CANDIDATES }
    }
}

/// Why the search stopped.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Stop {
    /// The estimated best set is separated at the stated confidence.
    Separated {
        /// The probability that it is the best set within the tolerance.
        probability: f64,
    },
    /// The budget of configurations is spent.
    Budget {
        /// The probability reached (`None` when the model could not draw).
        probability: Option<f64>,
    },
    /// Every configuration of `k` pool regions is planned.
    Exhausted {
        /// The probability reached (`None` when the model could not draw).
        probability: Option<f64>,
    },
}

/// What the search decided after the runs so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The estimated best `top` pool regions (catalog order); empty while the model cannot rank
    /// them.
    pub top: Vec<usize>,
    /// The probability that they are the best set within the tolerance (`None` while the model
    /// has no residual degrees of freedom or leaves some pool region unidentified).
    pub probability: Option<f64>,
    /// Configurations of the design planned so far (they count against the budget).
    pub planned: usize,
    /// Stop, with the reason; `None` when the search goes on with `next`.
    pub stop: Option<Stop>,
    /// The next round's configurations (empty when stopping).
    pub next: Vec<TactileConfig>,
    /// The most ambiguous pair, inside and outside the estimated set, and the share of draws
    /// that fault it.
    pub ambiguous: Option<(usize, usize, f64)>,
}

impl Decision {
    /// One line: why it stops or what it chose and why.
    pub fn describe(&self, p: &AdaptiveParams) -> String {
        let name = |r: usize| regions::names().nth(r).unwrap_or("?");
        let set = if self.top.is_empty() {
            "not ranked yet".to_string()
        } else {
            self.top.iter().map(|r| name(*r)).collect::<Vec<_>>().join(" ")
        };
        let within = if p.tolerance > 0.0 { format!(" within {} successes", p.tolerance) } else { String::new() };
        let sure = |pr: Option<f64>, cmp: &str| match pr {
            Some(v) => format!("P(best {} = {set}{within}) = {v:.2}{cmp}", p.top),
            None => format!("the best {} are not estimable yet", p.top),
        };
        match &self.stop {
            Some(Stop::Separated { probability }) => {
                format!(
                    "stopped: P(best {} = {set}{within}) = {probability:.2} >= {} after {} configurations",
                    p.top, p.confidence, self.planned
                )
            }
            Some(Stop::Budget { probability }) => {
                format!(
                    "stopped: the budget of {} configurations is spent; {}",
                    p.budget,
                    sure(*probability, &format!(" < {}", p.confidence))
                )
            }
            Some(Stop::Exhausted { probability }) => format!(
                "stopped: every configuration of {} pool regions is planned ({}); {}",
                p.k,
                self.planned,
                sure(*probability, "")
            ),
            None => {
                let why = match (self.probability, self.ambiguous) {
                    (Some(pr), Some((i, j, w))) => format!(
                        "P(best {} = {set}{within}) = {pr:.2} < {}; most ambiguous: {} (in) against {} (out), at fault in {:.0} % of draws",
                        p.top,
                        p.confidence,
                        name(i),
                        name(j),
                        w * 100.0
                    ),
                    (Some(pr), None) => format!("P(best {} = {set}{within}) = {pr:.2} < {}", p.top, p.confidence),
                    (None, _) => "the runs so far do not identify every pool region's effect with residual degrees of \
                        freedom: covering the least-seen pairs"
                        .to_string(),
                };
                format!("{} configurations: {why}", self.next.len())
            }
        }
    }
}

/// The posterior of a fitted model: the estimate, a square root of `(Z^T W Z)^+`, `phi` and its
/// degrees of freedom.
struct Posterior {
    model: Model,
    root: Vec<f64>,
}

impl Posterior {
    /// `None` when there is nothing to draw from (no residual degrees of freedom).
    fn of(model: Model) -> Option<Posterior> {
        if model.df == 0 || !model.phi.is_finite() {
            return None;
        }
        let p = model.design.width();
        let (values, vectors) = stats::sym_eigen(&model.info.inverse, p);
        let mut root = vec![0.0; p * p];
        for (j, v) in values.iter().enumerate() {
            let s = v.max(0.0).sqrt();
            for i in 0..p {
                root[i * p + j] = vectors[i * p + j] * s;
            }
        }
        Some(Posterior { model, root })
    }

    /// One draw of the centred effects.
    fn draw(&self, rng: &mut SplitMix64) -> [f64; REGION_COUNT] {
        let p = self.model.design.width();
        let df = self.model.df as f64;
        // Wilson-Hilferty: chi2_df / df ~ (1 - 2/(9 df) + z sqrt(2/(9 df)))^3.
        let a = 2.0 / (9.0 * df);
        let chi = (1.0 - a + rng.normal() * a.sqrt()).max(0.05).powi(3);
        let scale = (self.model.phi / chi).sqrt();
        let z: Vec<f64> = (0..p).map(|_| rng.normal()).collect();
        let coef: Vec<f64> = (0..p)
            .map(|i| self.model.coef[i] + scale * (0..p).map(|j| self.root[i * p + j] * z[j]).sum::<f64>())
            .collect();
        self.model.effects(&coef)
    }
}

/// The `top` largest of `values` over `pool` (finite only), catalog order.
fn best_of(values: &[f64; REGION_COUNT], pool: &[usize], top: usize) -> Vec<usize> {
    let mut idx: Vec<usize> =
        crate::inference::rank_desc(values).into_iter().filter(|r| pool.contains(r)).take(top).collect();
    idx.sort_unstable();
    idx
}

fn sum_of(values: &[f64; REGION_COUNT], set: &[usize]) -> f64 {
    set.iter().map(|r| values[*r]).sum()
}

/// The observations the model uses: every run with touch.
fn groups(obs: &[Observation]) -> Groups {
    Groups::of(obs.iter().filter(|o| !o.config.is_empty()).map(|o| (o.config, o.seed, o.score)))
}

/// The separation of the estimated set and the pair weights from posterior draws.
struct Separation {
    top: Vec<usize>,
    probability: f64,
    /// `(inside, outside, share of draws)` for every pair at fault in some draw, largest first.
    pairs: Vec<(usize, usize, f64)>,
}

fn separation(post: &Posterior, p: &AdaptiveParams, draws: usize, rng: &mut SplitMix64) -> Option<Separation> {
    let est = post.model.effects(&post.model.coef);
    if p.pool.iter().any(|r| !est[*r].is_finite()) {
        return None;
    }
    let top = best_of(&est, &p.pool, p.top);
    let mut ok = 0usize;
    let mut fault = vec![0usize; REGION_COUNT * REGION_COUNT];
    for _ in 0..draws {
        let d = post.draw(rng);
        let best = best_of(&d, &p.pool, p.top);
        if sum_of(&d, &best) - sum_of(&d, &top) <= p.tolerance + 1e-12 {
            ok += 1;
            continue;
        }
        for &i in top.iter().filter(|i| !best.contains(i)) {
            for &j in best.iter().filter(|j| !top.contains(j)) {
                fault[i * REGION_COUNT + j] += 1;
            }
        }
    }
    let mut pairs: Vec<(usize, usize, f64)> = (0..REGION_COUNT * REGION_COUNT)
        .filter(|x| fault[*x] > 0)
        .map(|x| (x / REGION_COUNT, x % REGION_COUNT, fault[x] as f64 / draws as f64))
        .collect();
    pairs.sort_by(|a, b| b.2.total_cmp(&a.2).then((a.0, a.1).cmp(&(b.0, b.1))));
    Some(Separation { top, probability: ok as f64 / draws as f64, pairs })
}

/// Decide after the runs `obs`, with `planned` the design's configurations planned so far
/// (finished or not; they count against the budget and are never chosen again).
pub fn decide(obs: &[Observation], planned: &[TactileConfig], p: &AdaptiveParams) -> Decision {
    decide_with(obs, planned, p, SearchOptions::default())
}

/// [`decide`] with explicit draw and candidate counts.
pub fn decide_with(
    obs: &[Observation],
    planned: &[TactileConfig],
    p: &AdaptiveParams,
    opts: SearchOptions,
) -> Decision {
    let mut planned_set: Vec<TactileConfig> = planned.to_vec();
    planned_set.sort();
    planned_set.dedup();
    // The generator depends on the seed and on how far the search is, never on run order.
    let mut rng =
        SplitMix64::new(p.seed ^ (planned_set.len() as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0xada9_7135);
    let model = Model::fit(&groups(obs));
    let posterior = Posterior::of(model.clone());
    let sep = posterior.as_ref().and_then(|post| separation(post, p, opts.draws.max(1), &mut rng));
    let mut d = Decision {
        top: sep.as_ref().map(|s| s.top.clone()).unwrap_or_default(),
        probability: sep.as_ref().map(|s| s.probability),
        planned: planned_set.len(),
        stop: None,
        next: Vec::new(),
        ambiguous: sep.as_ref().and_then(|s| s.pairs.first().copied()),
    };
    if let Some(s) = &sep
        && s.probability >= p.confidence
    {
        d.stop = Some(Stop::Separated { probability: s.probability });
        return d;
    }
    let room = p.budget.saturating_sub(planned_set.len());
    if room == 0 {
        d.stop = Some(Stop::Budget { probability: d.probability });
        return d;
    }
    let want = room.min(p.batch);
    d.next = match (&sep, &posterior) {
        (Some(s), Some(post)) if !s.pairs.is_empty() && candidates_fit(&post.model, p) => {
            reduce_variance(&post.model, &s.pairs, &planned_set, p, want, opts.candidates, &mut rng)
        }
        _ => cover_pairs(&model, &planned_set, p, want, opts.candidates, &mut rng),
    };
    if d.next.is_empty() {
        d.stop = Some(Stop::Exhausted { probability: d.probability });
    }
    d
}

/// Does the model have a column for every pool region (so a candidate's row is in its span)?
fn candidates_fit(model: &Model, p: &AdaptiveParams) -> bool {
    p.pool.iter().all(|r| model.design.columns.contains(r))
}

/// The number of `k`-subsets of `n`, saturating.
fn binomial(n: usize, k: usize) -> u128 {
    let mut b: u128 = 1;
    for i in 0..k.min(n) {
        b = b.saturating_mul((n - i) as u128) / (i as u128 + 1);
    }
    b
}

/// Candidate configurations: every one of `k` pool regions (plus the fixed ones) not planned,
/// or a deterministic sample of `limit`, plus those built around the `focus` pairs (a region of
/// the pair with `k - 1` others, and the same others with the pair's other region).
fn candidates(
    p: &AdaptiveParams,
    planned: &[TactileConfig],
    focus: &[(usize, usize)],
    limit: usize,
    rng: &mut SplitMix64,
) -> Vec<TactileConfig> {
    let n = p.pool.len();
    let mut out: Vec<TactileConfig> = Vec::new();
    if binomial(n, p.k) <= limit as u128 {
        let mut idx: Vec<usize> = (0..p.k).collect();
        loop {
            out.push(TactileConfig::from_indices(idx.iter().map(|i| p.pool[*i])).union(p.fixed));
            let Some(pos) = (0..p.k).rev().find(|&i| idx[i] < n - p.k + i) else { break };
            idx[pos] += 1;
            for i in pos + 1..p.k {
                idx[i] = idx[i - 1] + 1;
            }
        }
    } else {
        let mut pool = p.pool.clone();
        for _ in 0..limit {
            rng.shuffle(&mut pool);
            out.push(TactileConfig::from_indices(pool[..p.k].iter().copied()).union(p.fixed));
        }
        for &(i, j) in focus {
            let mut others: Vec<usize> = p.pool.iter().copied().filter(|r| *r != i && *r != j).collect();
            for _ in 0..FOCUS_PER_PAIR {
                rng.shuffle(&mut others);
                let rest = &others[..p.k - 1];
                for r in [i, j] {
                    out.push(TactileConfig::from_indices(rest.iter().copied().chain([r])).union(p.fixed));
                }
            }
        }
    }
    out.sort();
    out.dedup();
    out.retain(|c| planned.binary_search(c).is_err());
    out
}

/// Configurations built around each of the most ambiguous pairs, per pair and region.
const FOCUS_PER_PAIR: usize = 12;
/// Pairs configurations are built around.
const FOCUS_PAIRS: usize = 6;

/// Greedy variance reduction of `sum w_ij Var(beta_i - beta_j)`.
fn reduce_variance(
    model: &Model,
    pairs: &[(usize, usize, f64)],
    planned: &[TactileConfig],
    p: &AdaptiveParams,
    want: usize,
    limit: usize,
    rng: &mut SplitMix64,
) -> Vec<TactileConfig> {
    let focus: Vec<(usize, usize)> = pairs.iter().take(FOCUS_PAIRS).map(|(i, j, _)| (*i, *j)).collect();
    let mut pool = candidates(p, planned, &focus, limit, rng);
    let width = model.design.width();
    let col = |r: usize| model.design.columns.iter().position(|c| *c == r).map(|j| j + 1);
    let terms: Vec<(usize, usize, f64)> = pairs.iter().filter_map(|(i, j, w)| Some((col(*i)?, col(*j)?, *w))).collect();
    let mut weights = model.weights.clone();
    weights.sort_by(f64::total_cmp);
    let w_new = weights.get(weights.len() / 2).copied().unwrap_or(1.0);
    let mut inv = model.info.inverse.clone();
    let mut chosen = Vec::new();
    while chosen.len() < want && !pool.is_empty() {
        let mut best: Option<(f64, usize, Vec<f64>)> = None;
        for (ci, c) in pool.iter().enumerate() {
            let z = Design::row_of(&model.design.columns, *c);
            let u: Vec<f64> = (0..width)
                .map(|a| z.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(b, _)| inv[a * width + b]).sum())
                .collect();
            let zu: f64 = z.iter().zip(&u).map(|(a, b)| a * b).sum();
            let gain: f64 =
                terms.iter().map(|(a, b, w)| w * (u[*a] - u[*b]).powi(2)).sum::<f64>() * w_new / (1.0 + w_new * zu);
            if best.as_ref().is_none_or(|(g, _, _)| gain > *g + 1e-15) {
                best = Some((gain, ci, u));
            }
        }
        let Some((_, ci, u)) = best else { break };
        let z = Design::row_of(&model.design.columns, pool[ci]);
        let zu: f64 = z.iter().zip(&u).map(|(a, b)| a * b).sum();
        let f = w_new / (1.0 + w_new * zu);
        for a in 0..width {
            for b in 0..width {
                inv[a * width + b] -= f * u[a] * u[b];
            }
        }
        chosen.push(pool.remove(ci));
    }
    chosen
}

/// While the model cannot draw: the configurations that cover the least-seen pool regions and
/// pairs of them, one at a time.
fn cover_pairs(
    model: &Model,
    planned: &[TactileConfig],
    p: &AdaptiveParams,
    want: usize,
    limit: usize,
    rng: &mut SplitMix64,
) -> Vec<TactileConfig> {
    let mut pool = candidates(p, planned, &[], limit, rng);
    let mut single = [0usize; REGION_COUNT];
    let mut pair = vec![0usize; REGION_COUNT * REGION_COUNT];
    let count = |c: TactileConfig, single: &mut [usize; REGION_COUNT], pair: &mut Vec<usize>| {
        let idx: Vec<usize> = c.indices().into_iter().filter(|r| p.pool.contains(r)).collect();
        for (a, &i) in idx.iter().enumerate() {
            single[i] += 1;
            for &j in &idx[a + 1..] {
                pair[i * REGION_COUNT + j] += 1;
            }
        }
    };
    for c in planned.iter().chain(&model.configs) {
        count(*c, &mut single, &mut pair);
    }
    let mut chosen = Vec::new();
    while chosen.len() < want && !pool.is_empty() {
        let score = |c: &TactileConfig| {
            let idx: Vec<usize> = c.indices().into_iter().filter(|r| p.pool.contains(r)).collect();
            let mut s = 0.0;
            for (a, &i) in idx.iter().enumerate() {
                s += REGION_COUNT as f64 / (1.0 + single[i] as f64);
                for &j in &idx[a + 1..] {
                    s += 1.0 / (1.0 + pair[i * REGION_COUNT + j] as f64);
                }
            }
            s
        };
        let mut best = 0;
        for ci in 1..pool.len() {
            if score(&pool[ci]) > score(&pool[best]) + 1e-12 {
                best = ci;
            }
        }
        let c = pool.remove(best);
        count(c, &mut single, &mut pair);
        chosen.push(c);
    }
    chosen
}

/// The best set of one size that the fitted model predicts, built greedily region by region.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Selection {
    /// Sensors in the set (the fixed ones included).
    pub count: usize,
    /// Its regions, in the order they were added (the fixed ones first).
    pub regions: Vec<String>,
    /// The model's predicted score of the set, where the design identifies it (configurations of
    /// one size identify predictions of that size only).
    pub predicted: Option<f64>,
    /// A 95 % interval of the prediction.
    pub interval: Option<(f64, f64)>,
    /// The summed centred effect of the regions added (comparable between sets of one size).
    pub summed_effect: f64,
    /// On the Pareto front: no set with fewer sensors is predicted to score as high.
    pub on_front: bool,
}

/// Sets of every size from `fixed` plus one pool region up to every pool region: each the
/// previous one plus the pool region with the largest estimated effect (greedy forward
/// selection on the additive model), with its predicted score; the Pareto front of predicted
/// score against sensor count marked. Empty when the runs identify no pool region.
pub fn greedy_front(obs: &[Observation], pool: &[usize], fixed: TactileConfig) -> Vec<Selection> {
    let model = Model::fit(&groups(obs));
    let effects = model.effects(&model.coef);
    let names: Vec<&str> = regions::names().collect();
    let mut left: Vec<usize> =
        pool.iter().copied().filter(|r| !fixed.contains(*r) && effects[*r].is_finite()).collect();
    let mut set = fixed;
    let mut order: Vec<String> = fixed.indices().into_iter().map(|r| names[r].to_string()).collect();
    let mut summed = 0.0;
    let mut out: Vec<Selection> = Vec::new();
    let t = stats::t975(model.df);
    while !left.is_empty() {
        let (pos, _) = left
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |acc, (i, r)| if effects[*r] > acc.1 { (i, effects[*r]) } else { acc });
        let r = left.remove(pos);
        set = set.union(TactileConfig::from_indices([r]));
        order.push(names[r].to_string());
        summed += effects[r];
        let predicted = model.predict(set);
        let interval = predicted.and_then(|m| {
            let z = Design::row_of(&model.design.columns, set);
            let se = (model.phi * model.scale(&z).powi(2)).sqrt();
            (se.is_finite() && t.is_finite()).then_some((m - t * se, m + t * se))
        });
        out.push(Selection {
            count: set.len(),
            regions: order.clone(),
            predicted,
            interval,
            summed_effect: summed,
            on_front: false,
        });
    }
    let mut best = f64::NEG_INFINITY;
    for s in &mut out {
        if let Some(v) = s.predicted
            && v > best
        {
            s.on_front = true;
            best = v;
        }
    }
    out
}

/// The best `size` pool regions (plus `fixed`) for the runs so far: the greedy selection of that
/// size, or `None` when the runs identify fewer pool regions.
pub fn best_set(obs: &[Observation], pool: &[usize], fixed: TactileConfig, size: usize) -> Option<Selection> {
    greedy_front(obs, pool, fixed).into_iter().find(|s| s.count == size + fixed.len())
}

/// Which pool regions' effects the runs leave unidentified, with the reason (for the report).
pub fn unidentified(obs: &[Observation], pool: &[usize]) -> Vec<(String, String)> {
    let model = Model::fit(&groups(obs));
    let names: Vec<&str> = regions::names().collect();
    pool.iter()
        .filter_map(|r| {
            model.status[*r]
                .reason()
                .filter(|_| model.status[*r] != RegionStatus::Estimable)
                .map(|why| (names[*r].to_string(), why))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{self, Noise};
    use tactile_core::design::{DesignConfig, generate};

    fn params(extra: &str) -> AdaptiveParams {
        let t: toml::Table = format!("kind = 'adaptive'\n{extra}").parse().expect("toml");
        match DesignConfig::from_table(t).expect("design") {
            DesignConfig::Adaptive(p) => p,
            other => panic!("{other:?}"),
        }
    }

    fn first_round(p: &AdaptiveParams) -> Vec<TactileConfig> {
        generate(&DesignConfig::Adaptive(p.clone())).expect("first round").into_iter().map(|c| c.config).collect()
    }

    /// Effects 0, 1, 2, ... over the catalog, times `scale`.
    fn ladder(scale: f64) -> [f64; REGION_COUNT] {
        std::array::from_fn(|r| r as f64 * scale)
    }

    #[test]
    fn huge_effects_stop_after_the_first_round_with_the_true_set() {
        let p = params("k = 5\ntop = 5\ninitial = 30\nbatch = 6\nbudget = 60");
        let planned = first_round(&p);
        let beta = ladder(10.0);
        let obs = simulate::sweep(&planned, 1, &beta, Noise::study(2.0), &mut SplitMix64::new(1));
        let d = decide(&obs, &planned, &p);
        assert!(matches!(d.stop, Some(Stop::Separated { .. })), "{d:?}");
        assert_eq!(d.top, vec![14, 15, 16, 17, 18]);
        assert!(d.next.is_empty());
        assert!(d.describe(&p).starts_with("stopped: P(best 5 = "), "{}", d.describe(&p));
    }

    #[test]
    fn the_next_round_holds_the_ambiguous_regions_and_is_new_and_deterministic() {
        let p = params("k = 5\ntop = 5\ninitial = 24\nbatch = 8\nbudget = 200");
        let planned = first_round(&p);
        // Regions 14..18 clearly best, but 13 (out) and 14 (in) nearly tied.
        let mut beta = ladder(0.2);
        for (r, b) in beta.iter_mut().enumerate() {
            *b += if r >= 14 { 4.0 } else { 0.0 };
        }
        beta[13] = beta[14] - 0.05 + 4.0;
        let obs = simulate::sweep(&planned, 1, &beta, Noise::study(4.0), &mut SplitMix64::new(7));
        let d = decide(&obs, &planned, &p);
        assert!(d.stop.is_none(), "{d:?}");
        assert_eq!(d.next.len(), 8);
        let (i, j, _) = d.ambiguous.expect("an ambiguous pair");
        let holding = d.next.iter().filter(|c| c.contains(i) != c.contains(j)).count();
        assert!(
            holding >= 6,
            "most chosen configurations hold exactly one of the ambiguous pair ({i}, {j}): {holding} of 8: {:?}",
            d.next
        );
        for c in &d.next {
            assert_eq!(c.len(), 5);
            assert!(!planned.contains(c), "{c} was planned already");
        }
        let mut distinct = d.next.clone();
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), 8, "distinct");
        let mut shuffled = obs.clone();
        shuffled.reverse();
        assert_eq!(decide(&shuffled, &planned, &p), d, "the same runs in another order decide the same");
        let other = AdaptiveParams { seed: 99, ..p.clone() };
        assert_eq!(decide(&obs, &planned, &other).top, d.top);
    }

    #[test]
    fn the_budget_is_respected_and_stops_the_search() {
        let p = params("k = 5\ntop = 5\ninitial = 24\nbatch = 8\nbudget = 30");
        let planned = first_round(&p);
        let zero = [0.0; REGION_COUNT];
        let mut rng = SplitMix64::new(3);
        let obs = simulate::sweep(&planned, 1, &zero, Noise::study(10.0), &mut rng);
        let d = decide(&obs, &planned, &p);
        assert!(d.stop.is_none(), "no effects: nothing separated: {d:?}");
        assert_eq!(d.next.len(), 6, "only 6 of the batch's 8 fit the budget of 30");
        let mut all = planned.clone();
        all.extend(&d.next);
        let mut obs2 = obs.clone();
        obs2.extend(simulate::sweep(&d.next, 1, &zero, Noise::study(10.0), &mut rng));
        let d2 = decide(&obs2, &all, &p);
        assert!(matches!(d2.stop, Some(Stop::Budget { .. })), "{d2:?}");
        assert!(d2.describe(&p).contains("budget of 30"), "{}", d2.describe(&p));
    }

    #[test]
    fn without_residual_degrees_of_freedom_it_covers_pairs_and_exhausts_small_pools() {
        // 4 regions, k = 2: 6 configurations in all; 4 planned leave 2.
        let p =
            params("k = 2\ntop = 1\npool = ['FFdis', 'MFdis', 'RFdis', 'LFdis']\ninitial = 4\nbatch = 5\nbudget = 20");
        let planned = first_round(&p);
        assert_eq!(planned.len(), 4);
        let obs = simulate::sweep(&planned, 1, &ladder(0.1), Noise::study(5.0), &mut SplitMix64::new(2));
        let d = decide(&obs, &planned, &p);
        assert_eq!(d.probability, None, "4 configurations, rank 4: nothing left to estimate phi: {d:?}");
        assert_eq!(d.next.len(), 2, "only two configurations are left: {d:?}");
        let mut all = planned.clone();
        all.extend(&d.next);
        let d2 = decide(&obs, &all, &p);
        assert!(matches!(d2.stop, Some(Stop::Exhausted { .. })), "{d2:?}");
    }

    #[test]
    fn greedy_selection_finds_the_best_sets_and_the_front_needs_sizes_the_design_identifies() {
        let beta = ladder(1.0);
        let configs = simulate::subsets(5, 40, 0);
        let obs = simulate::sweep(&configs, 1, &beta, Noise::study(1.0), &mut SplitMix64::new(5));
        let pool: Vec<usize> = (0..REGION_COUNT).collect();
        let front = greedy_front(&obs, &pool, TactileConfig::NONE);
        assert_eq!(front.len(), REGION_COUNT);
        let five = best_set(&obs, &pool, TactileConfig::NONE, 5).expect("five");
        assert_eq!(five.regions.len(), 5);
        assert_eq!(five.regions[0], regions::names().nth(18).expect("name"), "the largest effect comes first");
        let idx: Vec<usize> = five.regions.iter().map(|n| regions::index_of(n).expect("region")).collect();
        assert_eq!(simulate::shortfall(&beta, &idx), 0.0, "{:?}", five.regions);
        // Only 5-region sets are identified by a design of 5-region configurations.
        assert!(five.predicted.is_some() && five.on_front);
        let (lo, hi) = five.interval.expect("interval");
        let truth = simulate::truth(TactileConfig::from_indices(idx), &beta);
        assert!(lo <= truth && truth <= hi, "{lo} {truth} {hi}");
        assert!(front.iter().filter(|s| s.count != 5).all(|s| s.predicted.is_none() && !s.on_front));
        // With sizes 3 and 5 in the design, both are predicted; the front keeps the higher larger set.
        let mut mixed = obs.clone();
        mixed.extend(simulate::sweep(
            &simulate::subsets(3, 30, 1),
            1,
            &beta,
            Noise::study(1.0),
            &mut SplitMix64::new(6),
        ));
        let f = greedy_front(&mixed, &pool, TactileConfig::NONE);
        let three = f.iter().find(|s| s.count == 3).expect("three");
        let fives = f.iter().find(|s| s.count == 5).expect("five");
        assert!(three.predicted.is_some() && fives.predicted.is_some() && three.on_front && fives.on_front, "{f:?}");
        assert!(fives.predicted > three.predicted);
    }
}
