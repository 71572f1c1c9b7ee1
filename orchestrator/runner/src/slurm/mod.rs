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

use crate::attempt::{Attempt, Ending, Next, Then};
use crate::worker::WorkerCommand;
use crate::{Backend, Observer, RunnerError, StopSignal, SweepEvent, SweepOutcome};
use cli::JobState;
use std::collections::{BTreeSet, HashMap, HashSet};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tactile_core::plan::SlurmSettings;
use tactile_core::protocol::EXIT_INTERRUPTED;
use tactile_core::spec::RunSpec;
use tactile_store::index::{PlannedTask, SlurmTaskRow};
use tactile_store::{AttemptOutcome, RunPaths, RunStatus, Store, StoreError, StorePaths, fsutil};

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
        let store_root = std::fs::canonicalize(store.paths().root())
            .map_err(|e| StoreError::Io { path: store.paths().root().to_path_buf(), source: e })?;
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
        format!(
            "set `partition` in the plan's [slurm] table to one of the cluster's partitions{list}, or leave it out for the default"
        )
    } else if m.contains("account") {
        "set `account` in the plan's [slurm] table to an account you may charge (`sacctmgr show assoc user=$USER`), or leave it out".to_string()
    } else if m.contains("time limit") {
        "lower `time` in the plan's [slurm] table to the partition's limit (`sinfo -o \"%P %l\"`)".to_string()
    } else if m.contains("memory") || m.contains("node configuration") || m.contains("cpu") {
        "ask for less: `cpus_per_task` and `mem` in the plan's [slurm] table must fit one node (`sinfo -o \"%P %c %m\"`)".to_string()
    } else if m.contains("array") {
        format!(
            "the cluster limits job arrays (`scontrol show config | grep MaxArraySize`); tactile submits at most \
                {MAX_ARRAY_TASKS} tasks per array, lower `array_throttle` or ask the admins"
        )
    } else if m.contains("qos") {
        "fix the QOS in `extra_sbatch` of the plan's [slurm] table".to_string()
    } else {
        "check the plan's [slurm] table (partition, account, cpus_per_task, mem, time, extra_sbatch)".to_string()
    };
    format!("\nhint: {what}; the script is {} (`tactile run PLAN --dry-run` prints it)", script.display())
}

/// The runs of `specs` a submission would hold, with their attempt numbers, and the number of
/// that submission, from the store at `store_root` if it exists (read only); `observer` hears
/// of the runs already in Slurm.
fn dry_run_queue(
    store_root: &Path,
    specs: &[RunSpec],
    retry_failed: bool,
    observer: &mut dyn Observer,
) -> Result<(Vec<(String, i64)>, i64), RunnerError> {
    if !store_root.join(tactile_store::paths::DB_FILE).exists() {
        return Ok((specs.iter().map(|s| (s.run_id.clone(), 1)).collect(), 1));
    }
    let index = Store::open_read_only(store_root).map_err(|e| RunnerError::Refused(e.to_string()))?;
    let open: HashSet<String> = index.slurm_open_tasks()?.into_iter().map(|t| t.run_id).collect();
    let latest: HashMap<String, i64> = index.slurm_latest_tasks()?.into_iter().map(|t| (t.run_id, t.attempt)).collect();
    let next_submission = index.slurm_jobs(false)?.last().map_or(1, |j| j.submission + 1);
    let mut queue = Vec::new();
    for s in specs {
        let row = index.run(&s.run_id)?;
        let skip = row
            .as_ref()
            .is_some_and(|r| r.status == RunStatus::Done || (r.status == RunStatus::Failed && !retry_failed));
        if skip || open.contains(&s.run_id) {
            continue;
        }
        let attempt = row.map_or(0, |r| r.attempts).max(latest.get(&s.run_id).copied().unwrap_or(0)) + 1;
        queue.push((s.run_id.clone(), attempt));
    }
    if !open.is_empty() {
        observer.note(&format!("{} run(s) are already in Slurm and would be watched, not submitted", open.len()));
    }
    Ok((queue, next_submission))
}

/// The scripts a submission of `queue` would use, for `tactile run --dry-run`; writes nothing.
/// `store_root` need not exist yet.
pub fn dry_run(
    store_root: &Path,
    sweep: &str,
    queue: &[(String, i64)],
    next_submission: i64,
    options: &SlurmOptions,
) -> String {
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
    out.push_str(&format!(
        "\n# ---- {} (task id -> attempt, run folder, protocol lines, stderr)\n",
        paths.tasks(next_submission).display()
    ));
    out.push_str(&script::render_tasks(&tasks));
    if options.settings.report_after {
        let n = next_submission + 1;
        out.push_str(&format!(
            "\n# ---- {} (sbatch --parsable {0}, after the array above)\n",
            paths.script(n).display()
        ));
        out.push_str(&script::render_report(
            sweep,
            &name,
            &format!("tactile:<token>:{n}"),
            n,
            &["<array job id>".to_string()],
            &options.settings,
            &options.tactile,
            &abs,
            &paths,
        ));
    }
    out
}
/// The Slurm backend.
#[derive(Debug, Clone)]
pub struct SlurmBackend {
    options: SlurmOptions,
    slurm: Slurm,
}

impl SlurmBackend {
    /// A backend that submits to the Slurm of this machine.
    pub fn new(options: SlurmOptions) -> SlurmBackend {
        SlurmBackend { options, slurm: Slurm::default() }
    }
}

impl Backend for SlurmBackend {
    fn label(&self) -> &'static str {
        ", Slurm backend"
    }

    fn parallelism(&self) -> usize {
        match self.options.throttle {
            0 => usize::MAX,
            n => n as usize,
        }
    }

    fn open(&mut self, _store: &mut Store, _observer: &mut dyn Observer) -> Result<(), RunnerError> {
        Ok(self.slurm.check()?)
    }

    fn run(
        &mut self,
        store: &mut Store,
        queue: Vec<String>,
        observer: &mut dyn Observer,
        stop: &StopSignal,
    ) -> Result<SweepOutcome, RunnerError> {
        Ok(run(store, queue, &self.options, observer, stop)?)
    }

    fn resume_hint(&self, stopped: bool, plan: &Path, store: &Path) -> String {
        if stopped {
            format!(
                "stopped watching; the jobs keep running in Slurm: `tactile run {}` reattaches to them, `tactile cancel {}` cancels them",
                plan.display(),
                store.display()
            )
        } else {
            "run the same command again to resubmit the cancelled runs".to_string()
        }
    }

    fn dry_run(
        &self,
        store_root: &Path,
        sweep: &str,
        specs: &[RunSpec],
        retry_failed: bool,
        observer: &mut dyn Observer,
    ) -> Result<String, RunnerError> {
        let (queue, next_submission) = dry_run_queue(store_root, specs, retry_failed, observer)?;
        let text = dry_run(store_root, sweep, &queue, next_submission, &self.options);
        observer.note(&format!(
            "dry run: {} run(s) would be submitted as one job array; nothing was submitted or written",
            queue.len()
        ));
        Ok(text)
    }
}

/// Run `queue` (run ids, in order) on Slurm and watch the jobs until every run is done or
/// failed, or a stop is requested (the jobs then keep running; a later call reattaches).
pub fn run(
    store: &mut Store,
    queue: Vec<String>,
    options: &SlurmOptions,
    observer: &mut dyn Observer,
    stop: &StopSignal,
) -> Result<SweepOutcome, SlurmError> {
    let mut sweep = Sweep::new(store, options, observer)?;
    sweep.queue(store, queue)?;
    // Between looks at the queue the orchestrator sleeps; a stop request wakes it at once.
    let (wake, woken) = mpsc::channel::<()>();
    stop.on_request(move || {
        let _ = wake.send(());
    });
    loop {
        if stop.requests() > 0 {
            sweep.outcome.interrupted = true;
            break;
        }
        sweep.poll(store, observer)?;
        sweep.submit(store, observer)?;
        if sweep.watched.is_empty() {
            break;
        }
        let until = Instant::now() + Duration::from_secs(options.settings.poll_s);
        while stop.requests() == 0 && Instant::now() < until {
            let running = sweep.watched.values().filter(|w| w.task.state.as_deref() == Some("RUNNING")).count();
            observer.tick(running, sweep.watched.len() - running);
            let next = observer.tick_every().map_or(until, |every| until.min(Instant::now() + every));
            let _ = woken.recv_timeout(next.saturating_duration_since(Instant::now()));
        }
    }
    let cancelled = sweep.outcome.cancelled;
    if cancelled > 0 {
        observer.note(&format!(
            "{cancelled} run(s) were cancelled in Slurm while this sweep ran; `tactile run` again \
            resubmits them, from their checkpoints"
        ));
        sweep.outcome.interrupted = true;
    }
    Ok(sweep.outcome)
}

/// A task in Slurm, watched until it leaves the queue.
struct Watched {
    task: SlurmTaskRow,
    /// How far its protocol lines have been read.
    offset: u64,
    attempt: Attempt,
}

/// A Slurm sweep under way: the backend's view of the store, the tasks watched, what is to be
/// submitted, and how the sweep went so far.
struct Sweep<'a> {
    slurm: Slurm,
    ctx: Ctx,
    options: &'a SlurmOptions,
    watched: HashMap<TaskKey, Watched>,
    to_submit: Vec<String>,
    /// Until the first look at the queue is over: a task found cancelled then was cancelled
    /// while no orchestrator watched, and running the sweep again is the request to resume it.
    first_pass: bool,
    /// The submission of the report job, once there is one.
    report: Option<i64>,
    outcome: SweepOutcome,
}

impl<'a> Sweep<'a> {
    /// Open the backend's view of the store and reattach to the tasks of earlier invocations.
    fn new(store: &mut Store, options: &'a SlurmOptions, observer: &mut dyn Observer) -> Result<Sweep<'a>, SlurmError> {
        let mut sweep = Sweep {
            slurm: Slurm::default(),
            ctx: Ctx::new(store)?,
            options,
            watched: HashMap::new(),
            to_submit: Vec::new(),
            first_pass: true,
            report: None,
            outcome: SweepOutcome::default(),
        };
        sweep.recover_unconfirmed(store, observer)?;
        // Tasks already in Slurm from an earlier invocation: watch them, do not submit them again.
        for mut t in store.index().slurm_open_tasks()? {
            // Forget the state seen last time, so the first look reports running tasks as started.
            t.state = None;
            sweep.watch(store, t)?;
        }
        if !sweep.watched.is_empty() {
            let runs: HashSet<&str> = sweep.watched.values().map(|w| w.task.run_id.as_str()).collect();
            let jobs: BTreeSet<&str> = sweep.watched.values().filter_map(|w| w.task.job_id.as_deref()).collect();
            observer.note(&format!(
                "reattached to {} run(s) already in Slurm (job {})",
                runs.len(),
                jobs.into_iter().collect::<Vec<_>>().join(", ")
            ));
        }
        Ok(sweep)
    }

    /// Submissions recorded before `sbatch` whose job id was never recorded (the orchestrator
    /// died in between): find the job by its comment, or forget the submission if Slurm never
    /// got it.
    fn recover_unconfirmed(&self, store: &mut Store, observer: &mut dyn Observer) -> Result<(), SlurmError> {
        for job in store.index().slurm_jobs(true)? {
            if job.job_id.is_some() {
                continue;
            }
            match self.slurm.find_by_comment(&job.name, &job.comment) {
                Some(id) => {
                    store.index_mut().slurm_confirm_submission(job.submission, &id)?;
                    observer.note(&format!("found job {id} of an interrupted submission ({})", job.comment));
                }
                None => store.index_mut().slurm_abandon_submission(job.submission)?,
            }
        }
        Ok(())
    }

    /// Queue the runs of `queue` that are not in Slurm already and not done or failed.
    fn queue(&mut self, store: &mut Store, queue: Vec<String>) -> Result<(), SlurmError> {
        let attached: HashSet<String> = self.watched.values().map(|w| w.task.run_id.clone()).collect();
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
                    self.to_submit.push(id);
                }
                RunStatus::Pending => self.to_submit.push(id),
            }
        }
        Ok(())
    }

    fn watch(&mut self, store: &Store, task: SlurmTaskRow) -> Result<(), SlurmError> {
        let run = self.ctx.run_paths(&task.run_id);
        let epochs = store.index().run(&task.run_id)?.map_or(0, |r| r.epochs_total);
        // Progress lines already in the file were seen by an earlier invocation: start at its end.
        let offset = std::fs::metadata(run.attempt_events(task.attempt)).map_or(0, |m| m.len());
        let attempt = Attempt::new(task.run_id.clone(), task.attempt, epochs, run);
        self.watched.insert((task.submission, task.task_id), Watched { task, offset, attempt });
        Ok(())
    }

    /// Submit what is queued as job arrays, and the report job after them if the plan asks.
    fn submit(&mut self, store: &mut Store, observer: &mut dyn Observer) -> Result<(), SlurmError> {
        if self.to_submit.is_empty() {
            return Ok(());
        }
        let runs = std::mem::take(&mut self.to_submit);
        // Slurm's default MaxArraySize is 1001: task ids 0 to 1000.
        for chunk in runs.chunks(MAX_ARRAY_TASKS) {
            self.submit_array(store, chunk, observer)?;
        }
        if self.options.settings.report_after {
            self.report = Some(self.submit_report(store, observer)?);
        }
        Ok(())
    }

    fn submit_array(
        &mut self,
        store: &mut Store,
        runs: &[String],
        observer: &mut dyn Observer,
    ) -> Result<(), SlurmError> {
        let (ctx, options) = (&self.ctx, self.options);
        let (sub, job, tasks) = self.sbatch(store, "array", runs, |sub, comment, tasks| {
            let index_lines: Vec<(i64, RunPaths)> =
                tasks.iter().map(|(_, id, attempt)| (*attempt, ctx.run_paths(id))).collect();
            let script = script::ArrayScript {
                sweep: &ctx.sweep,
                job_name: &ctx.name,
                comment,
                submission: sub,
                tasks: tasks.len(),
                throttle: options.throttle,
                settings: &options.settings,
                command: &options.command,
                paths: &ctx.paths,
            };
            vec![(ctx.paths.tasks(sub), script::render_tasks(&index_lines)), (ctx.paths.script(sub), script.render())]
        })?;
        observer.note(&format!(
            "submitted job array {job} ({} run(s)); Slurm's output in {}",
            tasks.len(),
            self.ctx.paths.submission(sub).display()
        ));
        for t in store.index().slurm_tasks_of(sub)? {
            self.watch(store, t)?;
        }
        Ok(())
    }

    /// Submit the report job after every array still open; a report job of an earlier
    /// submission that has not started yet is replaced.
    fn submit_report(&self, store: &mut Store, observer: &mut dyn Observer) -> Result<i64, SlurmError> {
        let jobs = store.index().slurm_jobs(true)?;
        if let Some(prev) = self.report
            && let Some(j) = jobs.iter().find(|j| j.submission == prev)
            && let Some(id) = &j.job_id
        {
            self.slurm.scancel(std::slice::from_ref(id))?;
            store.index().slurm_job_done(prev)?;
        }
        let after: Vec<String> = jobs.iter().filter(|j| j.kind == "array").filter_map(|j| j.job_id.clone()).collect();
        let (ctx, settings, tactile) = (&self.ctx, &self.options.settings, &self.options.tactile);
        let (sub, job, _) = self.sbatch(store, "report", &[], |sub, comment, _| {
            vec![(
                ctx.paths.script(sub),
                script::render_report(
                    &ctx.sweep,
                    &ctx.name,
                    comment,
                    sub,
                    &after,
                    settings,
                    tactile,
                    &ctx.store_root,
                    &ctx.paths,
                ),
            )]
        })?;
        observer.note(&format!("submitted the report as job {job}, after job(s) {}", after.join(", ")));
        Ok(sub)
    }

    /// One submission of `kind` for `runs`: recorded in the store before `sbatch` runs and
    /// confirmed with its job id after, or forgotten if it fails. `files` gives the files to
    /// write for the submission, its comment and its tasks, the batch script last. Returns the
    /// submission, the job id and the tasks.
    fn sbatch(
        &self,
        store: &mut Store,
        kind: &str,
        runs: &[String],
        files: impl FnOnce(i64, &str, &[PlannedTask]) -> Vec<(PathBuf, String)>,
    ) -> Result<(i64, String, Vec<PlannedTask>), SlurmError> {
        let next = store.index().slurm_jobs(false)?.last().map_or(1, |j| j.submission + 1);
        let prefix = self.ctx.comment_prefix();
        let (sub, tasks) = store.index_mut().slurm_begin_submission(
            kind,
            &self.ctx.name,
            &prefix,
            &self.ctx.paths.script(next).display().to_string(),
            runs,
        )?;
        debug_assert_eq!(sub, next, "the store is locked: nobody else adds submissions");
        let files = files(sub, &format!("{prefix}{sub}"), &tasks);
        let written: Result<(), StoreError> =
            files.iter().try_for_each(|(path, text)| fsutil::write_atomic(path, text.as_bytes()));
        if let Err(e) = written {
            store.index_mut().slurm_abandon_submission(sub)?;
            return Err(e.into());
        }
        let script_path = files.last().map_or_else(|| self.ctx.paths.script(sub), |(p, _)| p.clone());
        match self.slurm.sbatch(&script_path) {
            Ok(job) => {
                store.index_mut().slurm_confirm_submission(sub, &job)?;
                Ok((sub, job, tasks))
            }
            Err(e) => {
                store.index_mut().slurm_abandon_submission(sub)?;
                Err(match e {
                    SlurmError::Rejected { message, .. } => {
                        SlurmError::Rejected { hint: hint_for(&message, &self.slurm, &script_path), message }
                    }
                    e => e,
                })
            }
        }
    }

    /// One look at the queue: states of the watched tasks, their new protocol lines, and the
    /// end of those that left it.
    fn poll(&mut self, store: &mut Store, observer: &mut dyn Observer) -> Result<(), SlurmError> {
        let queue = match self.slurm.squeue(&self.ctx.name) {
            Ok(q) => q,
            Err(e @ SlurmError::NotFound { .. }) => return Err(e),
            // The controller may be restarting: conclude nothing this time.
            Err(e) => {
                observer.note(&format!("could not read the queue ({e}); trying again"));
                return Ok(());
            }
        };
        let in_queue: HashMap<(String, Option<i64>), &JobState> =
            queue.iter().map(|q| ((q.job_id.clone(), q.task_id), q)).collect();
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
        let mut keys: Vec<TaskKey> = self.watched.keys().copied().collect();
        keys.sort();
        for key in keys {
            let Some(w) = self.watched.get_mut(&key) else { continue };
            let Some(job) = w.task.job_id.clone() else { continue };
            match in_queue.get(&(job, Some(w.task.task_id))) {
                Some(q) => {
                    w.seen_in_queue(store, q, observer)?;
                    w.read_lines(store, observer)?;
                }
                None => gone.push(key),
            }
        }
        self.end_gone(store, gone, observer)
    }

    /// End the tasks that left the queue, with how Slurm says they ended.
    fn end_gone(
        &mut self,
        store: &mut Store,
        gone: Vec<TaskKey>,
        observer: &mut dyn Observer,
    ) -> Result<(), SlurmError> {
        let first_pass = std::mem::replace(&mut self.first_pass, false);
        if gone.is_empty() {
            return Ok(());
        }
        let jobs: BTreeSet<String> =
            gone.iter().filter_map(|k| self.watched.get(k).and_then(|w| w.task.job_id.clone())).collect();
        let ended = self.slurm.ended(&jobs.into_iter().collect::<Vec<_>>());
        let mut subs: BTreeSet<i64> = BTreeSet::new();
        for key in gone {
            let Some(mut w) = self.watched.remove(&key) else { continue };
            w.read_lines(store, observer)?;
            let info =
                ended.iter().find(|e| Some(&e.job_id) == w.task.job_id.as_ref() && e.task_id == Some(w.task.task_id));
            let exit_file = std::fs::read_to_string(self.ctx.paths.exit_status(key.0, key.1))
                .ok()
                .and_then(|s| s.trim().parse::<i32>().ok());
            self.finish(store, w, TaskEnd { info, exit_file, first_pass }, observer)?;
            subs.insert(key.0);
        }
        for sub in subs {
            if store.index().slurm_tasks_of(sub)?.iter().all(|t| t.ended) {
                store.index().slurm_job_done(sub)?;
            }
        }
        Ok(())
    }

    /// Record the end of a task that left the queue and end its attempt.
    fn finish(
        &mut self,
        store: &mut Store,
        w: Watched,
        end: TaskEnd<'_>,
        observer: &mut dyn Observer,
    ) -> Result<(), SlurmError> {
        let state = end.info.map(|i| i.state.as_str());
        let code = end.exit_file.or(end.info.and_then(|i| i.exit_code));
        let has_result = store.read_result(&w.task.run_id).is_some();
        let shown_state = state.map(str::to_string).unwrap_or_else(|| match code {
            _ if has_result => "COMPLETED".into(),
            Some(0) => "COMPLETED".into(),
            Some(_) => "FAILED".into(),
            None => "UNKNOWN".into(),
        });
        store.index().slurm_task_ended(
            w.task.submission,
            w.task.task_id,
            &shown_state,
            end.info.and_then(|i| i.reason.as_deref()),
            code,
        )?;
        let slurm_id = w.task.slurm_id().unwrap_or_default();
        let settings = &self.options.settings;
        let ending = |a: &Attempt| judge(a, &slurm_id, state, code, end.first_pass, settings);
        let run_id = w.task.run_id.clone();
        if w.attempt.end(store, code, ending, self.options.max_attempts, &mut self.outcome, observer)? == Next::Retry {
            self.to_submit.push(run_id);
        }
        Ok(())
    }
}

/// How a task that left the queue ended, as far as Slurm and the batch script say.
struct TaskEnd<'a> {
    /// Slurm's record of its end (`sacct`, else `scontrol`), if any.
    info: Option<&'a JobState>,
    /// The exit status the batch script wrote beside the task index, if it did.
    exit_file: Option<i32>,
    /// Seen in the first look at the queue of this invocation.
    first_pass: bool,
}

impl Watched {
    /// The task is in the queue in state `q`: record a change, and say when it starts running.
    fn seen_in_queue(&mut self, store: &Store, q: &JobState, observer: &mut dyn Observer) -> Result<(), SlurmError> {
        if self.task.state.as_deref() == Some(q.state.as_str()) && self.task.reason == q.reason {
            return Ok(());
        }
        store.index().slurm_task_state(self.task.submission, self.task.task_id, &q.state, q.reason.as_deref())?;
        if q.state == "RUNNING" && self.task.state.as_deref() != Some("RUNNING") {
            observer.event(&SweepEvent::Started {
                run_id: self.task.run_id.clone(),
                attempt: self.task.attempt,
                resumed_from_epoch: None,
            });
        }
        self.task.state = Some(q.state.clone());
        self.task.reason = q.reason.clone();
        Ok(())
    }

    /// Read the protocol lines the worker appended since the last look.
    fn read_lines(&mut self, store: &Store, observer: &mut dyn Observer) -> Result<(), SlurmError> {
        let path = self.attempt.run.attempt_events(self.attempt.attempt);
        let Ok(mut f) = std::fs::File::open(&path) else { return Ok(()) };
        if f.seek(SeekFrom::Start(self.offset)).is_err() {
            return Ok(());
        }
        let mut buf = Vec::new();
        let _ = f.read_to_end(&mut buf);
        let Some(end) = buf.iter().rposition(|b| *b == b'\n') else { return Ok(()) };
        self.offset += end as u64 + 1;
        for line in String::from_utf8_lossy(&buf[..end]).lines().filter(|l| !l.trim().is_empty()) {
            self.attempt.line(store.index(), line, observer)?;
        }
        Ok(())
    }
}

/// How an ended task's attempt ended (asked only when it left no valid `result.json`), from
/// Slurm's state and the exit code; messages name the job `slurm_id`.
fn judge(
    a: &Attempt,
    slurm_id: &str,
    state: Option<&str>,
    code: Option<i32>,
    first_pass: bool,
    settings: &SlurmSettings,
) -> Ending {
    let resumed = |why: &str| Ending::Interrupted {
        message: format!("job {slurm_id} {why}; resubmitted, it continues from its checkpoint"),
        then: Then::Resume,
    };
    let failed = |kind, why: String| Ending::Failed { kind, message: format!("job {slurm_id}: {why}") };
    match state {
        Some("CANCELLED") => Ending::Interrupted {
            message: format!(
                "cancelled in Slurm (job {slurm_id}); `tactile run` resubmits it, from its last checkpoint"
            ),
            // Cancelled before this invocation: running the sweep again is the request to resume.
            then: if first_pass { Then::Resume } else { Then::Cancelled },
        },
        Some("PREEMPTED") => resumed("preempted by Slurm"),
        Some("NODE_FAIL" | "BOOT_FAIL") => resumed(&format!("its node failed ({})", state.unwrap_or(""))),
        Some("TIMEOUT") if code == Some(EXIT_INTERRUPTED) => resumed("stopped at the time limit after a checkpoint"),
        Some("TIMEOUT") => failed(
            AttemptOutcome::Timeout,
            format!(
                "hit the time limit ({}) before it could checkpoint; raise `time` or `stop_before_limit_s` in the plan's [slurm] table",
                settings.time.as_deref().unwrap_or("the partition's")
            ),
        ),
        Some("OUT_OF_MEMORY") => failed(
            AttemptOutcome::Crashed,
            format!(
                "ran out of memory (mem = {}); raise `mem` in the plan's [slurm] table",
                settings.mem.as_deref().unwrap_or("the default")
            ),
        ),
        _ if code == Some(EXIT_INTERRUPTED) => resumed("stopped after a checkpoint (signalled before its time limit)"),
        None if code.is_none() => failed(
            AttemptOutcome::Crashed,
            "left the queue without a trace (no result.json, no exit status, no record in Slurm)".into(),
        ),
        _ => match a.ending_from_exit(
            code,
            &code.map_or_else(|| "no exit status".to_string(), |c| format!("exit code {c}")),
            Then::Resume,
        ) {
            Ending::Failed { kind, message } => failed(kind, message),
            interrupted => interrupted,
        },
    }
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
