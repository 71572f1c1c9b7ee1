//! `tactile importance`: region importance from a CSV of scores that come from elsewhere (one row
//! per run: configuration as region names, object, seed, score), one analysis per object.

use crate::failure::{EXIT_FAILED, bad_input};
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;
use tactile_analysis::importance::{
    ConfigScore, Importance, ImportanceOptions, Observation, config_scores, importance as estimate,
};
use tactile_analysis::{claims, scores_csv};
use tactile_core::regions;

/// `tactile importance` arguments.
#[derive(Debug, clap::Args)]
pub struct ImportanceArgs {
    /// The scores CSV (header `config,object,seed,score`; see docs/analysis.md).
    pub path: PathBuf,
    #[command(flatten)]
    pub estimate: EstimateArgs,
    /// Machine-readable output (every number).
    #[arg(long)]
    pub json: bool,
}

/// How region importance is estimated (`tactile importance` and `tactile report`).
#[derive(Debug, clap::Args)]
pub struct EstimateArgs {
    /// Bootstrap replicates of the intervals.
    #[arg(long, default_value_t = 1000)]
    pub bootstrap: usize,
    /// The k of "probability of being in the top k".
    #[arg(long, default_value_t = 5)]
    pub top_k: usize,
    /// Seed of the bootstrap and the permutations.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Confidence level of the intervals, the family-wise pair comparisons and the rank sets.
    #[arg(long, default_value_t = 0.95)]
    pub level: f64,
}

impl EstimateArgs {
    /// The analysis options these stand for.
    pub fn options(&self) -> Result<ImportanceOptions> {
        if self.top_k == 0 || self.top_k > regions::REGION_COUNT {
            return Err(bad_input(format!("--top-k must be between 1 and {}", regions::REGION_COUNT)));
        }
        if !(0.5..1.0).contains(&self.level) {
            return Err(bad_input(format!("--level must be at least 0.5 and below 1, found {}", self.level)));
        }
        Ok(ImportanceOptions { bootstrap: self.bootstrap, top_k: self.top_k, seed: self.seed, level: self.level })
    }
}

fn fmt(v: Option<f64>, d: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.d$}"))
}

pub fn importance(args: &ImportanceArgs) -> Result<ExitCode> {
    let text = std::fs::read_to_string(&args.path).map_err(|e| bad_input(format!("{}: {e}", args.path.display())))?;
    let rows = scores_csv::parse(&args.path.display().to_string(), &text).map_err(bad_input)?;
    let opts = args.estimate.options()?;
    for w in scores_csv::duplicates(&args.path.display().to_string(), &rows) {
        eprintln!("tactile: warning: {w}");
    }
    for w in scores_csv::short_runs(&args.path.display().to_string(), &rows, tactile_analysis::curve::DEFAULT_WINDOW) {
        eprintln!("tactile importance: warning: short curve: {w}");
    }
    let mut objects: Vec<String> = rows.iter().map(|r| r.object.clone()).collect();
    objects.sort();
    objects.dedup();
    let mut all = Vec::new();
    let mut nothing = Vec::new();
    let mut per_object = Vec::new();
    for object in &objects {
        let obs: Vec<Observation> =
            rows.iter().filter(|r| &r.object == object && !r.obs.config.is_empty()).map(|r| r.obs.clone()).collect();
        per_object.push((object.clone(), obs.clone()));
        let imp = estimate(&obs, &opts).map_err(|e| bad_input(format!("{} ({object}): {e}", args.path.display())))?;
        let best = config_scores(&obs);
        if imp.additive.estimable == 0 {
            nothing.push(object.clone());
        }
        if !args.json {
            print_object(object, &imp, &best);
        }
        for w in &imp.additive.warnings {
            eprintln!("tactile importance: warning: {object}: {w}");
        }
        all.push(serde_json::json!({"object": object, "importance": imp, "best": best}));
    }
    // With several objects: does region importance depend on the object?
    let interaction = (objects.len() > 1).then(|| claims::interaction(&per_object, opts.bootstrap, opts.seed));
    match &interaction {
        Some(Ok(t)) if !args.json => println!(
            "does importance depend on the object? {} objects, {} shared configurations: permutation p = {} ({} \
                permutations of the object labels within each configuration); {:.0} % of the region-explained variation is object-specific\n(the test: {})",
            t.objects.len(),
            t.configs_used,
            fmt(t.p_value, 3),
            t.permutations,
            t.object_specific_share * 100.0,
            t.tests
        ),
        Some(Err(e)) => eprintln!("tactile importance: warning: {}: {e}", args.path.display()),
        _ => {}
    }
    if args.json {
        let interaction = match &interaction {
            Some(Ok(t)) => serde_json::json!(t),
            Some(Err(e)) => serde_json::json!({"problem": e}),
            None => serde_json::Value::Null,
        };
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"file": args.path, "options": opts, "objects": all, "interaction": interaction})
            )?
        );
    }
    if !nothing.is_empty() {
        eprintln!(
            "tactile importance: {}: no region effect is estimable for {}: add configurations in which the regions \
                vary independently (a `subsets` design), see docs/analysis.md",
            args.path.display(),
            nothing.join(", ")
        );
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    Ok(ExitCode::SUCCESS)
}

/// One object's estimates as text: the regions, the study's range with its test, the model's
/// fit and the family-wise comparisons, the best configurations.
fn print_object(object: &str, imp: &Importance, best: &[ConfigScore]) {
    let a = &imp.additive;
    println!("object {object}: {} runs, {} configurations", a.runs_used, a.configs_used);
    println!(
        "{:<8} {:>9} {:>6} {:>13}  {:>8} {:>19} {:>6} {:>4} {:>7}",
        "region", "mean", "study", "study 95 %", "effect", "95 % interval", "top-k", "rank", "ranks"
    );
    for (i, name) in regions::names().enumerate() {
        let e = &a.regions[i];
        let sci = imp.study.normalised_ci[i].map_or("-".into(), |(a, b)| format!("[{a:.2}, {b:.2}]"));
        let ci = e.ci.map_or("-".into(), |(a, b)| format!("[{a:.3}, {b:.3}]"));
        let ranks =
            e.rank_set.map_or("-".into(), |(lo, hi)| if lo == hi { lo.to_string() } else { format!("{lo}-{hi}") });
        let effect = if e.estimable { fmt(e.effect, 3) } else { "n/e".into() };
        println!(
            "{:<8} {:>9} {:>6} {:>13}  {:>8} {:>19} {:>6} {:>4} {:>7}",
            name,
            fmt(imp.study.mean_score[i], 3),
            fmt(imp.study.normalised[i], 3),
            sci,
            effect,
            ci,
            fmt(e.p_top_k, 2),
            e.rank.map_or("-".into(), |r| r.to_string()),
            ranks
        );
    }
    println!(
        "(study: the study's estimator, normalised; effect: the additive model's centred effect, n/e = not estimable; \
            top-k: share of bootstrap replicates with the region among the top {}; ranks: the 95 % set of plausible ranks)",
        a.top_k
    );
    let p = imp.study.range_p_value.map_or(String::new(), |p| {
        format!(", permutation p = {p:.3} (noise alone: median {} %)", fmt(imp.study.range_null_median, 1))
    });
    let ci = imp.study.range_ci.map_or(String::new(), |(lo, hi)| format!(" [{lo:.1}, {hi:.1}]"));
    println!("study's range: {} %{ci} of the minimum{p}", fmt(imp.study.range_pct_of_min, 1));
    println!(
        "additive model: R² {:.3}, residual sd {:.3}, design rank {} ({} residual degrees of freedom), {} of 19 regions estimable",
        a.r_squared, a.residual_sd, a.parameters, a.residual_df, a.estimable
    );
    match &a.family {
        Some(f) => {
            let different = a.pairs.iter().filter(|p| p.different).count();
            println!(
                "pairs of regions: {different} of {} different at family-wise {:.0} % ({})",
                f.pairs,
                f.level * 100.0,
                f.method
            );
        }
        None => println!("pairs of regions: not compared ({})", a.intervals),
    }
    println!("best configurations:");
    for b in best.iter().take(5) {
        println!(
            "  {:<40} {:>3} runs  {:>8.3}  {}",
            b.regions.join("+"),
            b.runs,
            b.mean,
            b.ci.map_or("-".into(), |(a, c)| format!("[{a:.3}, {c:.3}]"))
        );
    }
    println!();
}
