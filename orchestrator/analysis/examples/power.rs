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
//! Then the adaptive design against the uniform one, on the study profile: the runs each needs
//! for its estimated top 5 to fall short of the true best five by at most 0.5 successes of
//! summed effect (`simulate::shortfall`) with 90 % probability. Uniform: the balanced design of
//! that many configurations, one seed each, the additive model's top 5. Adaptive: the
//! `adaptive` design (k = 5, top = 5, its default first round of 24 configurations and batches
//! of 8, tolerance 0.5, confidence 0.9) carried round after round on the same simulated truth
//! and noise, its model's top 5 read at each point of the grid (a round is cut short where it
//! would pass one); "at stop" is where its own stop rule would have ended it, with the share of
//! those stops whose set was within 0.5. The ratio is adaptive runs over uniform runs.
//!
//! `cargo run --release -p tactile-analysis --example power [-- SIMS [ADAPTIVE_SIMS]]`
//! (200 and 200 by default; `-- 0 40`: the adaptive comparison alone, 40 simulations per point.)

use tactile_analysis::adaptive::{SearchOptions, Stop, decide_with};
use tactile_analysis::importance::{Observation, additive_effects, study_estimator};
use tactile_analysis::simulate::{self, Noise};
use tactile_core::TactileConfig;
use tactile_core::design::AdaptiveParams;
use tactile_core::design::{DesignConfig, generate};
use tactile_core::regions::REGION_COUNT;
use tactile_core::rng::SplitMix64;

const K: usize = 5;
const TARGET: f64 = 0.9;

fn main() {
    let sims: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(200);
    let adaptive_sims: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    if sims > 0 {
        uniform_table(sims);
        println!();
    }
    if adaptive_sims > 0 {
        adaptive_table(adaptive_sims);
    }
}

fn uniform_table(sims: usize) {
    let grid: Vec<usize> =
        [38, 57, 76, 114, 152, 228, 304, 456, 608, 912, 1216, 1824, 2432, 3648, 4864, 7296, 9728].to_vec();
    println!(
        "power benchmark: {sims} simulated sweeps per point; P = probability that the estimated top 5 is exactly the true top 5"
    );
    println!(
        "effects scaled so the study's estimator spans {:.1} % of its minimum around a mean score of {}",
        simulate::STUDY_SPREAD * 100.0,
        simulate::MEAN_SCORE
    );
    println!();
    println!(
        "{:<7} {:<9} {:>7} {:>14} {:>14}   P(study) / P(additive) along the grid",
        "effects", "design", "noise", "study: runs", "additive: runs"
    );
    for (pname, shape) in [("study", simulate::STUDY_SHAPE), ("even", simulate::even_shape())] {
        let beta = simulate::scaled(shape, K);
        let truth = simulate::top(&beta, K);
        for design in ["balanced", "random"] {
            for noise_pct in [5.0, 10.0] {
                let mut need = [None, None];
                let mut trace = Vec::new();
                for &runs in &grid {
                    let configs_n = runs.min(1216);
                    let seeds = runs.div_ceil(configs_n) as u64;
                    let mut rng = SplitMix64::new(runs as u64 * 31 + noise_pct as u64);
                    let fixed_design =
                        if design == "balanced" { Some(simulate::subsets(K, configs_n, 0)) } else { None };
                    let mut hits = [0usize; 2];
                    for _ in 0..sims {
                        let configs = match &fixed_design {
                            Some(d) => d.clone(),
                            None => simulate::random_subsets(K, configs_n, &mut rng),
                        };
                        let obs = simulate::sweep(&configs, seeds, &beta, Noise::study(noise_pct), &mut rng);
                        let st = study_estimator(&obs);
                        let sv: [f64; REGION_COUNT] = std::array::from_fn(|r| st.mean_score[r].unwrap_or(f64::NAN));
                        if simulate::top(&sv, K) == truth {
                            hits[0] += 1;
                        }
                        if let Some(a) = additive_effects(&obs)
                            && simulate::top(&a, K) == truth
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
                let show =
                    |n: Option<usize>| n.map_or_else(|| format!("> {}", grid[grid.len() - 1]), |v| v.to_string());
                println!(
                    "{:<7} {:<9} {:>6}% {:>14} {:>14}   {}",
                    pname,
                    design,
                    noise_pct,
                    show(need[0]),
                    show(need[1]),
                    trace.join(" ")
                );
            }
        }
    }
}

/// Shortfall within which a top 5 counts as found, in successes of summed effect.
const TOLERANCE: f64 = 0.5;
/// The grid of runs of the adaptive comparison, the same for both designs: every batch of 8 up
/// to 128 runs, every 16 up to 512.
const ADAPTIVE_GRID: [usize; 44] = [
    24, 32, 40, 48, 56, 64, 72, 80, 88, 96, 104, 112, 120, 128, 144, 160, 176, 192, 208, 224, 240, 256, 272, 288, 304,
    320, 336, 352, 368, 384, 400, 416, 432, 448, 464, 480, 496, 512, 576, 640, 768, 896, 1024, 1216,
];

/// The adaptive design's parameters in the comparison (a plan's `kind = "adaptive"`, `k = 5`,
/// `tolerance = 0.5`, defaults otherwise).
fn adaptive_params(budget: usize) -> AdaptiveParams {
    let t: toml::Table =
        format!("kind = 'adaptive'\nk = {K}\ntolerance = {TOLERANCE}\nbudget = {budget}").parse().expect("toml");
    match DesignConfig::from_table(t).expect("design") {
        DesignConfig::Adaptive(p) => p,
        _ => unreachable!("an adaptive design"),
    }
}

/// The share of `sims` uniform (balanced, one seed per configuration) sweeps of `runs`
/// configurations whose additive top 5 is within the tolerance.
fn uniform_hits(beta: &[f64; REGION_COUNT], noise: Noise, runs: usize, sims: usize) -> f64 {
    let design = simulate::subsets(K, runs, 0);
    let mut rng = SplitMix64::new(runs as u64 * 7919 + (noise.seed_sd * 100.0) as u64);
    let mut hits = 0;
    for _ in 0..sims {
        let obs = simulate::sweep(&design, 1, beta, noise, &mut rng);
        if let Some(e) = additive_effects(&obs)
            && simulate::shortfall(beta, &simulate::top(&e, K)) <= TOLERANCE + 1e-12
        {
            hits += 1;
        }
    }
    hits as f64 / sims as f64
}

/// One simulated adaptive search up to `limit` configurations: whether its top 5 was within the
/// tolerance at each grid point up to `limit`, and (configurations, within) where its stop rule
/// fired, if it did.
fn adaptive_search(
    beta: &[f64; REGION_COUNT],
    noise: Noise,
    limit: usize,
    sim: u64,
    opts: SearchOptions,
) -> (Vec<bool>, Option<(usize, bool)>) {
    let mut p = adaptive_params(limit);
    p.seed = sim;
    let mut rng = SplitMix64::new(sim.wrapping_mul(104_729) + (noise.seed_sd * 100.0) as u64);
    let mut planned: Vec<TactileConfig> =
        generate(&DesignConfig::Adaptive(p.clone())).expect("first round").into_iter().map(|c| c.config).collect();
    let mut obs: Vec<Observation> = simulate::sweep(&planned, 1, beta, noise, &mut rng);
    let mut at_grid = Vec::new();
    let mut stopped = None;
    let grid: Vec<usize> = ADAPTIVE_GRID.iter().copied().filter(|g| *g <= limit).collect();
    loop {
        let d = decide_with(&obs, &planned, &p, opts);
        let within = !d.top.is_empty() && simulate::shortfall(beta, &d.top) <= TOLERANCE + 1e-12;
        if stopped.is_none()
            && let Some(Stop::Separated { .. }) = d.stop
        {
            stopped = Some((planned.len(), within));
        }
        while at_grid.len() < grid.len() && grid[at_grid.len()] == planned.len() {
            at_grid.push(within);
        }
        let Some(&next_point) = grid.get(at_grid.len()) else { break };
        // Go on past the stop rule, the round cut at the next grid point.
        let go_on =
            AdaptiveParams { confidence: f64::INFINITY, batch: p.batch.min(next_point - planned.len()), ..p.clone() };
        let d = if d.stop.is_some() || go_on.batch != p.batch { decide_with(&obs, &planned, &go_on, opts) } else { d };
        if d.next.is_empty() {
            break;
        }
        obs.extend(simulate::sweep(&d.next, 1, beta, noise, &mut rng));
        planned.extend(d.next);
    }
    (at_grid, stopped)
}

fn adaptive_table(sims: usize) {
    let beta = simulate::scaled(simulate::STUDY_SHAPE, K);
    let opts = SearchOptions::default();
    println!(
        "adaptive against uniform: runs for the estimated top 5 to be within {TOLERANCE} successes (summed true \
            effect) of the best five with {:.0} % probability",
        TARGET * 100.0
    );
    println!(
        "study effects, {sims} simulated searches per adaptive point; uniform: balanced design, additive model, \
            {sims} sweeps per point, one seed per configuration"
    );
    println!(
        "adaptive: {} posterior draws and at most {} candidates per pick (what `tactile run` uses)",
        opts.draws, opts.candidates
    );
    println!();
    println!(
        "{:>7} {:>14} {:>15} {:>7} {:>22}   P(uniform) / P(adaptive) along the grid",
        "noise", "uniform: runs", "adaptive: runs", "ratio", "at stop: runs, within"
    );
    for pct in [5.0, 10.0] {
        let noise = Noise::study(pct);
        let mut need_uniform = None;
        let mut p_uniform = Vec::new();
        for &g in &ADAPTIVE_GRID {
            let pu = uniform_hits(&beta, noise, g, sims);
            p_uniform.push(pu);
            if pu >= TARGET {
                need_uniform = Some(g);
                break;
            }
        }
        let limit = need_uniform.unwrap_or(ADAPTIVE_GRID[ADAPTIVE_GRID.len() - 1]);
        let grid: Vec<usize> = ADAPTIVE_GRID.iter().copied().filter(|g| *g <= limit).collect();
        let mut hits = vec![0usize; grid.len()];
        let mut stops: Vec<(usize, bool)> = Vec::new();
        for sim in 0..sims {
            let (at, stop) = adaptive_search(&beta, noise, limit, sim as u64, opts);
            for (h, w) in hits.iter_mut().zip(at) {
                *h += usize::from(w);
            }
            stops.extend(stop);
        }
        let p_adaptive: Vec<f64> = hits.iter().map(|h| *h as f64 / sims as f64).collect();
        let need_adaptive = grid.iter().zip(&p_adaptive).find(|(_, p)| **p >= TARGET).map(|(g, _)| *g);
        let ratio = match (need_adaptive, need_uniform) {
            (Some(a), Some(u)) => format!("{:.2}", a as f64 / u as f64),
            (None, Some(_)) => "> 1".to_string(),
            _ => "-".to_string(),
        };
        let show = |n: Option<usize>, max: usize| n.map_or_else(|| format!("> {max}"), |v| v.to_string());
        let at_stop = if stops.is_empty() {
            format!("none by {limit}")
        } else {
            let mean = stops.iter().map(|s| s.0 as f64).sum::<f64>() / stops.len() as f64;
            let within = stops.iter().filter(|s| s.1).count() as f64 / stops.len() as f64;
            format!("{mean:.0} ({}/{sims}), {within:.2}", stops.len())
        };
        let trace: Vec<String> = grid
            .iter()
            .enumerate()
            .map(|(i, g)| {
                format!("{g}:{}/{:.2}", p_uniform.get(i).map_or("-".to_string(), |v| format!("{v:.2}")), p_adaptive[i])
            })
            .collect();
        println!(
            "{:>6}% {:>14} {:>15} {:>7} {:>22}   {}",
            pct,
            show(need_uniform, ADAPTIVE_GRID[ADAPTIVE_GRID.len() - 1]),
            show(need_adaptive, limit),
            ratio,
            at_stop,
            trace.join(" ")
        );
    }
}
