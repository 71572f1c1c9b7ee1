//! `tactile plan check`: validate a plan and show what it expands to.

use super::load_plan;
use anyhow::Result;
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use tactile_core::design::Coverage;

pub fn check(path: &Path, as_json: bool, epochs: Option<u64>, num_envs: Option<u64>) -> Result<ExitCode> {
    let plan = load_plan(path, epochs, num_envs)?;
    let runs = plan.expand();
    let per_run = plan.budget.total_steps();
    let total = per_run * runs.len() as u64;
    let rate = plan.train_steps_per_core_s();
    let core_hours = total as f64 / rate / 3600.0;
    // Coverage of the configurations with touch (the baselines would only add zeros and fingertips).
    let touched: Vec<_> = plan.configs.iter().filter(|c| !c.config.is_empty()).map(|c| c.config).collect();
    let coverage = Coverage::of(&touched);
    if as_json {
        let out = json!({
            "plan": path,
            "sweep": plan.sweep.name,
            "store": plan.store_dir(),
            "counts": {"configs": plan.configs.len(), "objects": plan.objects.len(), "seeds": plan.seeds.len(), "runs": runs.len()},
            "tactile_slots": plan.tactile_slots,
            "budget": plan.budget,
            "env_steps_per_run": per_run,
            "env_steps_total": total,
            "steps_per_core_s": rate,
            "core_hours": core_hours,
            "coverage": {
                "configs": coverage.configs,
                "regions": tactile_core::regions::regions().iter().enumerate().map(|(i, r)| json!({
                    "region": r.name, "count": coverage.region[i], "partners": coverage.partners(i),
                })).collect::<Vec<_>>(),
                "pairs": coverage.pair,
            },
            "runs": runs.iter().map(|r| json!({
                "run_id": r.run_id, "config_id": r.config.id, "label": r.config.label,
                "regions": r.config.regions, "object": r.object.name, "seed": r.seed,
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    let b = &plan.budget;
    println!("plan {}: sweep `{}` stored in {}", path.display(), plan.sweep.name, plan.store_dir().display());
    println!(
        "  {} configuration(s) x {} object(s) x {} seed(s) = {} runs; {} tactile slots",
        plan.configs.len(),
        plan.objects.len(),
        plan.seeds.len(),
        runs.len(),
        plan.tactile_slots
    );
    if let Some(a) = &plan.adaptive {
        let most = (a.budget - a.initial.min(a.budget)) * plan.seeds.len();
        println!(
            "  adaptive design: these are its first round's {} configurations; `tactile run` adds rounds of {} chosen from the results until the best {} are found (confidence {}, tolerance {}) or {} configurations are planned: at most {most} more runs",
            a.initial, a.batch, a.top, a.confidence, a.tolerance, a.budget
        );
    }
    println!(
        "  budget per run: {} epochs x {} steps x {} envs = {} env steps; {} in all",
        b.epochs,
        b.horizon,
        b.num_envs,
        thousands(per_run),
        thousands(total)
    );
    println!(
        "  estimate: {core_hours:.2} core-hours ({:.1} per run) at {rate:.0} env steps/s per core (training with this network on a busy core; a quiet core is about twice as fast; docs/training.md)",
        core_hours / runs.len().max(1) as f64
    );
    if plan.uses_cuda() {
        println!("  {}", gpu_estimate(total, runs.len()));
    }
    if plan.uses_warp_on_cpu() {
        println!(
            "  note: physics = \"warp\" on Warp's CPU device runs MuJoCo Warp's generic kernels on one core, several times slower than the C engine this estimate is for (`tactile bench warp` measures both; docs/gpu.md): use physics = \"mujoco\" on a CPU, or device = \"cuda\""
        );
    }
    println!("  coverage of the configurations with touch:");
    for line in coverage.summary().lines() {
        println!("    {line}");
    }
    println!("  runs, in queue order:");
    for (i, r) in runs.iter().enumerate() {
        println!("  {:>4}  {:<28} {:<10} seed {:<3} {}", i + 1, r.config.label, r.object.name, r.seed, r.run_id);
    }
    Ok(ExitCode::SUCCESS)
}

/// GPU-hours of a cuda plan from the training figure `tactile bench warp` measured on a GPU of
/// this machine, or why there is none.
fn gpu_estimate(total_steps: u64, runs: usize) -> String {
    let path = super::bench::gpu_figure_path(&crate::pyenv::PyEnv::locate());
    let figure = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str::<super::bench::GpuFigure>(&t).ok());
    match figure {
        Some(f) if f.train_steps_per_s > 0.0 => {
            let hours = total_steps as f64 / f.train_steps_per_s / 3600.0;
            format!(
                "GPU estimate: {hours:.2} GPU-hours ({:.2} per run) at {:.0} env steps/s, training measured by `tactile bench warp` on {} on {} ({} worlds, dense {}, LSTM {}); runs sharing a GPU share this rate",
                hours / runs.max(1) as f64,
                f.train_steps_per_s,
                f.device_name,
                f.date,
                f.num_envs,
                f.dense_units,
                f.lstm_units
            )
        }
        _ => format!("GPU estimate: none: `tactile bench warp` has not measured training on a GPU of this machine (it keeps that figure in {})", path.display()),
    }
}

/// `1234567` → `1,234,567`.
pub fn thousands(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}
