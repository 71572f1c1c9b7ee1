//! Power benchmark: how many runs does each estimator need to identify the true top-5 regions
//! with 90 % probability, on synthetic sweeps with study-like effects?
//!
//! Planted effects are scaled so that the study's estimator would show the study's spread: the
//! range of the region means is 18.4 % of the smallest one, around a mean configuration score of
//! 25 consecutive successes (Table I). Two effect profiles: `study` (the shape of Table II's
//! 5-of-19 tennis column, whose 5th and 6th regions differ by 1.7 % of the range) and `even`
//! (evenly spaced effects). Run-to-run noise: a seed-level standard deviation of 5 % or 10 % of
//! the mean score plus a configuration-level (non-additive) part of half that. Designs: the
//! balanced `subsets` design (k = 5), and uniformly random 5-subsets. Each point is 200
//! simulated sweeps; "runs" = configurations x seeds (one seed while configurations last).
//!
//! `cargo run --release -p tactile-analysis --example power [-- SIMS]`

use tactile_analysis::importance::{additive_effects, study_estimator, Observation};
use tactile_core::design::{generate, DesignConfig};
use tactile_core::rng::SplitMix64;
use tactile_core::regions::REGION_COUNT;
use tactile_core::TactileConfig;

const MEAN_SCORE: f64 = 25.0;
const SPREAD: f64 = 0.184;
const K: usize = 5;
const TARGET: f64 = 0.9;

fn scaled(shape: [f64; REGION_COUNT]) -> [f64; REGION_COUNT] {
    // Study means: m_r = M + (1 - c)(beta_r - mean beta), c = (k-1)/(n-1). Choose the scale so
    // that (max m - min m) / min m = SPREAD.
    let mean = shape.iter().sum::<f64>() / REGION_COUNT as f64;
    let min_d = shape.iter().map(|s| s - mean).fold(f64::INFINITY, f64::min);
    let range = shape.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)) - shape.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    let c = (K - 1) as f64 / (REGION_COUNT - 1) as f64;
    let u = SPREAD * MEAN_SCORE / (range - SPREAD * min_d);
    let s = u / (1.0 - c);
    std::array::from_fn(|r| (shape[r] - mean) * s)
}

fn top5(v: &[f64; REGION_COUNT]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..REGION_COUNT).filter(|r| v[*r].is_finite()).collect();
    idx.sort_by(|a, b| v[*b].total_cmp(&v[*a]));
    idx.truncate(5);
    idx.sort();
    idx
}

fn balanced(count: usize) -> Vec<TactileConfig> {
    let t: toml::Table = format!("kind = 'subsets'\nk = {K}\ncount = {count}\nseed = 0").parse().expect("toml");
    generate(&DesignConfig::from_table(t).expect("design")).expect("generate").into_iter().map(|c| c.config).collect()
}

fn random(count: usize, rng: &mut SplitMix64) -> Vec<TactileConfig> {
    (0..count)
        .map(|_| {
            let mut idx: Vec<usize> = (0..REGION_COUNT).collect();
            rng.shuffle(&mut idx);
            TactileConfig::from_indices(idx.into_iter().take(K))
        })
        .collect()
}

fn main() {
    let sims: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(200);
    let study_shape = [0.612, 0.0, 0.693, 0.484, 0.610, 0.106, 0.351, 0.833, 0.882, 0.047, 0.471, 0.568, 0.643, 0.672, 0.197, 0.676, 0.813, 0.391, 1.0];
    let even: [f64; REGION_COUNT] = std::array::from_fn(|r| ((r * 7) % REGION_COUNT) as f64 / (REGION_COUNT - 1) as f64);
    let grid: Vec<usize> = [38, 57, 76, 114, 152, 228, 304, 456, 608, 912, 1216, 1824, 2432, 3648, 4864, 7296, 9728].to_vec();
    println!("power benchmark: {sims} simulated sweeps per point; P = probability that the estimated top 5 is exactly the true top 5");
    println!("effects scaled so the study's estimator spans {:.1} % of its minimum around a mean score of {MEAN_SCORE}", SPREAD * 100.0);
    println!();
    println!("{:<7} {:<9} {:>7} {:>14} {:>14}   P(study) / P(additive) along the grid", "effects", "design", "noise", "study: runs", "additive: runs");
    for (pname, shape) in [("study", study_shape), ("even", even)] {
        let beta = scaled(shape);
        let truth = top5(&beta);
        for design in ["balanced", "random"] {
            for noise_pct in [5.0, 10.0] {
                let sigma = MEAN_SCORE * noise_pct / 100.0;
                let tau = sigma / 2.0;
                let mut need = [None, None];
                let mut trace = Vec::new();
                for &runs in &grid {
                    let configs_n = runs.min(1216);
                    let seeds = runs.div_ceil(configs_n) as u64;
                    let mut rng = SplitMix64::new(runs as u64 * 31 + noise_pct as u64);
                    let fixed_design = if design == "balanced" { Some(balanced(configs_n)) } else { None };
                    let mut hits = [0usize; 2];
                    for _ in 0..sims {
                        let configs = match &fixed_design {
                            Some(d) => d.clone(),
                            None => random(configs_n, &mut rng),
                        };
                        let mut obs = Vec::with_capacity(runs);
                        for c in &configs {
                            let base = MEAN_SCORE + c.indices().iter().map(|r| beta[*r]).sum::<f64>() + tau * rng.normal();
                            for seed in 0..seeds {
                                obs.push(Observation { config: *c, seed, score: base + sigma * rng.normal() });
                            }
                        }
                        let st = study_estimator(&obs);
                        let sv: [f64; REGION_COUNT] = std::array::from_fn(|r| st.mean_score[r].unwrap_or(f64::NAN));
                        if top5(&sv) == truth {
                            hits[0] += 1;
                        }
                        if let Some(a) = additive_effects(&obs)
                            && top5(&a) == truth
                        {
                            hits[1] += 1;
                        }
                    }
                    let p = [hits[0] as f64 / sims as f64, hits[1] as f64 / sims as f64];
                    trace.push(format!("{runs}:{:.2}/{:.2}", p[0], p[1]));
                    for i in 0..2 {
                        if need[i].is_none() && p[i] >= TARGET {
                            need[i] = Some(runs);
                        }
                    }
                    if need.iter().all(Option::is_some) {
                        break;
                    }
                }
                let show = |n: Option<usize>| n.map_or_else(|| format!("> {}", grid[grid.len() - 1]), |v| v.to_string());
                println!("{:<7} {:<9} {:>6}% {:>14} {:>14}   {}", pname, design, noise_pct, show(need[0]), show(need[1]), trace.join(" "));
            }
        }
    }
}
