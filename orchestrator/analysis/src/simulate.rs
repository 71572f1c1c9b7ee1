//! Simulated sweeps with planted region effects: the truth that the benchmarks
//! (`examples/power.rs`, `examples/calibration.rs`) and the tests check the analysis against.
//!
//! A simulated run of configuration `c` scores `MEAN_SCORE + sum of its regions' effects +
//! config_sd * e_c + seed_sd * e_run`, where `e_c` is drawn once per configuration (how far it
//! lies off the additive model) and `e_run` once per run, both standard normal or, for heavy
//! tails, Student's t with 3 degrees of freedom scaled to unit variance; runs go missing at
//! random with probability `missing` (a crashed or unfinished run).

use crate::importance::{ImportanceOptions, Observation, importance};
use tactile_core::TactileConfig;
use tactile_core::design::{Balance, SubsetsParams, subsets as design_subsets};
use tactile_core::regions::REGION_COUNT;
use tactile_core::rng::SplitMix64;

/// Mean configuration score of the simulations (consecutive successes; the study's Table I).
pub const MEAN_SCORE: f64 = 25.0;
/// The study's range of the region means of its 5-of-19 tennis experiment, as a share of the
/// smallest one.
pub const STUDY_SPREAD: f64 = 0.184;
/// The shape of the study's Table II tennis column (its normalised values, catalog order).
pub const STUDY_SHAPE: [f64; REGION_COUNT] = [
    0.612, 0.0, 0.693, 0.484, 0.610, 0.106, 0.351, 0.833, 0.882, 0.047, 0.471, 0.568, 0.643, 0.672, 0.197, 0.676,
    0.813, 0.391, 1.0,
];

/// Evenly spaced effects (in a scrambled catalog order).
pub fn even_shape() -> [f64; REGION_COUNT] {
    std::array::from_fn(|r| ((r * 7) % REGION_COUNT) as f64 / (REGION_COUNT - 1) as f64)
}

/// Effects of `shape`, centred and scaled so that the study's estimator on a balanced design of
/// `k` of the 19 regions spans [`STUDY_SPREAD`] of its minimum around [`MEAN_SCORE`].
///
/// On such a design the study's region means are `m_r = M + (1 - c)(beta_r - mean beta)` with
/// `c = (k - 1) / 18`, which fixes the scale.
pub fn scaled(shape: [f64; REGION_COUNT], k: usize) -> [f64; REGION_COUNT] {
    let mean = shape.iter().sum::<f64>() / REGION_COUNT as f64;
    let min_d = shape.iter().map(|s| s - mean).fold(f64::INFINITY, f64::min);
    let range =
        shape.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)) - shape.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    let c = (k - 1) as f64 / (REGION_COUNT - 1) as f64;
    let u = STUDY_SPREAD * MEAN_SCORE / (range - STUDY_SPREAD * min_d);
    let s = u / (1.0 - c);
    std::array::from_fn(|r| (shape[r] - mean) * s)
}

/// The distribution of the noise terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tails {
    /// Standard normal.
    Normal,
    /// Student's t with 3 degrees of freedom, scaled to unit variance.
    Heavy,
}

impl Tails {
    /// One draw with unit variance.
    pub fn draw(self, rng: &mut SplitMix64) -> f64 {
        match self {
            Tails::Normal => rng.normal(),
            Tails::Heavy => {
                let z = rng.normal();
                let chi2: f64 = (0..3).map(|_| rng.normal().powi(2)).sum();
                z / (chi2 / 3.0).sqrt() / 3.0_f64.sqrt()
            }
        }
    }
}

/// The noise of a simulated sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation of a run around its configuration (seed to seed).
    pub seed_sd: f64,
    /// Standard deviation of a configuration around the additive model.
    pub config_sd: f64,
    /// Their distribution.
    pub tails: Tails,
    /// Probability that a run is missing.
    pub missing: f64,
}

impl Noise {
    /// Seed noise of `pct` per cent of [`MEAN_SCORE`] and configuration noise of half that,
    /// normal, nothing missing (the power benchmark's setting).
    pub fn study(pct: f64) -> Noise {
        let sd = MEAN_SCORE * pct / 100.0;
        Noise { seed_sd: sd, config_sd: sd / 2.0, tails: Tails::Normal, missing: 0.0 }
    }

    /// The same with heavy tails and a share of runs missing.
    pub fn real(pct: f64, missing: f64) -> Noise {
        Noise { tails: Tails::Heavy, missing, ..Noise::study(pct) }
    }
}

/// The true mean score of configuration `c`.
pub fn truth(c: TactileConfig, beta: &[f64; REGION_COUNT]) -> f64 {
    MEAN_SCORE + c.indices().iter().map(|r| beta[*r]).sum::<f64>()
}

/// The runs of `configs` with `seeds` seeds each.
pub fn sweep(
    configs: &[TactileConfig],
    seeds: u64,
    beta: &[f64; REGION_COUNT],
    noise: Noise,
    rng: &mut SplitMix64,
) -> Vec<Observation> {
    let mut out = Vec::with_capacity(configs.len() * seeds as usize);
    for c in configs {
        let base = truth(*c, beta) + noise.config_sd * noise.tails.draw(rng);
        for seed in 0..seeds {
            let score = base + noise.seed_sd * noise.tails.draw(rng);
            if noise.missing > 0.0 && rng.next_f64() < noise.missing {
                continue;
            }
            out.push(Observation { config: *c, seed, score });
        }
    }
    out
}

/// The pair-balanced design of `count` configurations of `k` of the 19 regions (the plans'
/// `subsets` design).
pub fn subsets(k: usize, count: usize, seed: u64) -> Vec<TactileConfig> {
    let p =
        SubsetsParams { k, count, seed, families: false, pool: (0..REGION_COUNT).collect(), balance: Balance::Pairs };
    design_subsets(&p, TactileConfig::NONE, "subsets").unwrap_or_default()
}

/// `count` configurations of `k` regions drawn uniformly at random (repeats allowed).
pub fn random_subsets(k: usize, count: usize, rng: &mut SplitMix64) -> Vec<TactileConfig> {
    (0..count)
        .map(|_| {
            let mut idx: Vec<usize> = (0..REGION_COUNT).collect();
            rng.shuffle(&mut idx);
            TactileConfig::from_indices(idx.into_iter().take(k))
        })
        .collect()
}

/// The `k` regions with the largest finite values, sorted by index.
pub fn top(values: &[f64; REGION_COUNT], k: usize) -> Vec<usize> {
    let mut idx = crate::inference::rank_desc(values);
    idx.truncate(k);
    idx.sort_unstable();
    idx
}

/// How far the set `chosen` falls short of the best set of its size, in summed true effects.
pub fn shortfall(beta: &[f64; REGION_COUNT], chosen: &[usize]) -> f64 {
    let best: f64 = top(beta, chosen.len()).iter().map(|r| beta[*r]).sum();
    best - chosen.iter().map(|r| beta[*r]).sum::<f64>()
}

/// True centred effects over the regions that vary among the configurations of `obs`.
pub fn centred_truth(obs: &[Observation], beta: &[f64; REGION_COUNT]) -> [f64; REGION_COUNT] {
    let mut configs: Vec<TactileConfig> = obs.iter().map(|o| o.config).collect();
    configs.sort();
    configs.dedup();
    let varies: Vec<usize> = (0..REGION_COUNT)
        .filter(|&r| {
            let n = configs.iter().filter(|c| c.contains(r)).count();
            n > 0 && n < configs.len()
        })
        .collect();
    let mean = varies.iter().map(|r| beta[*r]).sum::<f64>() / varies.len().max(1) as f64;
    std::array::from_fn(|r| if varies.contains(&r) { beta[r] - mean } else { f64::NAN })
}

/// Intervals counted and intervals that held the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Coverage {
    /// Intervals that held the true value.
    pub covered: usize,
    /// Intervals.
    pub total: usize,
}

impl Coverage {
    /// The share covered.
    pub fn rate(&self) -> f64 {
        self.covered as f64 / self.total.max(1) as f64
    }
}

/// The coverage of the additive model's effect intervals over `sweeps` simulated sweeps of
/// `configs` (one seed per configuration), planted effects `beta`.
pub fn effect_coverage(
    configs: &[TactileConfig],
    seeds: u64,
    beta: &[f64; REGION_COUNT],
    noise: Noise,
    sweeps: usize,
    bootstrap: usize,
    seed: u64,
) -> Coverage {
    let mut rng = SplitMix64::new(seed);
    let mut out = Coverage::default();
    for s in 0..sweeps {
        let obs = sweep(configs, seeds, beta, noise, &mut rng);
        let Ok(imp) = importance(
            &obs,
            &ImportanceOptions {
                bootstrap,
                seed: seed.wrapping_mul(7919).wrapping_add(s as u64),
                ..ImportanceOptions::default()
            },
        ) else {
            continue;
        };
        let truth = centred_truth(&obs, beta);
        for (r, e) in imp.additive.regions.iter().enumerate() {
            if let (Some((lo, hi)), true) = (e.ci, truth[r].is_finite()) {
                out.total += 1;
                out.covered += usize::from(lo <= truth[r] && truth[r] <= hi);
            }
        }
    }
    out
}

/// Of `sweeps` simulated sweeps of `configs` without any region effect, how many declare some
/// pair of regions different (the family-wise error rate, counted: `covered` = sweeps that
/// declared none).
pub fn family_wise_error(
    configs: &[TactileConfig],
    seeds: u64,
    noise: Noise,
    sweeps: usize,
    bootstrap: usize,
    seed: u64,
) -> Coverage {
    let mut rng = SplitMix64::new(seed);
    let zero = [0.0; REGION_COUNT];
    let mut out = Coverage::default();
    for s in 0..sweeps {
        let obs = sweep(configs, seeds, &zero, noise, &mut rng);
        let Ok(imp) = importance(
            &obs,
            &ImportanceOptions {
                bootstrap,
                seed: seed.wrapping_mul(104_729).wrapping_add(s as u64),
                ..ImportanceOptions::default()
            },
        ) else {
            continue;
        };
        let Some(f) = imp.additive.family else { continue };
        out.total += 1;
        out.covered += usize::from(!f.any_different);
    }
    out
}
