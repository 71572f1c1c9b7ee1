//! Slurm's own tools, called as programs and parsed from their stable text formats (`sbatch
//! --parsable`, `squeue -h -o`, `sacct -P -n`, `scontrol show job -o`), never `--json`, whose
//! schema changes between Slurm releases.

use super::SlurmError;
use std::collections::HashMap;
use std::process::{Command, Output};

/// A task (or a plain job) as the queue or the accounting reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobState {
    /// The array job id (or the job id of a plain job).
    pub job_id: String,
    /// The array task id; `None` for a plain job.
    pub task_id: Option<i64>,
    /// Slurm's state name (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `CANCELLED`, ...).
    pub state: String,
    /// Pending or end reason, when given.
    pub reason: Option<String>,
    /// Exit code of the batch script, when ended.
    pub exit_code: Option<i32>,
    /// The job's comment (`squeue` only).
    pub comment: Option<String>,
}

/// The `squeue` format: array job id, task id, state, reason, comment (last: it is free text).
pub const SQUEUE_FORMAT: &str = "%F|%K|%T|%r|%k";

/// Parse `squeue -h -r -o SQUEUE_FORMAT` output.
pub fn parse_squeue(text: &str) -> Vec<JobState> {
    text.lines()
        .filter_map(|line| {
            let mut f = line.splitn(5, '|');
            let job_id = f.next()?.trim().to_string();
            let task = f.next()?.trim();
            let state = f.next()?.trim().to_string();
            let reason = f.next().map(|r| r.trim().to_string()).filter(|r| !r.is_empty() && r != "None");
            let comment = f.next().map(|c| c.trim().to_string()).filter(|c| !c.is_empty() && c != "(null)");
            if job_id.is_empty() || state.is_empty() {
                return None;
            }
            Some(JobState { job_id, task_id: task.parse().ok(), state, reason, exit_code: None, comment })
        })
        .collect()
}

/// Task ids of `0-3,7%2` (Slurm's notation for the tasks an array record stands for).
fn task_range(s: &str) -> Vec<i64> {
    let s = s.trim_start_matches('[').trim_end_matches(']');
    let s = s.split('%').next().unwrap_or("");
    let mut out = Vec::new();
    for part in s.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<i64>(), b.parse::<i64>()) {
                    out.extend(a..=b.min(a + 1_000_000));
                }
            }
            None => out.extend(part.parse::<i64>().ok()),
        }
    }
    out
}

/// `JOBID[_TASKS]` split into the job id and the task ids (none for a plain job).
fn split_job_id(id: &str) -> (String, Vec<Option<i64>>) {
    match id.split_once('_') {
        Some((j, t)) => (j.to_string(), task_range(t).into_iter().map(Some).collect()),
        None => (id.to_string(), vec![None]),
    }
}

/// `N:M` (exit code, signal) as Slurm prints it: the exit code, or 128+signal.
fn parse_exit(s: &str) -> Option<i32> {
    let (code, signal) = s.split_once(':').unwrap_or((s, "0"));
    let code: i32 = code.trim().parse().ok()?;
    let signal: i32 = signal.trim().parse().unwrap_or(0);
    Some(if code == 0 && signal != 0 { 128 + signal } else { code })
}

/// Parse `sacct -P -n -X --format=JobID,State,ExitCode,Reason` output. A record of several
/// tasks (`123_[4-7]`, the part of an array that never started) stands for each of them.
pub fn parse_sacct(text: &str) -> Vec<JobState> {
    let mut out = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split('|').collect();
        if f.len() < 3 {
            continue;
        }
        let (job_id, tasks) = split_job_id(f[0].trim());
        // `CANCELLED by 0` -> `CANCELLED`.
        let state = f[1].split_whitespace().next().unwrap_or("").to_string();
        let reason = f.get(3).map(|r| r.trim().to_string()).filter(|r| !r.is_empty() && r != "None");
        for task_id in tasks {
            out.push(JobState {
                job_id: job_id.clone(),
                task_id,
                state: state.clone(),
                reason: reason.clone(),
                exit_code: parse_exit(f[2]),
                comment: None,
            });
        }
    }
    out
}

/// Parse `scontrol show job -o` output (one `Key=Value ...` line per job or task; the part of
/// an array that never started is one line, `ArrayTaskId=4-7%2`, standing for each task).
pub fn parse_scontrol(text: &str) -> Vec<JobState> {
    let mut out = Vec::new();
    for line in text.lines() {
        let fields: HashMap<&str, &str> = line.split_whitespace().filter_map(|kv| kv.split_once('=')).collect();
        let Some(state) = fields.get("JobState") else { continue };
        let (job_id, tasks) = match (fields.get("ArrayJobId"), fields.get("ArrayTaskId")) {
            (Some(j), Some(t)) => (j.to_string(), task_range(t).into_iter().map(Some).collect()),
            _ => match fields.get("JobId") {
                Some(j) => (j.to_string(), vec![None]),
                None => continue,
            },
        };
        let reason = fields.get("Reason").map(|r| r.to_string()).filter(|r| r != "None");
        for task_id in tasks {
            out.push(JobState {
                job_id: job_id.clone(),
                task_id,
                state: state.to_string(),
                reason: reason.clone(),
                exit_code: fields.get("ExitCode").and_then(|e| parse_exit(e)),
                comment: None,
            });
        }
    }
    out
}

/// `sbatch --parsable` prints `JOBID` or `JOBID;CLUSTER`.
pub fn parse_sbatch(text: &str) -> Option<String> {
    let id = text.lines().map(str::trim).rfind(|l| !l.is_empty())?.split(';').next()?.trim().to_string();
    id.chars().all(|c| c.is_ascii_digit()).then_some(id).filter(|s| !s.is_empty())
}

/// Is `state` one a job ends in (rather than one it passes through)?
pub fn is_final(state: &str) -> bool {
    !matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "COMPLETING"
            | "CONFIGURING"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "RESIZING"
            | "SUSPENDED"
            | "STOPPED"
            | "SIGNALING"
            | "STAGE_OUT"
            | "RESV_DEL_HOLD"
            | "SPECIAL_EXIT"
    )
}

/// Runs Slurm's programs.
#[derive(Debug, Clone, Default)]
pub struct Slurm {
    accounting: std::cell::Cell<Option<bool>>,
}

fn run(program: &str, args: &[String]) -> Result<Output, SlurmError> {
    Command::new(program).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            SlurmError::NotFound { program: program.to_string() }
        } else {
            SlurmError::Failed { command: format!("{program} {}", args.join(" ")), message: e.to_string() }
        }
    })
}

fn stderr_of(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).trim().to_string();
    if e.is_empty() { String::from_utf8_lossy(&o.stdout).trim().to_string() } else { e }
}

impl Slurm {
    /// Is `sbatch` there at all?
    pub fn check(&self) -> Result<(), SlurmError> {
        run("sbatch", &["--version".to_string()]).map(|_| ())
    }

    /// Submit `script` (its `#SBATCH` lines carry every option); returns the job id, or Slurm's
    /// refusal as [`SlurmError::Rejected`].
    pub fn sbatch(&self, script: &std::path::Path) -> Result<String, SlurmError> {
        let args = vec!["--parsable".to_string(), script.display().to_string()];
        let out = run("sbatch", &args)?;
        let text = String::from_utf8_lossy(&out.stdout);
        match parse_sbatch(&text) {
            Some(id) if out.status.success() => Ok(id),
            _ => Err(SlurmError::Rejected { message: stderr_of(&out), hint: String::new() }),
        }
    }

    /// The jobs named `name` in the queue, one line per array task. `Err` when `squeue` failed
    /// (the controller is unreachable): then nothing may be concluded from the queue.
    pub fn squeue(&self, name: &str) -> Result<Vec<JobState>, SlurmError> {
        let args = vec!["-h".into(), "-r".into(), format!("--name={name}"), "-o".into(), SQUEUE_FORMAT.into()];
        let out = run("squeue", &args)?;
        if !out.status.success() {
            return Err(SlurmError::Failed { command: format!("squeue {}", args.join(" ")), message: stderr_of(&out) });
        }
        Ok(parse_squeue(&String::from_utf8_lossy(&out.stdout)))
    }

    /// How the tasks of `job_ids` ended: from `sacct` where accounting exists, else from
    /// `scontrol show job` (which knows finished jobs for `MinJobAge` seconds).
    /// Only records in a final state count: the accounting may lag behind the queue.
    pub fn ended(&self, job_ids: &[String]) -> Vec<JobState> {
        if job_ids.is_empty() {
            return Vec::new();
        }
        let mut rows: Vec<JobState> = Vec::new();
        if self.accounting.get() != Some(false) {
            let args = vec![
                "-P".into(),
                "-n".into(),
                "-X".into(),
                "-j".into(),
                job_ids.join(","),
                "--format=JobID,State,ExitCode,Reason".into(),
            ];
            match run("sacct", &args) {
                Ok(out)
                    if out.status.success()
                        && !String::from_utf8_lossy(&out.stdout).contains("accounting storage is disabled") =>
                {
                    self.accounting.set(Some(true));
                    rows.extend(
                        parse_sacct(&String::from_utf8_lossy(&out.stdout)).into_iter().filter(|r| is_final(&r.state)),
                    );
                }
                _ => self.accounting.set(Some(false)),
            }
        }
        for id in job_ids {
            if let Ok(out) = run("scontrol", &["show".into(), "job".into(), "-o".into(), id.clone()])
                && out.status.success()
            {
                for r in parse_scontrol(&String::from_utf8_lossy(&out.stdout)) {
                    if is_final(&r.state) && !rows.iter().any(|s| s.job_id == r.job_id && s.task_id == r.task_id) {
                        rows.push(r);
                    }
                }
            }
        }
        rows
    }

    /// Every job `scontrol` still knows, for finding a submission by its comment.
    pub fn find_by_comment(&self, name: &str, comment: &str) -> Option<String> {
        if let Ok(rows) = self.squeue(name)
            && let Some(r) = rows.iter().find(|r| r.comment.as_deref() == Some(comment))
        {
            return Some(r.job_id.clone());
        }
        let out = run("scontrol", &["show".into(), "job".into(), "-o".into()]).ok()?;
        String::from_utf8_lossy(&out.stdout).lines().find_map(|line| {
            let fields: HashMap<&str, &str> = line.split_whitespace().filter_map(|kv| kv.split_once('=')).collect();
            (fields.get("JobName") == Some(&name) && fields.get("Comment") == Some(&comment))
                .then(|| fields.get("ArrayJobId").or(fields.get("JobId")).map(|s| s.to_string()))
                .flatten()
        })
    }

    /// Cancel jobs (array job ids cancel every task). Jobs that already ended are not errors.
    pub fn scancel(&self, ids: &[String]) -> Result<(), SlurmError> {
        if ids.is_empty() {
            return Ok(());
        }
        let out = run("scancel", ids)?;
        let err = stderr_of(&out);
        if !out.status.success()
            && !err.lines().all(|l| l.contains("already completing or completed") || l.contains("Invalid job id"))
        {
            return Err(SlurmError::Failed { command: format!("scancel {}", ids.join(" ")), message: err });
        }
        Ok(())
    }

    /// The cluster's partitions (for hints), empty if `sinfo` fails.
    pub fn partitions(&self) -> Vec<String> {
        let Ok(out) = run("sinfo", &["-h".into(), "-o".into(), "%R".into()]) else { return Vec::new() };
        let mut v: Vec<String> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty())
            .collect();
        v.sort();
        v.dedup();
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines_with_tasks_and_plain_jobs() {
        let rows = parse_squeue(
            "5|0|RUNNING|None|tactile:ab:1\n5|3|PENDING|JobArrayTaskLimit|tactile:ab:1\n9|N/A|PENDING|Dependency|(null)\n",
        );
        assert_eq!(rows.len(), 3);
        assert_eq!(
            (rows[0].job_id.as_str(), rows[0].task_id, rows[0].state.as_str(), rows[0].reason.as_deref()),
            ("5", Some(0), "RUNNING", None)
        );
        assert_eq!(rows[1].reason.as_deref(), Some("JobArrayTaskLimit"));
        assert_eq!(rows[0].comment.as_deref(), Some("tactile:ab:1"));
        assert_eq!((rows[2].task_id, rows[2].comment.as_deref()), (None, None));
    }

    #[test]
    fn sacct_lines_with_steps_left_out_and_cancelled_by() {
        let rows = parse_sacct(
            "10_0|COMPLETED|0:0|None\n10_1|CANCELLED by 0|0:15|None\n10_2|FAILED|7:0|NonZeroExitCode\n10_[3-5]|CANCELLED by 0|0:0|None\n",
        );
        assert_eq!(rows.len(), 6);
        assert_eq!((rows[5].task_id, rows[5].state.as_str()), (Some(5), "CANCELLED"));
        assert_eq!((rows[1].state.as_str(), rows[1].exit_code), ("CANCELLED", Some(143)));
        assert_eq!((rows[2].task_id, rows[2].exit_code), (Some(2), Some(7)));
    }

    #[test]
    fn scontrol_one_liners() {
        let text = "JobId=6 ArrayJobId=5 ArrayTaskId=0 JobName=x JobState=CANCELLED Reason=None ExitCode=3:0\n\
                    JobId=5 ArrayJobId=5 ArrayTaskId=2-3%2 JobState=PENDING Reason=JobArrayTaskLimit ExitCode=0:0\n\
                    JobId=9 JobName=r JobState=COMPLETED Reason=None ExitCode=0:0\n";
        let rows = parse_scontrol(text);
        assert_eq!(rows.len(), 4);
        assert_eq!(
            (rows[0].job_id.as_str(), rows[0].task_id, rows[0].state.as_str(), rows[0].exit_code),
            ("5", Some(0), "CANCELLED", Some(3))
        );
        assert_eq!((rows[1].task_id, rows[2].task_id, rows[2].state.as_str()), (Some(2), Some(3), "PENDING"));
        assert_eq!((rows[3].job_id.as_str(), rows[3].task_id), ("9", None));
    }

    #[test]
    fn sbatch_parsable_with_and_without_cluster() {
        assert_eq!(parse_sbatch("123\n").as_deref(), Some("123"));
        assert_eq!(parse_sbatch("456;cluster\n").as_deref(), Some("456"));
        assert_eq!(parse_sbatch("sbatch: error: nope\n"), None);
    }
}
