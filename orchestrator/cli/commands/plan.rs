//! `tactile plan check`: validate a plan and show what it expands to.

use super::load_plan;
use anyhow::Result;
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use tactile_core::design::Coverage;

pub fn check(
    path: &Path,
    as_json: bool,
    epochs: Option<u64>,
    num_envs: Option<u64>,
    pilot: Option<&Path>,
    effect: Option<f64>,
) -> Result<ExitCode> {
    let plan = load_plan(path, epochs, num_envs)?;
    let power = match pilot {
        Some(store) => Some(power_of(&plan, store, effect)?),
        None => None,
    };
    let summary = Summary::of(path, &plan, power);
    if as_json {
        println!("{}", serde_json::to_string_pretty(&summary.to_json())?);
    } else {
        summary.print();
    }
    Ok(ExitCode::SUCCESS)
}

/// Everything `plan check` says about a plan, computed once and then printed as text or JSON.
struct Summary<'a> {
    path: &'a Path,
    plan: &'a tactile_core::Plan,
    runs: Vec<tactile_core::RunSpec>,
    /// Env steps of one run and of all.
    per_run: u64,
    total: u64,
    /// The estimated training rate (env steps/s per core) and the core-hours it gives.
    rate: f64,
    core_hours: f64,
    /// Cores of this machine, for the wall-clock estimate.
    cores: usize,
    /// Coverage of the configurations with touch (the baselines would only add zeros and fingertips).
    coverage: Coverage,
    power: Option<PowerOut>,
    /// Notes on the estimate: the GPU-hours of a cuda plan, Warp on a CPU.
    notes: Vec<String>,
}

impl<'a> Summary<'a> {
    fn of(path: &'a Path, plan: &'a tactile_core::Plan, power: Option<PowerOut>) -> Summary<'a> {
        let runs = plan.expand();
        let per_run = plan.budget.total_steps();
        let total = per_run * runs.len() as u64;
        let rate = plan.train_steps_per_core_s();
        let touched: Vec<_> = plan.configs.iter().filter(|c| !c.config.is_empty()).map(|c| c.config).collect();
        let mut notes = Vec::new();
        if plan.uses_cuda() {
            notes.push(gpu_estimate(total, runs.len()));
        }
        if plan.uses_warp_on_cpu() {
            notes.push(
                "note: physics = \"warp\" on Warp's CPU device runs MuJoCo Warp's generic kernels on one core, \
                    several times slower than the C engine this estimate is for (`tactile bench warp` measures both; docs/gpu.md): use physics = \"mujoco\" on a CPU, or device = \"cuda\"".into(),
            );
        }
        Summary {
            path,
            plan,
            per_run,
            total,
            rate,
            core_hours: total as f64 / rate / 3600.0,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            coverage: Coverage::of(&touched),
            runs,
            power,
            notes,
        }
    }

    /// Rounds of one run per core, and the wall-clock hours of one round.
    fn rounds(&self) -> (usize, f64) {
        (self.runs.len().div_ceil(self.cores), self.per_run as f64 / self.rate / 3600.0)
    }

    fn to_json(&self) -> serde_json::Value {
        let (plan, coverage) = (self.plan, &self.coverage);
        let (rounds, round_h) = self.rounds();
        json!({
            "plan": self.path,
            "sweep": plan.sweep.name,
            "store": plan.store_dir(),
            "counts": {"configs": plan.configs.len(), "objects": plan.objects.len(), "regimes": plan.regimes.len().max(1), "seeds": plan.seeds.len(), "runs": self.runs.len()},
            "regimes": plan.regimes.iter().map(|r| json!({"label": r.label, "task": r.task})).collect::<Vec<_>>(),
            "sensing": plan.sensing.iter().map(|s| json!({
                "label": s.label, "task": s.task, "cost": s.cost,
                "region_cost": s.region_cost.iter().map(|(i, c)| (tactile_core::regions::regions()[*i].name.to_string(), json!(c))).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
            "tactile_slots": plan.tactile_slots,
            "budget": plan.budget,
            "env_steps_per_run": self.per_run,
            "env_steps_total": self.total,
            "steps_per_core_s": self.rate,
            "core_hours": self.core_hours,
            "wall": {"cores": self.cores, "rounds": rounds, "hours": rounds as f64 * round_h},
            "notes": self.notes,
            "coverage": {
                "configs": coverage.configs,
                "regions": tactile_core::regions::regions().iter().enumerate().map(|(i, r)| json!({
                    "region": r.name, "count": coverage.region[i], "partners": coverage.partners(i),
                })).collect::<Vec<_>>(),
                "pairs": coverage.pair,
            },
            "power": self.power.as_ref().map(|p| &p.json),
            "runs": self.runs.iter().map(|r| json!({
                "run_id": r.run_id, "config_id": r.config.id, "label": r.config.label,
                "regions": r.config.regions, "object": r.object.name, "seed": r.seed, "regime": r.regime, "sensing": r.sensing,
            })).collect::<Vec<_>>(),
        })
    }

    fn print(&self) {
        let (plan, path) = (self.plan, self.path);
        let b = &plan.budget;
        println!("plan {}: sweep `{}` stored in {}", path.display(), plan.sweep.name, plan.store_dir().display());
        let regimes = if !plan.regimes.is_empty() {
            format!(" x {} regime(s)", plan.regimes.len())
        } else if !plan.sensing.is_empty() {
            format!(" x {} sensing model(s) (no touch once)", plan.sensing.len())
        } else {
            String::new()
        };
        println!(
            "  {} configuration(s) x {} object(s){regimes} x {} seed(s) = {} runs; {} tactile slots",
            plan.configs.len(),
            plan.objects.len(),
            plan.seeds.len(),
            self.runs.len(),
            plan.tactile_slots
        );
        for r in &plan.regimes {
            let set: Vec<String> = r.task.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            println!(
                "    regime {:<12} {}",
                r.label,
                if set.is_empty() { "the plan's [task] as it is".to_string() } else { set.join(", ") }
            );
        }
        for m in &plan.sensing {
            let set: Vec<String> = m.task.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            let cost = match m.cost {
                Some(c) if m.region_cost.is_empty() => format!("; cost {c} per region"),
                Some(c) => format!("; cost {c} per region, {} region(s) priced apart", m.region_cost.len()),
                None => String::new(),
            };
            println!("    sensing {:<12} {}{cost}", m.label, set.join(", "));
        }
        if let Some(a) = &plan.adaptive {
            let most = (a.budget - a.initial.min(a.budget)) * plan.seeds.len();
            println!(
                "  adaptive design: these are its first round's {} configurations; `tactile run` adds rounds of {} \
                    chosen from the results until the best {} are found (confidence {}, tolerance {}) or {} configurations are planned: at most {most} more runs",
                a.initial, a.batch, a.top, a.confidence, a.tolerance, a.budget
            );
        }
        println!(
            "  budget per run: {} epochs x {} steps x {} envs = {} env steps; {} in all",
            b.epochs,
            b.horizon,
            b.num_envs,
            thousands(self.per_run),
            thousands(self.total)
        );
        println!(
            "  estimate: {:.2} core-hours ({:.1} per run) at {:.0} env steps/s per core (training with this network \
                on a busy core; a quiet core is about twice as fast; docs/training.md)",
            self.core_hours,
            self.core_hours / self.runs.len().max(1) as f64,
            self.rate
        );
        let (rounds, round_h) = self.rounds();
        println!(
            "  on this machine's {} core(s), one run per core: {rounds} round(s) of {round_h:.1} h, about {:.1} h wall at that rate",
            self.cores,
            rounds as f64 * round_h
        );
        for n in &self.notes {
            println!("  {n}");
        }
        println!("  coverage of the configurations with touch:");
        for line in self.coverage.summary().lines() {
            println!("    {line}");
        }
        if let Some(p) = &self.power {
            for line in &p.lines {
                println!("  {line}");
            }
        }
        println!("  runs, in queue order:");
        let with_axis = self.runs.iter().any(|r| r.regime.is_some() || r.sensing.is_some());
        for (i, r) in self.runs.iter().enumerate() {
            let cell = r.regime.as_deref().or(r.sensing.as_deref());
            let regime = match cell {
                Some(g) => format!("{g:<10} "),
                None if with_axis => format!("{:<10} ", "-"),
                None => String::new(),
            };
            println!(
                "  {:>4}  {:<28} {:<10} {regime}seed {:<3} {}",
                i + 1,
                r.config.label,
                r.object.name,
                r.seed,
                r.run_id
            );
        }
    }
}

/// GPU-hours of a cuda plan from the training figure `tactile bench warp` measured on a GPU of
/// this machine, or why there is none.
fn gpu_estimate(total_steps: u64, runs: usize) -> String {
    let path = super::bench::gpu_figure_path(&crate::pyenv::PyEnv::locate());
    let figure =
        std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str::<super::bench::GpuFigure>(&t).ok());
    match figure {
        Some(f) if f.train_steps_per_s > 0.0 => {
            let hours = total_steps as f64 / f.train_steps_per_s / 3600.0;
            format!(
                "GPU estimate: {hours:.2} GPU-hours ({:.2} per run) at {:.0} env steps/s, training measured by \
                    `tactile bench warp` on {} on {} ({} worlds, dense {}, LSTM {}); runs sharing a GPU share this rate",
                hours / runs.max(1) as f64,
                f.train_steps_per_s,
                f.device_name,
                f.date,
                f.num_envs,
                f.dense_units,
                f.lstm_units
            )
        }
        _ => format!(
            "GPU estimate: none: `tactile bench warp` has not measured training on a GPU of this machine (it keeps that figure in {})",
            path.display()
        ),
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

/// What `--pilot` adds: lines for the console and the JSON.
struct PowerOut {
    lines: Vec<String>,
    json: serde_json::Value,
}

/// The detectable effects of `plan` at the noise of the pilot store `store`.
fn power_of(plan: &tactile_core::Plan, store: &Path, effect: Option<f64>) -> Result<PowerOut> {
    use tactile_analysis::power;
    let bad = crate::failure::bad_input;
    super::rebuild_missing_index(store)?;
    let experiments = tactile_analysis::sweep::load(store).map_err(bad)?;
    let opts = tactile_analysis::ReportOptions {
        importance: tactile_analysis::ImportanceOptions { bootstrap: 0, ..Default::default() },
        ..Default::default()
    };
    let p = power::pilot(&experiments, &store.display().to_string(), &opts).map_err(bad)?;
    let n = plan.seeds.len();
    let (unpaired, paired) = power::two_configs(&p, n);
    let configs: Vec<tactile_core::TactileConfig> = plan.configs.iter().map(|c| c.config).collect();
    let regions = power::regions(&p, &configs, n);
    let share = |v: f64| {
        if p.mean_score > 0.0 {
            format!(" ({:.0} % of the pilot's mean score {:.2})", 100.0 * v / p.mean_score, p.mean_score)
        } else {
            String::new()
        }
    };
    let mut lines = vec![
        format!(
            "power, from the pilot {} ({} runs): seed-to-seed sd of the score {:.3} (pooled over {} cells with two or \
                more seeds, {} df; cells {:.3} to {:.3}){}",
            p.source,
            p.runs,
            p.sigma,
            p.cells,
            p.df,
            p.cell_sd_range.0,
            p.cell_sd_range.1,
            p.sigma_paired.map_or_else(String::new, |(s, df)| format!(
                "; sd of differences to B1 paired by seed {s:.3} ({df} df)"
            ))
        ),
        format!(
            "  with {n} seed(s) per configuration, the smallest difference of two configurations (B2 - B1) found with \
                80 % power at a two-sided 5 % level: {unpaired:.3}{} unpaired{}",
            share(unpaired),
            paired.map_or_else(String::new, |d| format!(", {d:.3}{} paired by seed", share(d)))
        ),
    ];
    if n == 1 {
        lines.push(
            "  (one seed per configuration: the plan has no seed-to-seed variance of its own, so these take \
            the pilot's as known; its own runs could not test anything)"
                .into(),
        );
    }
    match regions.effect {
        Some((lo, med, hi)) => lines.push(format!(
            "  region effects (additive model on the plan's {} configurations with touch x {n} seed(s), {} of 19 \
                regions estimable, {} residual df): smallest detectable effect {med:.3}{} for the median region ({lo:.3} to {hi:.3}); difference of two regions' effects {:.3} (median pair); the study's estimator (a region's mean score) tells two regions apart from {:.3} (median pair), if the additive model holds exactly",
            configs.iter().filter(|c| !c.is_empty()).count(),
            regions.estimable,
            regions.df,
            share(med),
            regions.pair_difference.unwrap_or(f64::NAN),
            regions.study_pair_difference.unwrap_or(f64::NAN)
        )),
        None => lines.push(format!(
            "  region effects: the plan's configurations with touch identify no region's effect ({} estimable){}",
            regions.estimable,
            regions.study_pair_difference.map_or_else(String::new, |d| format!("; the study's estimator tells two \
                regions apart from {d:.3} (median pair)"))
        )),
    }
    let mut needs = serde_json::Value::Null;
    if let Some(e) = effect {
        let (u, d) = power::seeds_for(&p, e, 1000);
        let r = power::seeds_for_regions(&p, &configs, e, 1000);
        let say = |v: Option<usize>| v.map_or_else(|| "more than 1000".to_string(), |n| n.to_string());
        lines.push(format!(
            "  a difference of {e} between two configurations needs {} seed(s) per configuration unpaired{}; a median \
                region effect of {e} in this design needs {}",
            say(u),
            if p.sigma_paired.is_some() { format!(", {} paired by seed", say(d)) } else { String::new() },
            say(r)
        ));
        needs = serde_json::json!({"effect": e, "seeds_unpaired": u, "seeds_paired": d, "seeds_regions": r});
    }
    lines.push(
        "  (80 % power of a two-sided 5 % test by the normal approximation; the pilot's variance is that of \
        its own budget and task: scale with care; docs/analysis.md, Power)"
            .into(),
    );
    let json = serde_json::json!({"pilot": p, "seeds": n, "two_configs": {"unpaired": unpaired, "paired": paired}, "regions": regions, "needs": needs});
    Ok(PowerOut { lines, json })
}
