//! Calibration benchmark: do the analysis's intervals and tests mean what they say? On simulated
//! sweeps of the study's 5-of-19 tennis design (38 pair-balanced configurations, one seed each)
//! with known effects it measures, and checks:
//!
//! - the coverage of the additive model's 95 % effect intervals in the study's real setting
//!   (one seed, configuration noise, heavy tails, a tenth of the runs missing): 0.93 to 0.97;
//! - the family-wise error of the pair comparisons without any region effect: at most 5 %
//!   (plus or minus 2 %) of sweeps declare some pair different;
//! - the permutation test of the study's range without effects: about 5 % below 0.05;
//! - what the top-k frequency means: how often a region with a frequency of 0.9 or more is truly
//!   in the top 5;
//! - the aliasing fixture: two regions that always appear together are reported not estimable.
//!
//! `cargo run --release -p tactile-analysis --example calibration [-- SWEEPS]` (default 400
//! sweeps per coverage row and 2000 for the family-wise error); exits 1 when a check fails.

use tactile_analysis::importance::{ImportanceOptions, importance};
use tactile_analysis::simulate::{self, Noise};
use tactile_core::TactileConfig;
use tactile_core::regions::REGION_COUNT;
use tactile_core::rng::SplitMix64;

const BOOTSTRAP: usize = 1000;

fn check(ok: bool, what: &str, failed: &mut Vec<String>) -> &'static str {
    if !ok {
        failed.push(what.to_string());
    }
    if ok { "ok" } else { "FAILED" }
}

fn main() {
    let sweeps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(400);
    let started = std::time::Instant::now();
    let design = simulate::subsets(5, 38, 0);
    let beta = simulate::scaled(simulate::STUDY_SHAPE, 5);
    let mut failed = Vec::new();
    println!(
        "calibration benchmark: the study's 5-of-19 design (38 pair-balanced configurations, one seed), {BOOTSTRAP} bootstrap replicates per sweep"
    );
    println!(
        "effects: the study's tennis profile, scaled so the study's estimator spans 18.4 % of its minimum around a mean score of 25"
    );
    println!();

    println!(
        "coverage of the additive model's 95 % effect intervals ({sweeps} sweeps per row, 19 intervals each; seed \
            noise 10 % of the mean score, configuration noise 5 %)"
    );
    // The intervals are studentized, so their coverage does not depend on the noise's scale
    // (10 % + 5 % and 5 % + 2.5 % give the same figure): the rows vary its shape instead.
    for (name, seeds, noise, gate) in [
        ("one seed, normal, nothing missing", 1, Noise::study(10.0), false),
        ("one seed, heavy tails (t3), nothing missing", 1, Noise { missing: 0.0, ..Noise::real(10.0, 0.0) }, false),
        ("one seed, normal, 10 % of runs missing", 1, Noise { missing: 0.1, ..Noise::study(10.0) }, false),
        (
            "one seed, heavy tails (t3), 10 % of runs missing (the study's real setting)",
            1,
            Noise::real(10.0, 0.1),
            true,
        ),
        ("three seeds, heavy tails (t3), 10 % of runs missing", 3, Noise::real(10.0, 0.1), true),
    ] {
        let c = simulate::effect_coverage(&design, seeds, &beta, noise, sweeps, BOOTSTRAP, 11);
        let verdict = if gate { check((0.93..=0.97).contains(&c.rate()), name, &mut failed) } else { "" };
        println!("  {:<82} {:.3} ({}/{}) {verdict}", name, c.rate(), c.covered, c.total);
    }
    println!();

    let null_sweeps = sweeps * 5;
    let f = simulate::family_wise_error(&design, 1, Noise::study(10.0), null_sweeps, BOOTSTRAP, 3);
    let rate = 1.0 - f.rate();
    let v = check((0.03..=0.07).contains(&rate), "family-wise error", &mut failed);
    println!(
        "no region effects, {null_sweeps} sweeps (10 % + 5 % normal noise): some pair declared different in {rate:.3} of sweeps ({} of {}) {v}",
        f.total - f.covered,
        f.total
    );
    let f = simulate::family_wise_error(&design, 1, Noise::real(10.0, 0.1), null_sweeps, BOOTSTRAP, 4);
    let rate = 1.0 - f.rate();
    let v = check(rate <= 0.07, "family-wise error, heavy tails", &mut failed);
    println!(
        "  the same with heavy tails (t3) and 10 % of runs missing: {rate:.3} ({} of {}) {v}",
        f.total - f.covered,
        f.total
    );
    println!(
        "  (the study's way, every pair with its own 95 % interval, declares one in most sweeps: see the count of unadjusted pairs below)"
    );
    let (p05, null_range, unadjusted) = null_checks(&design, sweeps);
    let v = check((0.02..=0.08).contains(&p05), "range permutation test", &mut failed);
    println!(
        "  permutation test of the study's range: p < 0.05 in {p05:.3} of sweeps {v}; the range noise alone shows: \
            median {null_range:.1} % of the minimum"
    );
    println!("  pairs whose own (unadjusted) 95 % interval excludes 0: at least one in {unadjusted:.3} of sweeps");
    println!();

    let (share, regions) = top_k_meaning(&design, &beta, sweeps);
    println!(
        "top-5 frequency >= 0.9 ({regions} region estimates over {sweeps} sweeps, 10 % + 5 % noise): truly in the top 5 in {share:.3}"
    );
    println!("  (a bootstrap frequency, not a posterior probability)");
    println!();

    let aliased = aliasing_fixture();
    let v = check(aliased, "aliasing fixture", &mut failed);
    println!(
        "aliasing fixture (FFdis and MFdis always together, true effects +3 and 0): reported not estimable, aliased with each other: {aliased} {v}"
    );
    println!();
    println!("{:.0} s", started.elapsed().as_secs_f64());
    if !failed.is_empty() {
        eprintln!("calibration: failed: {}", failed.join("; "));
        std::process::exit(1);
    }
}

/// Under no effects: the share of sweeps whose range permutation p-value is below 0.05, the
/// median range, and the share with some pair significant by its own interval.
fn null_checks(design: &[TactileConfig], sweeps: usize) -> (f64, f64, f64) {
    let mut rng = SplitMix64::new(21);
    let (mut low_p, mut ranges, mut unadjusted) = (0, Vec::new(), 0);
    for s in 0..sweeps {
        let obs = simulate::sweep(design, 1, &[0.0; REGION_COUNT], Noise::study(10.0), &mut rng);
        let Ok(imp) = importance(
            &obs,
            &ImportanceOptions { bootstrap: BOOTSTRAP, seed: s as u64, ..ImportanceOptions::default() },
        ) else {
            continue;
        };
        low_p += usize::from(imp.study.range_p_value.is_some_and(|p| p < 0.05));
        ranges.extend(imp.study.range_pct_of_min);
        // A pair's own 95 % interval: its simultaneous one shrunk back to a single t quantile.
        let any = imp.additive.pairs.iter().any(|p| {
            let half = (p.ci.1 - p.ci.0) / 2.0 / imp.additive.family.as_ref().map_or(1.0, |f| f.critical);
            p.difference.abs() > tactile_analysis::stats::t975(imp.additive.residual_df) * half
        });
        unadjusted += usize::from(any);
    }
    ranges.sort_by(f64::total_cmp);
    (
        low_p as f64 / sweeps as f64,
        ranges.get(ranges.len() / 2).copied().unwrap_or(f64::NAN),
        unadjusted as f64 / sweeps as f64,
    )
}

/// The share of region estimates with a top-5 frequency of 0.9 or more that are truly top 5.
fn top_k_meaning(design: &[TactileConfig], beta: &[f64; REGION_COUNT], sweeps: usize) -> (f64, usize) {
    let truth = simulate::top(beta, 5);
    let mut rng = SplitMix64::new(31);
    let (mut hits, mut n) = (0, 0);
    for s in 0..sweeps {
        let obs = simulate::sweep(design, 1, beta, Noise::study(10.0), &mut rng);
        let Ok(imp) = importance(
            &obs,
            &ImportanceOptions { bootstrap: BOOTSTRAP, seed: s as u64, ..ImportanceOptions::default() },
        ) else {
            continue;
        };
        for (r, e) in imp.additive.regions.iter().enumerate() {
            if e.p_top_k.is_some_and(|p| p >= 0.9) {
                n += 1;
                hits += usize::from(truth.contains(&r));
            }
        }
    }
    (hits as f64 / n.max(1) as f64, n)
}

/// Two regions that always appear together: both must come out not estimable, aliased with
/// each other, and never split.
fn aliasing_fixture() -> bool {
    let configs: Vec<TactileConfig> =
        simulate::subsets(5, 60, 2).into_iter().filter(|c| c.contains(0) == c.contains(4)).take(30).collect();
    let mut beta = [0.0; REGION_COUNT];
    beta[0] = 3.0;
    let mut rng = SplitMix64::new(5);
    let obs = simulate::sweep(&configs, 1, &beta, Noise::study(5.0), &mut rng);
    let Ok(imp) = importance(&obs, &ImportanceOptions { bootstrap: BOOTSTRAP, ..ImportanceOptions::default() }) else {
        return false;
    };
    let (ff, mf) = (&imp.additive.regions[0], &imp.additive.regions[4]);
    !ff.estimable
        && !mf.estimable
        && ff.aliased_with == ["MFdis"]
        && mf.aliased_with == ["FFdis"]
        && ff.effect.is_none()
        && ff.p_top_k.is_none()
}
