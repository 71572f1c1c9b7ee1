//! `tactile run`: open the store, add the plan's runs, run what is not done (an adaptive
//! design's rounds one after the other), summarise.

mod adaptive;
mod slurm;

use super::load_plan;
use crate::args::RunArgs;
use crate::console::paragraph;
use crate::envvars;
use crate::failure::{EXIT_FAILED, EXIT_INTERRUPTED, bad_input};
use crate::progress::{Progress, human_duration};
use crate::pyenv::{self, PyEnv};
use anyhow::{Context, Result};
use std::collections::{BTreeMap, HashMap};
use std::process::ExitCode;
use std::time::{Duration, Instant};
use tactile_core::plan::{BackendKind, Plan};
use tactile_core::spec::RunSpec;
use tactile_runner::worker::WorkerCommand;
use tactile_runner::{
    Backend, GpuShare, LocalBackend, LocalOptions, Observer, RunnerError, SlurmBackend, StopSignal, SweepEvent,
};
use tactile_store::{RunRow, RunStatus, Store, StoreError};

pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let mut plan = load_plan(&args.plan, args.epochs, args.num_envs)?;
    let store_dir = plan.store_dir();
    if args.dry_run {
        adaptive::Rounds::restore(&store_dir, &mut plan, true)?;
        let specs = plan.expand();
        let text = backend(args, &plan, false)?
            .dry_run(&store_dir, &plan.sweep.name, &specs, args.retry_failed, &mut Notes)
            .map_err(|e| {
                if e.is_bad_input() {
                    bad_input(format!("{}: {e}", args.plan.display()))
                } else {
                    anyhow::Error::new(e)
                }
            })?;
        print!("{text}");
        return Ok(ExitCode::SUCCESS);
    }

    // The store first: a second orchestrator must be refused before it touches anything.
    let mut store = open_store(&store_dir)?;
    let mut rounds = adaptive::Rounds::restore(&store_dir, &mut plan, false)?;
    let specs = plan.expand();
    let mut backend = backend(args, &plan, true)?;
    backend.open(&mut store, &mut Notes).map_err(runner_failure)?;
    print_notes(&mut store);
    let todo = prepare(&mut store, &plan, &specs, args, backend.label())?;

    let stop = stop_on_ctrl_c();
    let started = Instant::now();
    // The orchestrator's own cost is counted from here: opening the store and setting up the
    // worker environment are not the runs' cost.
    let cpu_at_start = tactile_runner::sys::self_cpu_seconds();
    let estimate = crate::progress::EtaEstimate::new(
        plan.budget.steps_per_epoch() as f64 / plan.train_steps_per_core_s(),
        backend.parallelism(),
    );
    let mut outcome =
        backend.run(&mut store, todo.queue.clone(), &mut todo.progress(estimate), &stop).map_err(runner_failure)?;
    // An adaptive design's later rounds, each chosen once the runs before it are finished.
    while !outcome.interrupted && stop.requests() == 0 && rounds.next(&store, &mut plan)? {
        let specs = plan.expand();
        store.apply_plan(&plan, &specs).map_err(|e| match e {
            StoreError::Incompatible(m) => bad_input(m),
            other => anyhow::Error::new(other),
        })?;
        print_notes(&mut store);
        let todo = queue(&store)?;
        let more =
            backend.run(&mut store, todo.queue.clone(), &mut todo.progress(estimate), &stop).map_err(runner_failure)?;
        outcome.handoffs.extend(more.handoffs);
        outcome.finished += more.finished;
        outcome.failed += more.failed;
        outcome.cancelled += more.cancelled;
        outcome.interrupted = more.interrupted;
    }

    let rows = store.index().runs_in_plan()?;
    summary(&rows, started.elapsed(), &store);
    print_overhead(&outcome, cpu_at_start);
    if outcome.interrupted {
        eprintln!("tactile: {}", backend.resume_hint(stop.requests() > 0, &args.plan, &store_dir));
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if rows.iter().any(|r| r.status == RunStatus::Done) {
        eprintln!("tactile: the analysis, tables and figures: `tactile report {}`", store_dir.display());
    }
    if rows.iter().any(|r| r.status == RunStatus::Failed) {
        eprintln!("tactile: some runs failed; see `tactile status {}`", store_dir.display());
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    Ok(ExitCode::SUCCESS)
}

/// The plan's backend, with the worker command it runs (the worker environment set up first
/// when `setup`).
fn backend(args: &RunArgs, plan: &Plan, setup: bool) -> Result<Box<dyn Backend>> {
    Ok(match plan.sweep.backend {
        BackendKind::Local => {
            let jobs = args
                .jobs
                .or(Some(plan.sweep.jobs).filter(|j| *j > 0))
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let gpus = if plan.uses_cuda() {
                GpuShare { ids: local_gpus()?, runs_per_gpu: plan.sweep.runs_per_gpu }
            } else {
                GpuShare::default()
            };
            Box::new(LocalBackend::new(LocalOptions {
                jobs,
                max_attempts: plan.sweep.max_attempts,
                silence_timeout: Duration::from_secs(plan.sweep.silence_timeout_s),
                stop_grace: Duration::from_secs(60),
                command: worker_command(setup)?,
                gpus,
            }))
        }
        BackendKind::Slurm => {
            Box::new(SlurmBackend::new(slurm::options(args, plan, slurm::worker_command(plan, setup)?)))
        }
    })
}

/// The GPUs of this machine that the local backend hands out: `CUDA_VISIBLE_DEVICES` when it is
/// set, otherwise the indices `nvidia-smi` lists.
fn local_gpus() -> Result<Vec<String>> {
    if let Ok(v) = std::env::var("CUDA_VISIBLE_DEVICES") {
        let ids: Vec<String> = v.split(',').map(str::trim).filter(|s| !s.is_empty()).map(String::from).collect();
        if ids.is_empty() {
            return Err(bad_input(
                "the plan trains on task.device = \"cuda\" but CUDA_VISIBLE_DEVICES is empty (no GPU given to this \
                    job); set it, or task.device = \"cpu\"",
            ));
        }
        return Ok(ids);
    }
    let out = std::process::Command::new("nvidia-smi").args(["--query-gpu=index", "--format=csv,noheader"]).output();
    let ids: Vec<String> = match &out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect(),
        _ => Vec::new(),
    };
    if ids.is_empty() {
        let why = match out {
            Err(e) => format!("nvidia-smi could not run ({e})"),
            Ok(o) => format!("nvidia-smi found none ({})", String::from_utf8_lossy(&o.stderr).trim()),
        };
        return Err(bad_input(format!(
            "the plan trains on task.device = \"cuda\" but this machine shows no GPU: {why}; `tactile doctor` checks \
                the GPU, or set task.device = \"cpu\""
        )));
    }
    Ok(ids)
}

/// A runner error as the user should see it: their own to fix (exit 2) or a failure.
fn runner_failure(e: RunnerError) -> anyhow::Error {
    if e.is_bad_input() { bad_input(e.to_string()) } else { anyhow::Error::new(e) }
}

/// Notes of a backend before the progress display exists.
struct Notes;

impl Observer for Notes {
    fn event(&mut self, _event: &SweepEvent) {}
    fn note(&mut self, text: &str) {
        eprintln!("tactile: {text}");
    }
}

/// Open the store (taking its lock), which brings its index in line with the run folders (a
/// lost or unreadable index is rebuilt from them), and say what that decided.
fn open_store(dir: &std::path::Path) -> Result<Store> {
    let mut store = match Store::open(dir) {
        Ok(s) => s,
        Err(e @ (StoreError::Locked(..) | StoreError::Incompatible(_))) => return Err(bad_input(e.to_string())),
        Err(e) => return Err(e).with_context(|| format!("opening the store {}", dir.display())),
    };
    print_notes(&mut store);
    Ok(store)
}

/// What the store decided about its runs and files since the last call, one line each.
fn print_notes(store: &mut Store) {
    for note in store.take_notes() {
        eprintln!("tactile: {note}");
    }
}

/// The runs left to do once the plan is in the store.
struct Todo {
    rows: Vec<RunRow>,
    queue: Vec<String>,
}

impl Todo {
    /// Progress display for these runs.
    fn progress(&self, estimate: crate::progress::EtaEstimate) -> Progress {
        let done = self.rows.iter().filter(|r| r.status == RunStatus::Done).count();
        let labels: HashMap<String, String> =
            self.rows.iter().map(|r| (r.run_id.clone(), format!("{} {} s{}", r.label, r.object, r.seed))).collect();
        let remaining: HashMap<String, u64> = self
            .rows
            .iter()
            .filter(|r| self.queue.contains(&r.run_id))
            .map(|r| (r.run_id.clone(), r.epochs_total.saturating_sub(r.epochs_done)))
            .collect();
        Progress::new(self.rows.len(), done, labels, remaining, estimate)
    }
}

/// Put the plan into the store, say what changed since its last revision, reopen failed runs on
/// `--retry-failed`, and queue what is not done. `backend` is added to the first line.
/// A plan whose tactile slots follow its largest configuration, run on a store whose finished
/// runs observe another number of them, would change every run's network and id and train them
/// all again: refused, with the ways on.
fn refuse_silent_slot_change(store: &Store, plan: &Plan) -> Result<()> {
    if plan.tactile_slots_set {
        return Ok(());
    }
    let done = store.index().runs()?.into_iter().filter(|r| r.status == RunStatus::Done);
    let earlier = done
        .filter_map(|r| tactile_store::files::read_spec(&store.paths().run(&r.run_id)).ok().flatten())
        .map(|s| s.tactile_slots)
        .next();
    match earlier {
        Some(m) if m != plan.tactile_slots => Err(bad_input(format!(
            "{}: this plan's largest configuration has {k} regions, so its runs would observe {k} tactile slots, but the store's finished runs observe {m}: every run's network and id would change and every run would train again. \
             To run the new configurations beside the finished runs, make them a sweep of their own (another `sweep.name`); to train everything again at {k} slots, say so with `tactile_slots = {k}` in [sweep]; a plan that may grow can set `tactile_slots = 19` from the start",
            plan.source.display(),
            k = plan.tactile_slots
        ))),
        _ => Ok(()),
    }
}

fn prepare(store: &mut Store, plan: &Plan, specs: &[RunSpec], args: &RunArgs, backend: &str) -> Result<Todo> {
    refuse_silent_slot_change(store, plan)?;
    let previous_plan = store.index().latest_plan_text()?;
    let change = store.apply_plan(plan, specs).map_err(|e| match e {
        StoreError::Incompatible(m) => bad_input(m),
        other => anyhow::Error::new(other),
    })?;
    print_notes(store);
    eprintln!(
        "tactile: sweep `{}` in {} (plan revision {}{backend})",
        plan.sweep.name,
        plan.store_dir().display(),
        change.revision
    );
    if change.changed {
        eprintln!(
            "tactile: the plan changed since the last run: {} run(s) added, {} earlier run(s) are not in this plan \
                (kept in the store, left out of this sweep)",
            change.added.len(),
            change.dropped.len()
        );
        for line in
            previous_plan.as_deref().map(|old| tactile_core::plandiff::diff(old, &plan.text)).unwrap_or_default()
        {
            eprintln!("  changed {line}");
        }
    }
    if args.retry_failed {
        for r in store.index().runs_in_plan()?.iter().filter(|r| r.status == RunStatus::Failed) {
            store.index().set_status(&r.run_id, RunStatus::Pending, None)?;
        }
    }
    queue(store)
}

/// The runs of the plan in the store that are not done, said in one line.
fn queue(store: &Store) -> Result<Todo> {
    let rows = store.index().runs_in_plan()?;
    let earlier_failed = rows.iter().filter(|r| r.status == RunStatus::Failed).count();
    let queue: Vec<String> = rows
        .iter()
        .filter(|r| matches!(r.status, RunStatus::Pending | RunStatus::Running))
        .map(|r| r.run_id.clone())
        .collect();
    let done = rows.iter().filter(|r| r.status == RunStatus::Done).count();
    eprintln!(
        "tactile: {} runs: {done} done, {} to run{}",
        rows.len(),
        queue.len(),
        if earlier_failed > 0 {
            format!(", {earlier_failed} failed earlier (`--retry-failed` tries them again)")
        } else {
            String::new()
        }
    );
    Ok(Todo { rows, queue })
}

/// A stop signal raised by Ctrl-C (and SIGTERM).
fn stop_on_ctrl_c() -> StopSignal {
    let stop = StopSignal::default();
    let handler = stop.clone();
    // A second installation in the same process fails; only tests would do that.
    let _ = ctrlc::set_handler(move || handler.request());
    stop
}

/// The worker command: `TACTILE_WORKER`, else the project's environment (set up first when
/// `setup`).
fn worker_command(setup: bool) -> Result<WorkerCommand> {
    if let Some(cmd) = envvars::get(envvars::WORKER) {
        let mut parts = cmd.split_whitespace().map(str::to_string);
        let program = parts.next().unwrap_or_default();
        return Ok(WorkerCommand { program, args: parts.collect(), env: pyenv::worker_env() });
    }
    let env = PyEnv::locate();
    if setup {
        env.ensure()?;
    }
    env.hold_while_running()?;
    Ok(env.worker_command())
}

/// The orchestrator's own cost: its CPU time per run and the gap between a worker's exit and
/// the next start (read by `tactile bench sweep`).
fn print_overhead(outcome: &tactile_runner::SweepOutcome, cpu_at_start: f64) {
    let cpu = tactile_runner::sys::self_cpu_seconds() - cpu_at_start;
    let runs = (outcome.finished + outcome.failed).max(1);
    let h = &outcome.handoffs;
    let (mean, max) = if h.is_empty() {
        (0.0, 0.0)
    } else {
        (
            h.iter().map(Duration::as_secs_f64).sum::<f64>() / h.len() as f64,
            h.iter().map(Duration::as_secs_f64).fold(0.0, f64::max),
        )
    };
    eprintln!(
        "{}",
        paragraph(&format!(
            "overhead: orchestrator CPU {cpu:.3} s while {} runs ran ({:.1} ms per run; {cpu_at_start:.3} s before, \
                opening the store and checking the environment); {} worker hand-offs, mean {:.1} ms, max {:.1} ms",
            outcome.finished + outcome.failed,
            cpu / runs as f64 * 1e3,
            h.len(),
            mean * 1e3,
            max * 1e3
        ))
    );
}

/// The end-of-sweep table; with the store, it adds each run's return at the start and the end.
fn summary(rows: &[RunRow], elapsed: Duration, store: &Store) {
    let done: Vec<&RunRow> = rows.iter().filter(|r| r.status == RunStatus::Done).collect();
    let failed = rows.iter().filter(|r| r.status == RunStatus::Failed).count();
    eprintln!();
    eprintln!(
        "summary: {} of {} runs done, {failed} failed, {} in this invocation",
        done.len(),
        rows.len(),
        human_duration(elapsed.as_secs_f64())
    );
    if done.is_empty() {
        return;
    }
    // Per (configuration, object, regime): the score and where the curves started and ended, over seeds.
    // A spec or metrics file that cannot be read leaves its run's row without it, and says so.
    // (In a plan with sensing models, the model takes the regime's column.)
    let sensing_axis = std::cell::Cell::new(false);
    let regime_of = |r: &RunRow| -> String {
        match tactile_store::files::read_spec(&store.paths().run(&r.run_id)) {
            Ok(spec) => spec
                .and_then(|s| {
                    sensing_axis.set(sensing_axis.get() || s.sensing.is_some());
                    s.regime.or(s.sensing)
                })
                .unwrap_or_default(),
            Err(e) => {
                eprintln!("warning: {}: {e}; the summary shows it without a regime", r.run_id);
                String::new()
            }
        }
    };
    let mut groups: BTreeMap<(String, String, String), Vec<RunEnd>> = BTreeMap::new();
    for r in &done {
        let metrics = store.paths().run(&r.run_id).metrics();
        let curve = tactile_analysis::curve::read_metrics(&metrics).unwrap_or_else(|e| {
            eprintln!("warning: {e}; the summary shows its run without a curve");
            Vec::new()
        });
        groups.entry((r.label.clone(), r.object.clone(), regime_of(r))).or_default().push(RunEnd {
            seed: r.seed,
            score: r.score,
            start: start_level(&curve),
            end: tactile_analysis::curve::end_level(&curve, END_SHARE, END_BATCHES),
            returns: first_last_return(&metrics),
        });
    }
    let with_regimes = groups.keys().any(|k| !k.2.is_empty());
    let mut table: Vec<_> = groups.iter().collect();
    table.sort_by(|a, b| {
        a.0.2
            .cmp(&b.0.2)
            .then(mean(b.1.iter().filter_map(|r| r.score)).total_cmp(&mean(a.1.iter().filter_map(|r| r.score))))
    });
    let axis = if sensing_axis.get() { "sensing" } else { "regime" };
    let regime_head = if with_regimes { format!(" {axis:<10}") } else { String::new() };
    println!(
        "{:<20} {:<10}{regime_head} {:>7} {:>5} {:>24} {:>18}",
        "configuration", "object", "score", "seeds", "successes first -> end", "return first->last"
    );
    for ((label, object, regime), runs) in &table {
        let score = mean(runs.iter().filter_map(|r| r.score));
        let starts: Vec<f64> = runs.iter().filter_map(|r| r.start).collect();
        let ends: Vec<f64> = runs.iter().filter_map(|r| r.end.as_ref().map(|e| e.mean)).collect();
        let end = match (runs.len(), runs[0].end.as_ref()) {
            _ if ends.is_empty() => "-".to_string(),
            (1, Some(e)) => {
                let (lo, hi) = e.interval();
                format!("{:.2} [{lo:.2}, {hi:.2}]", e.mean)
            }
            _ => match tactile_analysis::stats::mean_ci(&ends) {
                (m, Some((lo, hi))) => format!("{m:.2} [{lo:.2}, {hi:.2}]"),
                (m, None) => format!("{m:.2}"),
            },
        };
        let ret = {
            let r: Vec<(f64, f64)> = runs.iter().filter_map(|r| r.returns).collect();
            if r.is_empty() {
                "-".to_string()
            } else {
                format!("{:.1} -> {:.1}", mean(r.iter().map(|x| x.0)), mean(r.iter().map(|x| x.1)))
            }
        };
        // Runs without a readable metrics.jsonl have no curve to show: `-`, not NaN.
        let successes = if starts.is_empty() && ends.is_empty() {
            "-".to_string()
        } else {
            format!("{:.2} -> {end}", mean(starts.into_iter()))
        };
        let regime = if with_regimes { format!(" {regime:<10}") } else { String::new() };
        println!("{label:<20} {object:<10}{regime} {score:>7.3} {:>5} {successes:>24} {ret:>18}", runs.len());
    }
    let one_seed = table.iter().filter(|(_, runs)| runs.len() == 1).count();
    if one_seed > 1 {
        println!(
            "{}",
            paragraph(&format!(
                "({one_seed} rows rest on one seed each: one seed cannot rank configurations, and a seeded run reproduces \
                 only on the same CPU type and build; add seeds to compare them)"
            ))
        );
    }
    for (object, regime) in groups.keys().map(|k| (k.1.clone(), k.2.clone())).collect::<std::collections::BTreeSet<_>>()
    {
        if let (Some(b1), Some(b2)) = (
            groups.get(&("B1".to_string(), object.clone(), regime.clone())),
            groups.get(&("B2".to_string(), object.clone(), regime.clone())),
        ) {
            let place = if regime.is_empty() { object.clone() } else { format!("{object}, regime {regime}") };
            eprintln!("{}", paragraph(&compare_baselines(&place, b1, b2)));
        }
    }
    eprintln!(
        "{}",
        paragraph(&format!(
            "score: {}; successes: the running mean of goals per finished episode over the first tenth and the last \
                fifth of the epochs, with a 95 % interval (batch means within one run; over seeds with several); return: episode return, first and last tenth",
            tactile_analysis::curve::ScoreKind::default().meaning(tactile_analysis::curve::DEFAULT_WINDOW)
        ))
    );
}

/// The last fifth of a run's epochs, in five batches, is where its curve "ends".
const END_SHARE: f64 = 0.2;
const END_BATCHES: usize = 5;

/// What the summary shows of one finished run.
struct RunEnd {
    seed: u64,
    score: Option<f64>,
    start: Option<f64>,
    end: Option<tactile_analysis::curve::EndLevel>,
    returns: Option<(f64, f64)>,
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.collect();
    if v.is_empty() { f64::NAN } else { tactile_analysis::stats::mean(&v) }
}

/// Mean of the first tenth of a curve.
fn start_level(curve: &[f64]) -> Option<f64> {
    (!curve.is_empty()).then(|| tactile_analysis::stats::mean(&curve[..curve.len().div_ceil(10)]))
}

/// B2 against B1 on the plan's score, the one answer the report gives too: paired by seed where
/// they share two or more seeds, else Welch's interval over seeds, else no interval and why.
fn compare_baselines(object: &str, b1: &[RunEnd], b2: &[RunEnd]) -> String {
    use tactile_analysis::report::headline::{Scores, touch_effect, touch_effect_paired};
    let scores = |g: &[RunEnd]| g.iter().filter_map(|r| r.score.map(|s| (r.seed, s))).collect::<Vec<_>>();
    let (s1, s2) = (scores(b1), scores(b2));
    if s1.is_empty() || s2.is_empty() {
        return format!("B2 - B1 ({object}): no scores to compare");
    }
    let meaning = tactile_analysis::curve::ScoreKind::default().as_str();
    let pairs: Vec<(u64, f64, f64)> =
        s2.iter().filter_map(|(seed, y)| s1.iter().find(|(s, _)| s == seed).map(|(_, x)| (*seed, *x, *y))).collect();
    let effect = if pairs.len() >= 2 {
        touch_effect_paired(&pairs, (s1.len(), s2.len()), meaning)
    } else {
        let values = |v: &[(u64, f64)]| v.iter().map(|p| p.1).collect::<Vec<_>>();
        touch_effect(Scores::from_values(&values(&s1)), Scores::from_values(&values(&s2)), meaning)
    };
    format!("{object}: {}", effect.sentence)
}

/// Mean episode return over the first and the last tenth of a run's epochs (from metrics.jsonl).
fn first_last_return(metrics: &std::path::Path) -> Option<(f64, f64)> {
    let text = std::fs::read_to_string(metrics).ok()?;
    let values: Vec<f64> = text
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v.get("episode_return").and_then(serde_json::Value::as_f64))
        .collect();
    if values.is_empty() {
        return None;
    }
    let k = values.len().div_ceil(10);
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    Some((mean(&values[..k]), mean(&values[values.len() - k..])))
}
