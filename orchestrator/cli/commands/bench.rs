//! `tactile bench`: the figures users plan with, from one invocation, with the machine and its
//! load: env throughput against the physics it runs and memory per env (the worker's
//! `benchmarks/bench_env.py`), training throughput and the learner's share (`bench_train.py`),
//! both run in the project's worker environment, and the orchestrator's own cost (measured here,
//! on the local backend with the fake worker of the tests). The names under `--json` are stable;
//! docs/benchmarks.md lists them.

use crate::args::{BenchArgs, BenchWhat as What};
use crate::failure::bad_input;
use crate::pyenv::{self, PyEnv};
use crate::scratch::Scratch;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant, SystemTime};
use tactile_core::Plan;
use tactile_runner::worker::WorkerCommand;
use tactile_runner::{Backend, LocalBackend, LocalOptions, Observer, StopSignal, SweepEvent, sys};
use tactile_store::Store;

/// Version of the `--json` layout.
const SCHEMA_VERSION: u32 = 1;

/// Everything one invocation measured.
#[derive(Debug, Serialize)]
struct Bench {
    schema_version: u32,
    /// UTC, when the benchmarks started.
    date: String,
    /// Tiny sizes (`--quick`): the figures mean nothing.
    quick: bool,
    machine: Machine,
    env: Option<EnvFigures>,
    train: Option<TrainFigures>,
    sweep: Option<SweepFigures>,
    /// The MuJoCo Warp backend against the CPU backend (`tactile bench warp`).
    warp: Option<WarpFigures>,
    warnings: Vec<String>,
}

#[derive(Debug, Serialize)]
struct Machine {
    cpu: String,
    cores: usize,
    os: String,
    /// 1, 5 and 15-minute load averages before the first benchmark.
    load_start: [f64; 3],
    /// The same after the last one.
    load_end: [f64; 3],
    /// Other work was running at the start (1-minute load average of 0.5 or more).
    busy: bool,
    /// The orchestrator's and the worker environment's packages (`python -m tactile info`).
    versions: BTreeMap<String, String>,
}

/// Median, minimum and maximum over repeats.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Spread {
    median: f64,
    min: f64,
    max: f64,
}

/// `bench_env.py`'s figures.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvFigures {
    num_envs: u64,
    steps: u64,
    repeats: u64,
    substeps: u64,
    gym_substeps: u64,
    auto_resets_per_repeat: f64,
    steps_per_s_per_core: Variants,
    ratio_to_raw: Spread,
    gym_ratio_to_raw: Spread,
    memory: Memory,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Variants {
    raw: Spread,
    ours: Spread,
    gym: Spread,
    gym_raw: Spread,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Memory {
    at_envs: u64,
    bytes_per_env: Option<f64>,
    rss_bytes: BTreeMap<String, u64>,
}

/// `bench_train.py`'s figures.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainFigures {
    num_envs: u64,
    horizon: u64,
    torch_threads: u64,
    cpu_default: TrainRun,
    study: TrainRun,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainRun {
    dense_units: u64,
    lstm_units: u64,
    epochs_measured: u64,
    env_steps: u64,
    train_steps_per_s: f64,
    env_only_steps_per_s: f64,
    ratio_to_env_only: f64,
    learner_share: f64,
    update_share: f64,
}

/// `bench_warp.py`'s figures: the warp backend on its device against the CPU backend.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WarpFigures {
    device: String,
    device_name: String,
    warp: String,
    mujoco_warp: String,
    cuda_driver: Option<String>,
    steps: u64,
    substeps: u64,
    /// One physics step from recorded states against the C engine, by state.
    parity: BTreeMap<String, WarpParity>,
    cpu: WarpCpu,
    warp_rows: Vec<WarpRow>,
    train: Option<WarpTrain>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WarpParity {
    contacts_c: u64,
    contacts_warp: u64,
    overflow: Vec<String>,
    force_scale: f64,
    sensordata_abs: f64,
    qacc_abs: f64,
    qfrc_abs: f64,
    qfrc_scale: f64,
    qpos_abs: f64,
    hand_hand_contacts: u64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WarpCpu {
    num_envs: u64,
    env_steps_per_s: Spread,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WarpRow {
    worlds: u64,
    build_s: f64,
    env_steps_per_s: Spread,
    physics_steps_per_s: Spread,
    sensors_off_env_steps_per_s: Spread,
    ratio_to_cpu: f64,
    sensor_cost: f64,
    task_share: f64,
    /// The task logic alone on the device (torch), and the same logic in numpy on the host at the same N.
    task_steps_per_s: Spread,
    host_task_steps_per_s: Spread,
    task_on_device_ratio: f64,
    /// Milliseconds per world of starting new episodes in up to 64 worlds at once, warp env and CPU env.
    reset_ms_per_world: f64,
    host_reset_ms_per_world: f64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WarpTrain {
    dense_units: u64,
    lstm_units: u64,
    horizon: u64,
    warp: TrainRun,
    cpu: TrainRun,
    ratio_to_cpu: f64,
}

impl WarpTrain {
    /// The envs of one of its runs: its env steps over the epochs measured and the horizon.
    fn envs(&self, run: &TrainRun) -> u64 {
        run.env_steps / (self.horizon * run.epochs_measured).max(1)
    }
}

/// The orchestrator's own cost, measured in this process on the local backend.
#[derive(Debug, Serialize)]
struct SweepFigures {
    jobs: usize,
    /// Fake-worker runs of one epoch each.
    short_runs: usize,
    cpu_per_run_ms: f64,
    handoff_ms: Handoffs,
    /// Epochs of the quickstart's runs.
    long_run_epochs: u64,
    /// CPU per fake run of `long_run_epochs` epochs (its lines, index updates, hand-off).
    cpu_per_long_run_ms: f64,
    /// CPU per second while workers run and say nothing.
    cpu_ms_per_s_waiting: f64,
    quickstart_run_minutes: f64,
    /// `cpu_per_long_run_ms` plus `quickstart_run_minutes` of waiting.
    quickstart_cpu_per_run_s: f64,
    /// Real tiny training runs on one worker and on every core (null with `--quick`).
    scaling: Option<Scaling>,
}

#[derive(Debug, Serialize)]
struct Handoffs {
    count: usize,
    mean: f64,
    max: f64,
}

#[derive(Debug, Serialize)]
struct Scaling {
    runs: usize,
    wall_s_one_worker: f64,
    wall_s_all_workers: f64,
    speedup: f64,
    speedup_per_core: f64,
}

pub fn bench(args: &BenchArgs) -> Result<ExitCode> {
    let env = PyEnv::locate();
    let started = SystemTime::now();
    let load_start = load_average();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let wants = |w: What| args.what == w || args.what == What::All;
    // Every benchmark runs the worker: the env and training ones directly, the sweep's real runs.
    env.ensure()?;
    let env_figures =
        if wants(What::Env) { Some(run_script::<EnvFigures>(&env, "bench_env.py", args.quick)?) } else { None };
    let train =
        if wants(What::Train) { Some(run_script::<TrainFigures>(&env, "bench_train.py", args.quick)?) } else { None };
    let sweep = if wants(What::Sweep) { Some(sweep_figures(&env, cores, args.quick)?) } else { None };
    // Not part of `all`: on a machine without a GPU it runs on Warp's CPU device, which measures
    // only that the backend works.
    let warp = if args.what == What::Warp {
        Some(run_script::<WarpFigures>(&env, "bench_warp.py", args.quick)?)
    } else {
        None
    };
    if let Some(w) = warp.as_ref().filter(|w| !args.quick && w.device.starts_with("cuda")) {
        keep_gpu_figure(&env, w, &utc_date(started))?;
    }

    let mut versions: BTreeMap<String, String> = env.info()?["versions"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap_or("?").to_string()))
        .collect();
    versions.insert("tactile (orchestrator)".into(), env!("CARGO_PKG_VERSION").into());
    let machine = Machine {
        cpu: cpu_model(),
        cores,
        os: os_name(),
        load_start,
        load_end: load_average(),
        busy: load_start[0] >= 0.5,
        versions,
    };
    let warnings = warnings(&machine, env_figures.as_ref(), args.quick);
    let bench = Bench {
        schema_version: SCHEMA_VERSION,
        date: utc_date(started),
        quick: args.quick,
        machine,
        env: env_figures,
        train,
        sweep,
        warp,
        warnings,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&bench)?);
    } else {
        print!("{}", text(&bench));
    }
    for w in &bench.warnings {
        eprintln!("warning: {w}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Run `python_worker/benchmarks/NAME` in the worker environment (one thread per math library,
/// as workers run) and read the JSON object it prints last; its progress goes to our stderr.
fn run_script<T: serde::de::DeserializeOwned>(env: &PyEnv, name: &str, quick: bool) -> Result<T> {
    let script = env.root.join("python_worker/benchmarks").join(name);
    eprintln!("tactile bench: {}", script.display());
    let mut cmd = Command::new(env.python());
    cmd.arg(&script).envs(pyenv::worker_env()).stdin(Stdio::null()).stderr(Stdio::inherit());
    if quick {
        cmd.arg("--quick");
    }
    let out =
        cmd.output().with_context(|| format!("could not start {} {}", env.python().display(), script.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        anyhow::bail!("{} failed ({}); its messages are above", script.display(), out.status);
    }
    let last = stdout.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    serde_json::from_str(last).with_context(|| {
        format!("{} printed something other than its figures as JSON:\n{}", script.display(), stdout.trim())
    })
}

/// The orchestrator's cost: many short fake runs (CPU per run, hand-offs), fake runs of the
/// quickstart's epochs, fake runs that wait, and real tiny runs on one worker and on all.
fn sweep_figures(env: &PyEnv, cores: usize, quick: bool) -> Result<SweepFigures> {
    let work = Scratch::new("tactile-bench")?;
    let fake = |epoch_s: f64| WorkerCommand {
        program: env.python().display().to_string(),
        args: vec![env.root.join("tests/fault_worker.py").display().to_string()],
        env: vec![("EPOCH_S".into(), epoch_s.to_string()), ("FAULTS".into(), String::new())],
    };
    let short_runs = if quick { 8 } else { 200 };
    // The quickstart run the orchestrator's cost is projected to: its epochs, and its length at the
    // plan's estimated training rate (`Plan::train_steps_per_core_s`).
    let quickstart = Plan::load(&env.root.join("sweeps/quickstart.toml")).map_err(|e| bad_input(e.to_string()))?;
    let long_run_epochs = quickstart.budget.epochs;
    let quickstart_run_minutes = quickstart.budget.total_steps() as f64 / quickstart.train_steps_per_core_s() / 60.0;
    let window_s = if quick { 1.0 } else { 5.0 };
    eprintln!("tactile bench: sweep: {short_runs} fake runs of 1 epoch on {cores} workers");
    let short = Sweep { runs: short_runs, epochs: 1, budget: "num_envs = 1\ncheckpoint_every = 1", jobs: cores }
        .run(&work.path().join("short"), fake(0.0))?;
    eprintln!("tactile bench: sweep: {cores} fake runs of {long_run_epochs} epochs");
    // The index takes a run's progress every PROGRESS_EVERY and at checkpoints: a checkpoint
    // every that many of the quickstart's epochs gives the fake runs as many index writes.
    let epoch_s = quickstart_run_minutes * 60.0 / long_run_epochs.max(1) as f64;
    let writes_every =
        ((tactile_runner::PROGRESS_EVERY.as_secs_f64() / epoch_s).floor() as u64).clamp(1, long_run_epochs.max(1));
    let long_budget = format!("num_envs = 1\ncheckpoint_every = {writes_every}");
    let long = Sweep { runs: cores, epochs: long_run_epochs, budget: &long_budget, jobs: cores }
        .run(&work.path().join("long"), fake(LONG_EPOCH_S))?;
    eprintln!("tactile bench: sweep: {cores} fake runs that say nothing for {:.0} s", window_s + WAIT_SETTLE_S + 2.0);
    let cpu_per_s_waiting =
        waiting_cpu(&work.path().join("waiting"), fake(window_s + WAIT_SETTLE_S + 2.0), cores, window_s)?;
    let scaling = if quick { None } else { Some(scaling(env, cores, work.path())?) };

    let h = &short.handoffs;
    let long_cpu = long.cpu_s / cores as f64;
    Ok(SweepFigures {
        jobs: cores,
        short_runs,
        cpu_per_run_ms: round(short.cpu_s / short_runs as f64 * 1e3, 3),
        handoff_ms: Handoffs {
            count: h.len(),
            mean: round(
                if h.is_empty() {
                    0.0
                } else {
                    h.iter().map(Duration::as_secs_f64).sum::<f64>() / h.len() as f64 * 1e3
                },
                3,
            ),
            max: round(h.iter().map(Duration::as_secs_f64).fold(0.0, f64::max) * 1e3, 3),
        },
        long_run_epochs,
        cpu_per_long_run_ms: round(long_cpu * 1e3, 3),
        cpu_ms_per_s_waiting: round(cpu_per_s_waiting * 1e3, 4),
        quickstart_run_minutes: round(quickstart_run_minutes, 2),
        quickstart_cpu_per_run_s: round(long_cpu + cpu_per_s_waiting * quickstart_run_minutes * 60.0, 4),
        scaling,
    })
}

/// Seconds per epoch of the fake runs of the quickstart's epochs: long enough that every epoch's
/// line wakes the orchestrator on its own, as a real run's do (with no pause the lines arrive in
/// bursts and one wake-up handles many, which measured a quarter of the cost).
const LONG_EPOCH_S: f64 = 0.02;

/// Seconds between a waiting measurement's start and its sampling window: the store, the plan and
/// the workers' start (a Python interpreter each, slower on a busy machine) are not waiting.
const WAIT_SETTLE_S: f64 = 3.0;

/// The orchestrator's CPU per second while its `jobs` workers run and say nothing: fake runs
/// of one epoch of `window_s` + [`WAIT_SETTLE_S`] + 2 s, this process's CPU sampled over
/// `window_s` seconds of it, from [`WAIT_SETTLE_S`] after the start.
fn waiting_cpu(dir: &Path, command: WorkerCommand, jobs: usize, window_s: f64) -> Result<f64> {
    let sampler = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs_f64(WAIT_SETTLE_S));
        let before = sys::self_cpu_seconds();
        std::thread::sleep(Duration::from_secs_f64(window_s));
        (sys::self_cpu_seconds() - before) / window_s
    });
    Sweep { runs: jobs, epochs: 1, budget: "num_envs = 1\ncheckpoint_every = 1", jobs }.run(dir, command)?;
    sampler.join().map_err(|_| anyhow::anyhow!("the CPU sampler panicked"))
}

/// Real tiny training runs, two per core, on one worker and then on every core.
fn scaling(env: &PyEnv, cores: usize, work: &Path) -> Result<Scaling> {
    let runs = 2 * cores;
    let budget = "num_envs = 8\nhorizon = 16\ncheckpoint_every = 8\neval_every = 0\neval_episodes = \
        0\n\n[learner]\ndense_units = 64\nlstm_units = 64";
    eprintln!("tactile bench: sweep: {runs} real tiny training runs on 1 worker, then on {cores}");
    let one = Sweep { runs, epochs: 8, budget, jobs: 1 }.run(&work.join("real-1"), env.worker_command())?;
    let all = Sweep { runs, epochs: 8, budget, jobs: cores }.run(&work.join("real-all"), env.worker_command())?;
    let speedup = one.wall_s / all.wall_s.max(1e-9);
    Ok(Scaling {
        runs,
        wall_s_one_worker: round(one.wall_s, 2),
        wall_s_all_workers: round(all.wall_s, 2),
        speedup: round(speedup, 3),
        speedup_per_core: round(speedup / cores as f64, 3),
    })
}

/// A sweep of `runs` seeds of one configuration, run in this process on the local backend.
struct Sweep<'a> {
    runs: usize,
    /// Epochs per run.
    epochs: u64,
    /// More `[budget]` lines (and tables after it).
    budget: &'a str,
    jobs: usize,
}

/// What one sweep cost.
struct Measured {
    /// This process's CPU time while it ran (the orchestrator's, workers excluded).
    cpu_s: f64,
    wall_s: f64,
    handoffs: Vec<Duration>,
}

impl Sweep<'_> {
    fn run(&self, dir: &Path, command: WorkerCommand) -> Result<Measured> {
        let seeds = (0..self.runs).map(|s| s.to_string()).collect::<Vec<_>>().join(", ");
        let text = format!(
            "[sweep]\nname = \"bench\"\nresults_dir = \"{}\"\nseeds = [{seeds}]\n\n[budget]\nepochs = \
                {}\n{}\n\n[[object]]\nname = \"tennis\"\n\n[[config]]\nregions = [\"fingertips\"]\n",
            dir.display(),
            self.epochs,
            self.budget
        );
        let plan =
            Plan::parse(&dir.join("bench.toml"), &text).map_err(|e| anyhow::anyhow!("the benchmark's plan: {e}"))?;
        let specs = plan.expand();
        let mut store = Store::open(&plan.store_dir())?;
        store.apply_plan(&plan, &specs)?;
        let queue: Vec<String> = specs.iter().map(|s| s.run_id.clone()).collect();
        let options = LocalOptions {
            jobs: self.jobs,
            max_attempts: 1,
            silence_timeout: Duration::from_secs(600),
            stop_grace: Duration::from_secs(10),
            command,
            gpus: Default::default(),
        };
        let mut observer = Failures::default();
        let (cpu0, t0) = (sys::self_cpu_seconds(), Instant::now());
        let outcome = LocalBackend::new(options).run(&mut store, queue, &mut observer, &StopSignal::default())?;
        let (cpu_s, wall_s) = (sys::self_cpu_seconds() - cpu0, t0.elapsed().as_secs_f64());
        if let Some(why) = observer.0.first() {
            anyhow::bail!("a benchmark run failed: {why} (store {})", plan.store_dir().display());
        }
        if outcome.finished != self.runs {
            anyhow::bail!(
                "{} of {} benchmark runs finished (store {})",
                outcome.finished,
                self.runs,
                plan.store_dir().display()
            );
        }
        Ok(Measured { cpu_s, wall_s, handoffs: outcome.handoffs })
    }
}

/// Keeps what went wrong in a benchmark sweep, says nothing else.
#[derive(Default)]
struct Failures(Vec<String>);

impl Observer for Failures {
    fn event(&mut self, event: &SweepEvent) {
        if let SweepEvent::Failed { message, .. } | SweepEvent::Retry { message, .. } = event {
            self.0.push(message.clone());
        }
    }
    fn note(&mut self, _text: &str) {}
}

/// What the reader should know before trusting the figures.
fn warnings(machine: &Machine, env: Option<&EnvFigures>, quick: bool) -> Vec<String> {
    let mut out = Vec::new();
    if quick {
        out.push("--quick: tiny sizes, the figures mean nothing".to_string());
    }
    if machine.busy {
        out.push(format!(
            "the machine was busy (1-minute load average {:.2} at the start, {:.2} at the end, on {} cores): figures \
                are lower and noisier than on an idle machine; compare ratios within one invocation",
            machine.load_start[0], machine.load_end[0], machine.cores
        ));
    }
    if let Some(e) = env
        && e.ratio_to_raw.median > 1.0
    {
        out.push(format!(
            "env: ours / raw is {:.3} (median), above 1: the env cannot be faster than its physics, so \
            this is noise; measure again on a quieter machine or with more repeats",
            e.ratio_to_raw.median
        ));
    }
    out
}

/// The figures for people.
fn text(b: &Bench) -> String {
    use std::fmt::Write as _;
    let sp = |x: &Spread, d: usize| format!("{:.d$} [{:.d$}, {:.d$}]", x.median, x.min, x.max);
    let mut head = String::new();
    let m = &b.machine;
    let load = |l: &[f64; 3]| format!("{:.2} {:.2} {:.2}", l[0], l[1], l[2]);
    let _ = writeln!(
        head,
        "machine: {}, {} cores, {}; load average {} at the start, {} at the end ({})",
        m.cpu,
        m.cores,
        m.os,
        load(&m.load_start),
        load(&m.load_end),
        b.date
    );
    let _ = writeln!(
        head,
        "versions: {}",
        m.versions.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
    );
    let mut sections = vec![head];
    if let Some(e) = &b.env {
        let v = &e.steps_per_s_per_core;
        let mut t = format!(
            "env: {} envs x {} steps, {} repeats; env steps per second per core, median [min, max]\n",
            e.num_envs, e.steps, e.repeats
        );
        for (label, value) in [
            ("raw (the same physics alone)", sp(&v.raw, 0)),
            ("ours (19 regions, default task)", sp(&v.ours, 0)),
            ("ours / raw", sp(&e.ratio_to_raw, 3)),
            ("Gymnasium-Robotics egg", sp(&v.gym, 0)),
            ("its raw physics", sp(&v.gym_raw, 0)),
            ("egg / its raw", sp(&e.gym_ratio_to_raw, 3)),
            (
                "memory",
                e.memory.bytes_per_env.map_or_else(
                    || "not measured".into(),
                    |bytes| format!("{:.1} MB resident per added env at {} envs", bytes / 1e6, e.memory.at_envs),
                ),
            ),
        ] {
            let _ = writeln!(t, "  {label:<34}{value}");
        }
        sections.push(t);
    }
    if let Some(tr) = &b.train {
        let mut t = format!(
            "train: {} envs x {} steps per epoch, {} torch thread(s); env steps per second\n",
            tr.num_envs, tr.horizon, tr.torch_threads
        );
        for (name, r) in [("CPU default", &tr.cpu_default), ("study", &tr.study)] {
            let label = format!("{name} (dense {}, LSTM {})", r.dense_units, r.lstm_units);
            let _ = writeln!(
                t,
                "  {label:<34}training {:.0}, env only {:.0} (ratio {:.2}), learner share {:.0} %",
                r.train_steps_per_s,
                r.env_only_steps_per_s,
                r.ratio_to_env_only,
                r.learner_share * 100.0
            );
        }
        sections.push(t);
    }
    if let Some(w) = &b.sweep {
        let mut t = format!("sweep: the orchestrator on {} workers\n", w.jobs);
        let scaling = w.scaling.as_ref().map_or_else(
            || "not measured with --quick".to_string(),
            |c| {
                format!(
                    "{} real tiny runs: {:.1} s on 1 worker, {:.1} s on {}: {:.2}x = {:.2} x cores",
                    c.runs, c.wall_s_one_worker, c.wall_s_all_workers, w.jobs, c.speedup, c.speedup_per_core
                )
            },
        );
        for (label, value) in [
            ("CPU per run".to_string(), format!("{:.2} ms ({} fake runs of 1 epoch)", w.cpu_per_run_ms, w.short_runs)),
            (
                "hand-off".to_string(),
                format!(
                    "mean {:.2} ms, max {:.2} ms ({} hand-offs)",
                    w.handoff_ms.mean, w.handoff_ms.max, w.handoff_ms.count
                ),
            ),
            (format!("CPU per run of {} epochs", w.long_run_epochs), format!("{:.2} ms", w.cpu_per_long_run_ms)),
            ("CPU while waiting".to_string(), format!("{:.4} ms per second", w.cpu_ms_per_s_waiting)),
            (
                format!("quickstart run ({:.0} min)", w.quickstart_run_minutes),
                format!("{:.3} s of CPU (estimate; goal under 0.1 s)", w.quickstart_cpu_per_run_s),
            ),
            ("scaling".to_string(), scaling),
        ] {
            let _ = writeln!(t, "  {label:<34}{value}");
        }
        sections.push(t);
    }
    if let Some(w) = &b.warp {
        sections.push(warp_text(w));
    }
    sections.join("\n")
}

/// The training figure of a GPU benchmark, kept for `tactile plan check`'s GPU-hour estimate.
#[derive(Debug, Serialize, Deserialize)]
pub struct GpuFigure {
    /// When it was measured (UTC).
    pub date: String,
    /// The GPU.
    pub device_name: String,
    /// Worlds of the measured run.
    pub num_envs: u64,
    /// The network.
    pub dense_units: u64,
    /// The network.
    pub lstm_units: u64,
    /// Training env steps per second on the warp backend.
    pub train_steps_per_s: f64,
}

/// Where the GPU figure is kept: in this machine's worker folder.
pub fn gpu_figure_path(env: &PyEnv) -> PathBuf {
    env.root.join(".tactile/bench/warp.json")
}

fn keep_gpu_figure(env: &PyEnv, w: &WarpFigures, date: &str) -> Result<()> {
    let Some(t) = &w.train else { return Ok(()) };
    let fig = GpuFigure {
        date: date.to_string(),
        device_name: w.device_name.clone(),
        num_envs: t.envs(&t.warp),
        dense_units: t.dense_units,
        lstm_units: t.lstm_units,
        train_steps_per_s: t.warp.train_steps_per_s,
    };
    let path = gpu_figure_path(env);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&path, serde_json::to_string_pretty(&fig)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!("tactile bench: kept the GPU training figure in {} for `tactile plan check`", path.display());
    Ok(())
}

fn warp_text(w: &WarpFigures) -> String {
    use std::fmt::Write as _;
    let sp = |x: &Spread| format!("{:.0} [{:.0}, {:.0}]", x.median, x.min, x.max);
    let mut t = format!(
        "warp: MuJoCo Warp {} (Warp {}) on {} ({}), {} env steps per timing of {} physics steps each; env steps per second, median [min, max]\n",
        w.mujoco_warp, w.warp, w.device, w.device_name, w.steps, w.substeps
    );
    for (state, p) in &w.parity {
        let _ = writeln!(
            t,
            "  one step, {state:<17}contacts {}/{} (C/warp), sensors {:.1e} of {:.2} N, M·qacc {:.1e} of {:.2}, qpos {:.1e}{}",
            p.contacts_c,
            p.contacts_warp,
            p.sensordata_abs,
            p.force_scale,
            p.qfrc_abs,
            p.qfrc_scale,
            p.qpos_abs,
            if p.overflow.is_empty() { String::new() } else { format!(", OVERFLOW {}", p.overflow.join(" ")) }
        );
    }
    let _ = writeln!(t, "  {:<34}{}", format!("CPU backend, {} envs", w.cpu.num_envs), sp(&w.cpu.env_steps_per_s));
    for r in &w.warp_rows {
        let _ = writeln!(
            t,
            "  {:<34}{} = {:.2}x CPU; physics alone {}; sensors off {} (sensors cost {:.0} %); built in {:.0} s",
            format!("warp, {} worlds", r.worlds),
            sp(&r.env_steps_per_s),
            r.ratio_to_cpu,
            sp(&r.physics_steps_per_s),
            sp(&r.sensors_off_env_steps_per_s),
            r.sensor_cost * 100.0,
            r.build_s
        );
        let _ = writeln!(
            t,
            "  {:<34}{} on the device, {} in numpy on the host ({:.2}x); a reset {:.2} ms per world ({:.2} on the CPU backend)",
            "  task logic alone",
            sp(&r.task_steps_per_s),
            sp(&r.host_task_steps_per_s),
            r.task_on_device_ratio,
            r.reset_ms_per_world,
            r.host_reset_ms_per_world
        );
    }
    if let Some(tr) = &w.train {
        let _ = writeln!(
            t,
            "  {:<34}warp {:.0} ({} envs), CPU {:.0} ({} envs): {:.2}x",
            format!("training (dense {}, LSTM {})", tr.dense_units, tr.lstm_units),
            tr.warp.train_steps_per_s,
            tr.envs(&tr.warp),
            tr.cpu.train_steps_per_s,
            tr.envs(&tr.cpu),
            tr.ratio_to_cpu
        );
    }
    if w.device == "cpu" {
        t.push_str("  (Warp's CPU device: one core, generic kernels; these figures show the backend works, not how fast a GPU is)\n");
    }
    t
}

fn round(x: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

/// `/proc/loadavg`'s three averages (zeros where it cannot be read).
fn load_average() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = text.split_whitespace().map(|x| x.parse().unwrap_or(0.0));
    [v.next().unwrap_or(0.0), v.next().unwrap_or(0.0), v.next().unwrap_or(0.0)]
}

/// The CPU's model name from `/proc/cpuinfo`.
fn cpu_model() -> String {
    let text = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("model name").and_then(|r| r.split_once(':')).map(|(_, v)| v.trim().to_string()))
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// The operating system and kernel release.
fn os_name() -> String {
    let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    format!("{} {}", std::env::consts::OS, release.trim()).trim().to_string()
}

/// `t` as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_date(t: SystemTime) -> String {
    let secs = t.duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Days since 1970-01-01 to a civil date (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_civil_utc() {
        assert_eq!(utc_date(SystemTime::UNIX_EPOCH), "1970-01-01T00:00:00Z");
        assert_eq!(utc_date(SystemTime::UNIX_EPOCH + Duration::from_secs(951_782_400 + 3_723)), "2000-02-29T01:02:03Z");
        assert_eq!(utc_date(SystemTime::UNIX_EPOCH + Duration::from_secs(1_796_688_000)), "2026-12-08T00:00:00Z");
    }
}
