//! `tactile importance`: region importance from a CSV of scores that come from elsewhere (one row
//! per run: configuration as region names, object, seed, score), one analysis per object.

use crate::failure::bad_input;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;
use tactile_analysis::importance::{config_scores, importance as estimate, ImportanceOptions, Observation};
use tactile_analysis::scores_csv;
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
    let mut objects: Vec<String> = rows.iter().map(|r| r.object.clone()).collect();
    objects.sort();
    objects.dedup();
    let mut all = Vec::new();
    for object in &objects {
        let obs: Vec<Observation> = rows.iter().filter(|r| &r.object == object && !r.obs.config.is_empty()).map(|r| r.obs.clone()).collect();
        let imp = estimate(&obs, &opts).map_err(|e| bad_input(format!("{} ({object}): {e}", args.path.display())))?;
        let best = config_scores(&obs);
        if !args.json {
            println!("object {object}: {} runs, {} configurations", imp.additive.runs_used, imp.additive.configs_used);
            println!("{:<8} {:>9} {:>6} {:>13}  {:>8} {:>19} {:>7} {:>4}", "region", "mean", "study", "study 95 %", "effect", "95 % interval", "P(top)", "rank");
            for (i, name) in regions::names().enumerate() {
                let e = &imp.additive.regions[i];
                let sci = imp.study.normalised_ci[i].map_or("-".into(), |(a, b)| format!("[{a:.2}, {b:.2}]"));
                let ci = e.ci.map_or("-".into(), |(a, b)| format!("[{a:.3}, {b:.3}]"));
                println!(
                    "{:<8} {:>9} {:>6} {:>13}  {:>8} {:>19} {:>7} {:>4}",
                    name,
                    fmt(imp.study.mean_score[i], 3),
                    fmt(imp.study.normalised[i], 3),
                    sci,
                    fmt(e.effect, 3),
                    ci,
                    fmt(e.p_top_k, 2),
                    e.rank.map_or("-".into(), |r| r.to_string())
                );
            }
            println!("study's range: {} % of the minimum", fmt(imp.study.range_pct_of_min, 1));
            println!(
                "additive model: R² {:.3}, residual sd {:.3}, {} parameters{}",
                imp.additive.r_squared,
                imp.additive.residual_sd,
                imp.additive.parameters,
                if imp.additive.identified { "" } else { " (NOT identified: too few distinct configurations)" }
            );
            let ns: Vec<String> = imp.additive.not_significant_adjacent.iter().map(|(a, b)| format!("{a}~{b}")).collect();
            println!("neighbours in the ranking not significantly different: {}", if ns.is_empty() { "none".into() } else { ns.join(", ") });
            println!("best configurations:");
            for b in best.iter().take(5) {
                println!("  {:<40} {:>3} runs  {:>8.3}  {}", b.regions.join("+"), b.runs, b.mean, b.ci.map_or("-".into(), |(a, c)| format!("[{a:.3}, {c:.3}]")));
            }
            println!();
        }
        all.push(serde_json::json!({"object": object, "importance": imp, "best": best}));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({"file": args.path, "options": opts, "objects": all}))?);
    }
    Ok(ExitCode::SUCCESS)
}
