//! The Slurm backend: the runs of a sweep go to Slurm as job arrays (one task per run, a task
//! index file maps task ids to run folders), and `tactile run` watches them until they end.
//!
//! State comes from three places, in this order of authority: the run folder (a valid
//! `result.json` is done, whatever Slurm says), the batch script's own exit-status file beside
//! the task index, and Slurm (`squeue` while a task is queued or running; `sacct` where
//! accounting exists, else `scontrol show job`, for how it ended). Every submission is recorded
//! in the store before `sbatch` runs and confirmed with its job id after, so an orchestrator
//! killed at any point reattaches to its jobs instead of submitting them twice.

pub mod cli;
pub mod script;

pub use cli::Slurm;
pub use script::SlurmPaths;

use crate::worker::{self, WorkerCommand};
use crate::{Observer, StopSignal, SweepEvent, SweepOutcome};
use cli::JobState;
use std::collections::{HashMap, HashSet};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tactile_core::plan::SlurmSettings;
use tactile_core::protocol::{self, WorkerEvent, EXIT_BAD_INPUT, EXIT_INTERRUPTED};
use tactile_store::index::SlurmTaskRow;
use tactile_store::{fsutil, AttemptOutcome, RunPaths, RunStatus, Store, StoreError, StorePaths};

/// Errors of the Slurm backend.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// A Slurm program is missing.
    #[error(
        "`{program}` is not on the PATH. The Slurm backend drives Slurm's own tools (sbatch, squeue, scancel): run `tactile` on a \
         machine of the cluster (a login node) with Slurm's commands on the PATH, or set `backend = \"local\"` in the plan's [sweep]"
    )]
    NotFound {
        /// The program.
        program: String,
    },
    /// `sbatch` refused a submission.
    #[error("Slurm refused the submission:\n  {message}{hint}")]
    Rejected {
        /// Slurm's message.
        message: String,
        /// What to change in the plan (starts with a newline), or empty.
        hint: String,
    },
    /// A Slurm program failed.
    #[error("`{command}` failed: {message}")]
    Failed {
        /// The command.
        command: String,
        /// Its message.
        message: String,
    },
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Receives what the backend does beyond the runs' own events (submissions, reattachment).
pub trait SlurmObserver: Observer {
    /// A line for the user.
    fn note(&mut self, text: &str);
}

/// Settings of a Slurm sweep.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// `[slurm]` of the plan.
    pub settings: SlurmSettings,
    /// Array tasks at once (`%K`); 0 for no limit.
    pub throttle: u64,
    /// Failed attempts before a run is marked failed.
    pub max_attempts: u32,
    /// The worker command, as the compute nodes run it.
    pub command: WorkerCommand,
    /// The `tactile` binary the report job runs.
    pub tactile: PathBuf,
}

/// Tasks per array at most (Slurm's default `MaxArraySize` is 1001).
pub const MAX_ARRAY_TASKS: usize = 1000;

/// Key of a task: (submission, task id).
type TaskKey = (i64, i64);

struct Watched {
    task: SlurmTaskRow,
    run: RunPaths,
    offset: u64,
    epochs: u64,
    error_message: Option<String>,
    finished_seen: bool,
}

/// What the backend needs to know about its store.
struct Ctx {
    paths: SlurmPaths,
    store_root: PathBuf,
    sweep: String,
    name: String,
    token: String,
}

impl Ctx {
    fn new(store: &Store) -> Result<Ctx, SlurmError> {
        let store_root = std::fs::canonicalize(store.paths().root()).map_err(|e| StoreError::Io { path: store.paths().root().to_path_buf(), source: e })?;
        let sweep = store.index().meta("sweep")?.unwrap_or_else(|| "sweep".into());
        let token = match store.index().meta("slurm_token")? {
            Some(t) => t,
            None => {
                let t = new_token();
                store.index().set_meta("slurm_token", &t)?;
                t
            }
        };
        Ok(Ctx { paths: SlurmPaths::new(&store_root), name: job_name(&sweep), store_root, sweep, token })
    }

    fn run_paths(&self, run_id: &str) -> RunPaths {
        StorePaths::new(&self.store_root).run(run_id)
    }

    fn comment_prefix(&self) -> String {
        format!("tactile:{}:", self.token)
    }
}

/// The `--job-name` of a sweep's jobs.
pub fn job_name(sweep: &str) -> String {
    format!("tactile-{sweep}")
}

fn new_token() -> String {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let mut x = (nanos as u64) ^ (u64::from(std::process::id()) << 32);
    // splitmix64: spreads the bits so two stores created together differ.
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    format!("{:012x}", (x ^ (x >> 31)) & 0xffff_ffff_ffff)
}

/// What to change in the plan for a refusal `message` of `sbatch`.
fn hint_for(message: &str, slurm: &Slurm, script: &Path) -> String {
    let m = message.to_lowercase();
    let what = if m.contains("partition") {
        let parts = slurm.partitions();
        let list = if parts.is_empty() { String::new() } else { format!(" (this cluster has: {})", parts.join(", ")) };
        format!("set `partition` in the plan's [slurm] table to one of the cluster's partitions{list}, or leave it out for the default")
    } else if m.contains("account") {
        "set `account` in the plan's [slurm] table to an account you may charge (`sacctmgr show assoc user=$USER`), or leave it out".to_string()
    } else if m.contains("time limit") {
        "lower `time` in the plan's [slurm] table to the partition's limit (`sinfo -o \"%P %l\"`)".to_string()
    } else if m.contains("memory") || m.contains("node configuration") || m.contains("cpu") {
        "ask for less: `cpus_per_task` and `mem` in the plan's [slurm] table must fit one node (`sinfo -o \"%P %c %m\"`)".to_string()
    } else if m.contains("array") {
        format!("the cluster limits job arrays (`scontrol show config | grep MaxArraySize`); tactile submits at most {MAX_ARRAY_TASKS} tasks per array, lower `array_throttle` or ask the admins")
    } else if m.contains("qos") {
        "fix the QOS in `extra_sbatch` of the plan's [slurm] table".to_string()
    } else {
        "check the plan's [slurm] table (partition, account, cpus_per_task, mem, time, extra_sbatch)".to_string()
    };
    format!("\nhint: {what}; the script is {} (`tactile run PLAN --dry-run` prints it)", script.display())
}

/// The scripts a submission of `queue` would use, for `tactile run --dry-run`; writes nothing.
/// `store_root` need not exist yet.
pub fn dry_run(store_root: &Path, sweep: &str, queue: &[(String, i64)], next_submission: i64, options: &SlurmOptions) -> String {
    let abs = std::path::absolute(store_root).unwrap_or_else(|_| store_root.to_path_buf());
    let paths = SlurmPaths::new(&abs);
    let name = job_name(sweep);
    let store_paths = StorePaths::new(&abs);
    let tasks: Vec<(i64, RunPaths)> = queue.iter().map(|(id, attempt)| (*attempt, store_paths.run(id))).collect();
    let mut out = String::new();
    if queue.is_empty() {
        out.push_str("# nothing to submit: every run of the plan is done or failed\n");
        return out;
    }
    let script = script::ArrayScript {
        sweep,
        job_name: &name,
        comment: &format!("tactile:<token>:{next_submission}"),
        submission: next_submission,
        tasks: queue.len(),
        throttle: options.throttle,
        settings: &options.settings,
        command: &options.command,
        paths: &paths,
    };
    out.push_str(&format!("# ---- {} (sbatch --parsable {0})\n", paths.script(next_submission).display()));
    out.push_str(&script.render());
    out.push_str(&format!("\n# ---- {} (task id -> attempt, run folder, protocol lines, stderr)\n", paths.tasks(next_submission).display()));
    out.push_str(&script::render_tasks(&tasks));
    if options.settings.report_after {
        let n = next_submission + 1;
        out.push_str(&format!("\n# ---- {} (sbatch --parsable {0}, after the array above)\n", paths.script(n).display()));
        out.push_str(&script::render_report(sweep, &name, &format!("tactile:<token>:{n}"), n, &["<array job id>".to_string()], &options.settings, &options.tactile, &abs, &paths));
    }
    out
}

/// Run `queue` (run ids, in order) on Slurm and watch the jobs until every run is done or
/// failed, or a stop is requested (the jobs then keep running; a later call reattaches).
pub fn run(store: &mut Store, queue: Vec<String>, options: &SlurmOptions, observer: &mut dyn SlurmObserver, stop: &StopSignal) -> Result<SweepOutcome, SlurmError> {
    let slurm = Slurm::default();
    slurm.check()?;
    let ctx = Ctx::new(store)?;
    recover_unconfirmed(store, &slurm, &ctx, observer)?;

    // Tasks already in Slurm from an earlier invocation: watch them, do not submit them again.
    let mut watched: HashMap<TaskKey, Watched> = HashMap::new();
    for mut t in store.index().slurm_open_tasks()? {
        // Forget the state seen last time, so the first look reports running tasks as started.
        t.state = None;
        watch(store, &ctx, &mut watched, t)?;
    }
    let attached: HashSet<String> = watched.values().map(|w| w.task.run_id.clone()).collect();
    if !attached.is_empty() {
        let jobs: HashSet<String> = watched.values().filter_map(|w| w.task.job_id.clone()).collect();
        let mut jobs: Vec<String> = jobs.into_iter().collect();
        jobs.sort();
        observer.note(&format!("reattached to {} run(s) already in Slurm (job {})", attached.len(), jobs.join(", ")));
    }
    let mut to_submit: Vec<String> = Vec::new();
    for id in queue {
        if attached.contains(&id) {
            continue;
        }
        let Some(row) = store.index().run(&id)? else { continue };
        match row.status {
            RunStatus::Done | RunStatus::Failed => {}
            _ if store.read_result(&id).is_some() => {
                if let Some(result) = store.read_result(&id) {
                    store.index().close_open_attempts(&id, AttemptOutcome::Finished)?;
                    store.index().mark_done(&id, &result)?;
                }
            }
            RunStatus::Running => {
                // Left running by a local sweep or a lost submission: nothing is on it now.
                store.index().close_open_attempts(&id, AttemptOutcome::Lost)?;
                store.index().set_status(&id, RunStatus::Pending, None)?;
                to_submit.push(id);
            }
            RunStatus::Pending => to_submit.push(id),
        }
    }

    let mut outcome = SweepOutcome::default();
    let mut first_pass = true;
    let mut cancelled = 0usize;
    let mut report: Option<i64> = None;
    loop {
        if stop.requests() > 0 {
            outcome.interrupted = true;
            break;
        }
        poll(store, &slurm, &ctx, &mut watched, options, first_pass, &mut to_submit, &mut cancelled, &mut outcome, observer)?;
        first_pass = false;
        if !to_submit.is_empty() {
            let runs = std::mem::take(&mut to_submit);
            // Slurm's default MaxArraySize is 1001: task ids 0 to 1000.
            for chunk in runs.chunks(MAX_ARRAY_TASKS) {
                submit_array(store, &slurm, &ctx, &mut watched, options, chunk.to_vec(), observer)?;
            }
            if options.settings.report_after {
                report = Some(submit_report(store, &slurm, &ctx, options, report, observer)?);
            }
        }
        if watched.is_empty() {
            break;
        }
        // Sleep in short steps, so Ctrl-C is answered at once.
        let until = Instant::now() + Duration::from_secs(options.settings.poll_s);
        while Instant::now() < until && stop.requests() == 0 {
            let running = watched.values().filter(|w| w.task.state.as_deref() == Some("RUNNING")).count();
            observer.tick(running, watched.len() - running);
            std::thread::sleep(Duration::from_millis(200));
        }
    }
    if cancelled > 0 {
        observer.note(&format!("{cancelled} run(s) were cancelled in Slurm while this sweep ran; `tactile run` again resubmits them, from their checkpoints"));
        outcome.interrupted = true;
    }
    Ok(outcome)
}

/// Submissions recorded before `sbatch` whose job id was never recorded (the orchestrator died
/// in between): find the job by its comment, or forget the submission if Slurm never got it.
fn recover_unconfirmed(store: &mut Store, slurm: &Slurm, ctx: &Ctx, observer: &mut dyn SlurmObserver) -> Result<(), SlurmError> {
    for job in store.index().slurm_jobs(true)? {
        if job.job_id.is_some() {
            continue;
        }
        match slurm.find_by_comment(&job.name, &job.comment) {
            Some(id) => {
                store.index_mut().slurm_confirm_submission(job.submission, &id)?;
                observer.note(&format!("found job {id} of an interrupted submission ({})", job.comment));
            }
            None => store.index_mut().slurm_abandon_submission(job.submission)?,
        }
    }
    let _ = ctx;
    Ok(())
}

fn watch(store: &Store, ctx: &Ctx, watched: &mut HashMap<TaskKey, Watched>, task: SlurmTaskRow) -> Result<(), SlurmError> {
    let run = ctx.run_paths(&task.run_id);
    let epochs = store.index().run(&task.run_id)?.map_or(0, |r| r.epochs_total);
    // Progress lines already in the file were seen by an earlier invocation: start at its end.
    let offset = std::fs::metadata(run.attempt_events(task.attempt)).map_or(0, |m| m.len());
    watched.insert((task.submission, task.task_id), Watched { task, run, offset, epochs, error_message: None, finished_seen: false });
    Ok(())
}

fn submit_array(store: &mut Store, slurm: &Slurm, ctx: &Ctx, watched: &mut HashMap<TaskKey, Watched>, options: &SlurmOptions, runs: Vec<String>, observer: &mut dyn SlurmObserver) -> Result<(), SlurmError> {
    let next = store.index().slurm_jobs(false)?.last().map_or(1, |j| j.submission + 1);
    let script_path = ctx.paths.script(next);
    let (sub, tasks) = store.index_mut().slurm_begin_submission("array", &ctx.name, &ctx.comment_prefix(), &script_path.display().to_string(), &runs)?;
    debug_assert_eq!(sub, next, "the store is locked: nobody else adds submissions");
    let comment = format!("{}{sub}", ctx.comment_prefix());
    let index_lines: Vec<(i64, RunPaths)> = tasks.iter().map(|(_, id, attempt)| (*attempt, ctx.run_paths(id))).collect();
    let text = script::ArrayScript {
        sweep: &ctx.sweep,
        job_name: &ctx.name,
        comment: &comment,
        submission: sub,
        tasks: tasks.len(),
        throttle: options.throttle,
        settings: &options.settings,
        command: &options.command,
        paths: &ctx.paths,
    }
    .render();
    let script_path = ctx.paths.script(sub);
    let written = fsutil::write_atomic(&ctx.paths.tasks(sub), script::render_tasks(&index_lines).as_bytes()).and_then(|()| fsutil::write_atomic(&script_path, text.as_bytes()));
    if let Err(e) = written {
        store.index_mut().slurm_abandon_submission(sub)?;
        return Err(e.into());
    }
    match slurm.sbatch(&script_path) {
        Ok(job) => {
            store.index_mut().slurm_confirm_submission(sub, &job)?;
            observer.note(&format!("submitted job array {job} ({} run(s)); Slurm's output in {}", tasks.len(), ctx.paths.submission(sub).display()));
            for t in store.index().slurm_tasks_of(sub)? {
                watch(store, ctx, watched, t)?;
            }
            Ok(())
        }
        Err(SlurmError::Rejected { message, .. }) => {
            store.index_mut().slurm_abandon_submission(sub)?;
            Err(SlurmError::Rejected { hint: hint_for(&message, slurm, &script_path), message })
        }
        Err(e) => {
            store.index_mut().slurm_abandon_submission(sub)?;
            Err(e)
        }
    }
}

/// Submit the report job after every array still open; a report job of an earlier
/// submission that has not started yet is replaced.
fn submit_report(store: &mut Store, slurm: &Slurm, ctx: &Ctx, options: &SlurmOptions, previous: Option<i64>, observer: &mut dyn SlurmObserver) -> Result<i64, SlurmError> {
    let jobs = store.index().slurm_jobs(true)?;
    if let Some(prev) = previous
        && let Some(j) = jobs.iter().find(|j| j.submission == prev)
        && let Some(id) = &j.job_id
    {
        slurm.scancel(std::slice::from_ref(id))?;
        store.index().slurm_job_done(prev)?;
    }
    let after: Vec<String> = jobs.iter().filter(|j| j.kind == "array").filter_map(|j| j.job_id.clone()).collect();
    let next = store.index().slurm_jobs(false)?.last().map_or(1, |j| j.submission + 1);
    let script_path = ctx.paths.script(next);
    let (sub, _) = store.index_mut().slurm_begin_submission("report", &ctx.name, &ctx.comment_prefix(), &script_path.display().to_string(), &[])?;
    let comment = format!("{}{sub}", ctx.comment_prefix());
    let text = script::render_report(&ctx.sweep, &ctx.name, &comment, sub, &after, &options.settings, &options.tactile, &ctx.store_root, &ctx.paths);
    let script_path = ctx.paths.script(sub);
    if let Err(e) = fsutil::write_atomic(&script_path, text.as_bytes()) {
        store.index_mut().slurm_abandon_submission(sub)?;
        return Err(e.into());
    }
    match slurm.sbatch(&script_path) {
        Ok(job) => {
            store.index_mut().slurm_confirm_submission(sub, &job)?;
            observer.note(&format!("submitted the report as job {job}, after job(s) {}", after.join(", ")));
            Ok(sub)
        }
        Err(e) => {
            store.index_mut().slurm_abandon_submission(sub)?;
            Err(match e {
                SlurmError::Rejected { message, .. } => SlurmError::Rejected { hint: hint_for(&message, slurm, &script_path), message },
                e => e,
            })
        }
    }
}

/// Read the protocol lines a running worker appended since the last look.
fn tail_events(store: &Store, w: &mut Watched, observer: &mut dyn SlurmObserver) -> Result<(), SlurmError> {
    let path = w.run.attempt_events(w.task.attempt);
    let Ok(mut f) = std::fs::File::open(&path) else { return Ok(()) };
    if f.seek(SeekFrom::Start(w.offset)).is_err() {
        return Ok(());
    }
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    let Some(end) = buf.iter().rposition(|b| *b == b'\n') else { return Ok(()) };
    w.offset += end as u64 + 1;
    for line in String::from_utf8_lossy(&buf[..end]).lines().filter(|l| !l.trim().is_empty()) {
        let run_id = w.task.run_id.clone();
        match protocol::parse_line(line) {
            Ok(WorkerEvent::Started { resumed_from_epoch, .. }) => {
                observer.event(&SweepEvent::Started { run_id, attempt: w.task.attempt, resumed_from_epoch: Some(resumed_from_epoch) });
            }
            Ok(WorkerEvent::Epoch { epoch, env_steps, steps_per_s, consecutive_successes, .. }) => {
                store.index().progress(&run_id, epoch, env_steps, consecutive_successes, steps_per_s)?;
                observer.event(&SweepEvent::Progress { run_id, epoch, epochs: w.epochs, steps_per_s, consecutive_successes });
            }
            Ok(WorkerEvent::Finished { .. }) => w.finished_seen = true,
            Ok(WorkerEvent::Error { message, .. }) => w.error_message = Some(message),
            Ok(WorkerEvent::Checkpoint { .. } | WorkerEvent::Episode { .. }) => {}
            Err(e) => observer.event(&SweepEvent::Warning { run_id, message: e.to_string() }),
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn poll(
    store: &mut Store,
    slurm: &Slurm,
    ctx: &Ctx,
    watched: &mut HashMap<TaskKey, Watched>,
    options: &SlurmOptions,
    first_pass: bool,
    to_submit: &mut Vec<String>,
    cancelled: &mut usize,
    outcome: &mut SweepOutcome,
    observer: &mut dyn SlurmObserver,
) -> Result<(), SlurmError> {
    let queue = match slurm.squeue(&ctx.name) {
        Ok(q) => q,
        Err(e @ SlurmError::NotFound { .. }) => return Err(e),
        // The controller may be restarting: conclude nothing this time.
        Err(e) => {
            observer.note(&format!("could not read the queue ({e}); trying again"));
            return Ok(());
        }
    };
    let in_queue: HashMap<(String, Option<i64>), &JobState> = queue.iter().map(|q| ((q.job_id.clone(), q.task_id), q)).collect();
    // Report jobs that left the queue are done.
    for j in store.index().slurm_jobs(true)? {
        if j.kind == "report"
            && let Some(id) = &j.job_id
            && !in_queue.contains_key(&(id.clone(), None))
        {
            store.index().slurm_job_done(j.submission)?;
        }
    }
    let mut gone: Vec<TaskKey> = Vec::new();
    let mut keys: Vec<TaskKey> = watched.keys().copied().collect();
    keys.sort();
    for key in keys {
        let Some(w) = watched.get_mut(&key) else { continue };
        let Some(job) = w.task.job_id.clone() else { continue };
        match in_queue.get(&(job, Some(w.task.task_id))) {
            Some(q) => {
                if w.task.state.as_deref() != Some(q.state.as_str()) || w.task.reason != q.reason {
                    store.index().slurm_task_state(key.0, key.1, &q.state, q.reason.as_deref())?;
                    if q.state == "RUNNING" && w.task.state.as_deref() != Some("RUNNING") {
                        observer.event(&SweepEvent::Started { run_id: w.task.run_id.clone(), attempt: w.task.attempt, resumed_from_epoch: None });
                    }
                    w.task.state = Some(q.state.clone());
                    w.task.reason = q.reason.clone();
                }
                tail_events(store, w, observer)?;
            }
            None => gone.push(key),
        }
    }
    if gone.is_empty() {
        return Ok(());
    }
    let mut jobs: Vec<String> = gone.iter().filter_map(|k| watched.get(k).and_then(|w| w.task.job_id.clone())).collect();
    jobs.sort();
    jobs.dedup();
    let ended = slurm.ended(&jobs);
    let mut subs: HashSet<i64> = HashSet::new();
    for key in gone {
        let Some(mut w) = watched.remove(&key) else { continue };
        tail_events(store, &mut w, observer)?;
        let info = ended.iter().find(|e| Some(&e.job_id) == w.task.job_id.as_ref() && e.task_id == Some(w.task.task_id));
        let exit_file = std::fs::read_to_string(ctx.paths.exit_status(key.0, key.1)).ok().and_then(|s| s.trim().parse::<i32>().ok());
        finish_task(store, ctx, w, info, exit_file, options, first_pass, to_submit, cancelled, outcome, observer)?;
        subs.insert(key.0);
    }
    for sub in subs {
        if store.index().slurm_tasks_of(sub)?.iter().all(|t| t.ended) {
            store.index().slurm_job_done(sub)?;
        }
    }
    Ok(())
}

/// How an ended task's attempt is judged.
#[derive(Debug, Clone, PartialEq)]
enum Verdict {
    Finished,
    /// Cancelled (scancel, `tactile cancel`): resubmitted only by a later `tactile run`.
    Cancelled,
    /// Stopped after a checkpoint (time limit ahead, preemption, node failure): resubmitted.
    Interrupted(String),
    /// Failed; counts against the attempts.
    Failed(AttemptOutcome, String),
}

fn judge(has_result: bool, state: Option<&str>, code: Option<i32>, w: &Watched, settings: &SlurmSettings) -> Verdict {
    if has_result {
        return Verdict::Finished;
    }
    let exit = code.map_or_else(|| "no exit status".to_string(), |c| format!("exit code {c}"));
    let detail = |exit: &str| match &w.error_message {
        Some(m) => format!("{exit}: {m}"),
        None => {
            let tail = worker::tail(&w.run.attempt_stderr(w.task.attempt), 4000);
            let last = tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim().to_string();
            if last.is_empty() { exit.to_string() } else { format!("{exit}: {last}") }
        }
    };
    match state {
        Some("CANCELLED") => Verdict::Cancelled,
        Some("PREEMPTED") => Verdict::Interrupted("preempted by Slurm".into()),
        Some("NODE_FAIL" | "BOOT_FAIL") => Verdict::Interrupted(format!("its node failed ({})", state.unwrap_or(""))),
        Some("TIMEOUT") if code == Some(EXIT_INTERRUPTED) => Verdict::Interrupted("stopped at the time limit after a checkpoint".into()),
        Some("TIMEOUT") => Verdict::Failed(
            AttemptOutcome::Timeout,
            format!(
                "hit the time limit ({}) before it could checkpoint; raise `time` or `stop_before_limit_s` in the plan's [slurm] table",
                settings.time.as_deref().unwrap_or("the partition's")
            ),
        ),
        Some("OUT_OF_MEMORY") => Verdict::Failed(AttemptOutcome::Crashed, format!("ran out of memory (mem = {}); raise `mem` in the plan's [slurm] table", settings.mem.as_deref().unwrap_or("the default"))),
        _ if code == Some(EXIT_INTERRUPTED) => Verdict::Interrupted("stopped after a checkpoint (signalled before its time limit)".into()),
        _ if code == Some(EXIT_BAD_INPUT) => Verdict::Failed(AttemptOutcome::BadInput, detail(&exit)),
        _ if code == Some(0) && w.finished_seen => Verdict::Failed(AttemptOutcome::Crashed, "exit code 0 after `finished` but without a valid result.json".into()),
        None if code.is_none() => Verdict::Failed(AttemptOutcome::Crashed, "left the queue without a trace (no result.json, no exit status, no record in Slurm)".into()),
        _ => Verdict::Failed(AttemptOutcome::Crashed, detail(&exit)),
    }
}

#[allow(clippy::too_many_arguments)]
fn finish_task(
    store: &mut Store,
    ctx: &Ctx,
    w: Watched,
    info: Option<&JobState>,
    exit_file: Option<i32>,
    options: &SlurmOptions,
    first_pass: bool,
    to_submit: &mut Vec<String>,
    cancelled: &mut usize,
    outcome: &mut SweepOutcome,
    observer: &mut dyn SlurmObserver,
) -> Result<(), SlurmError> {
    let run_id = w.task.run_id.clone();
    let (sub, task, attempt) = (w.task.submission, w.task.task_id, w.task.attempt);
    let slurm_id = w.task.slurm_id().unwrap_or_default();
    let state = info.map(|i| i.state.as_str());
    let code = exit_file.or(info.and_then(|i| i.exit_code));
    let result = store.read_result(&run_id);
    let verdict = judge(result.is_some(), state, code, &w, &options.settings);
    let shown_state = state.map(str::to_string).unwrap_or_else(|| match (&verdict, code) {
        (Verdict::Finished, _) | (_, Some(0)) => "COMPLETED".into(),
        (_, Some(_)) => "FAILED".into(),
        (_, None) => "UNKNOWN".into(),
    });
    store.index().slurm_task_ended(sub, task, &shown_state, info.and_then(|i| i.reason.as_deref()), code)?;
    let stderr_tail = worker::tail(&w.run.attempt_stderr(attempt), 4000);
    let index = store.index();
    match verdict {
        Verdict::Finished => {
            if let Some(result) = result {
                index.end_attempt(&run_id, attempt, AttemptOutcome::Finished, code, None, None)?;
                index.mark_done(&run_id, &result)?;
                outcome.finished += 1;
                observer.event(&SweepEvent::Finished { run_id, score: result.score });
            }
        }
        Verdict::Cancelled => {
            let msg = format!("cancelled in Slurm (job {slurm_id}); `tactile run` resubmits it, from its last checkpoint");
            index.end_attempt(&run_id, attempt, AttemptOutcome::Interrupted, code, Some(&msg), Some(&stderr_tail))?;
            index.set_status(&run_id, RunStatus::Pending, Some(&msg))?;
            if first_pass {
                // Cancelled before this invocation: running the sweep again is the request to resume.
                to_submit.push(run_id);
            } else {
                *cancelled += 1;
                observer.event(&SweepEvent::Warning { run_id, message: msg });
            }
        }
        Verdict::Interrupted(why) => {
            let msg = format!("job {slurm_id} {why}; resubmitted, it continues from its checkpoint");
            index.end_attempt(&run_id, attempt, AttemptOutcome::Interrupted, code, Some(&msg), Some(&stderr_tail))?;
            index.set_status(&run_id, RunStatus::Pending, Some(&msg))?;
            observer.event(&SweepEvent::Retry { run_id: run_id.clone(), message: msg });
            to_submit.push(run_id);
        }
        Verdict::Failed(kind, why) => {
            let msg = format!("job {slurm_id}: {why}");
            index.end_attempt(&run_id, attempt, kind, code, Some(&msg), Some(&stderr_tail))?;
            let failed_attempts = index.run(&run_id)?.map_or(0, |r| r.failed_attempts);
            let log = w.run.attempt_stderr(attempt);
            if kind == AttemptOutcome::BadInput || failed_attempts >= i64::from(options.max_attempts) {
                let why = if kind == AttemptOutcome::BadInput { msg } else { format!("{msg} (gave up after {failed_attempts} failed attempts; stderr in {})", log.display()) };
                index.set_status(&run_id, RunStatus::Failed, Some(&why))?;
                outcome.failed += 1;
                observer.event(&SweepEvent::Failed { run_id, message: why });
            } else {
                index.set_status(&run_id, RunStatus::Pending, Some(&msg))?;
                observer.event(&SweepEvent::Retry { run_id: run_id.clone(), message: format!("{msg} (stderr in {})", log.display()) });
                to_submit.push(run_id);
            }
        }
    }
    let _ = ctx;
    Ok(())
}

/// The sweep's open jobs (array and report), for `tactile cancel`; also finds a submission
/// whose job id was never recorded.
pub fn cancel(index: &tactile_store::index::Index) -> Result<Vec<String>, SlurmError> {
    let slurm = Slurm::default();
    slurm.check()?;
    let mut ids = Vec::new();
    for j in index.slurm_jobs(true)? {
        match j.job_id {
            Some(id) => ids.push(id),
            None => ids.extend(slurm.find_by_comment(&j.name, &j.comment)),
        }
    }
    slurm.scancel(&ids)?;
    Ok(ids)
}
