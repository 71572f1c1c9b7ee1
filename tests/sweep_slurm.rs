//! The Slurm backend against a real single-node Slurm (started once for the test binary by
//! `tests/slurm/cluster.sh`, see `util::slurm`) and the fake worker: a sweep completes and a
//! failing task is retried; `scancel` of a running job, then `tactile run`, resumes it from its
//! checkpoint; an orchestrator killed mid-sweep reattaches without submitting twice; `tactile
//! cancel`; the dry run; bad input (no `sbatch`, an unknown partition).

use crate::util::slurm::{Cluster, cluster};
use crate::util::{
    completions, run_dirs, status_json, tactile, tactile_with_fake_worker, text, wait_for_checkpoints, wait_until,
    write_plan,
};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const CONFIGS: &[(&str, &str)] = &[("B1", ""), ("A", "\"THdis\""), ("B", "\"MFpalm\"")];

/// `[sweep]` lines (and a `[slurm]` table) of a Slurm plan for the tests.
fn slurm_plan(dir: &Path, name: &str, configs: &[(&str, &str)], slurm: &str, epochs: u64) -> PathBuf {
    write_plan(dir, name, configs, &format!("backend = \"slurm\"\n\n[slurm]\npoll_s = 1\n{slurm}"), epochs)
}

fn sweep(c: &Cluster, faults: &str) -> Command {
    let mut cmd = tactile_with_fake_worker(faults);
    cmd.env("SLURM_CONF", &c.conf);
    cmd
}

fn status(c: &Cluster, store: &Path) -> serde_json::Value {
    let out = tactile().env("SLURM_CONF", &c.conf).args(["status", "--json"]).arg(store).output().expect("status");
    assert!(out.status.success(), "{}", text(&out));
    serde_json::from_slice(&out.stdout).expect("json")
}

/// `status --json`, or `None` while the store is still being created.
fn try_status(c: &Cluster, store: &Path) -> Option<serde_json::Value> {
    if !store.join("index.sqlite").exists() {
        return None;
    }
    let out = tactile().env("SLURM_CONF", &c.conf).args(["status", "--json"]).arg(store).output().ok()?;
    if !out.status.success() {
        return None;
    }
    serde_json::from_slice(&out.stdout).ok()
}

/// The Slurm job id of the run labelled `label`, once the store records it.
fn wait_for_job_id(c: &Cluster, store: &Path, label: &str) -> String {
    let mut job = String::new();
    wait_until("the job id", Duration::from_secs(30), || {
        job = try_status(c, store)
            .and_then(|v| {
                v["runs"].as_array()?.iter().find(|r| r["label"] == label)?["slurm"]["job_id"]
                    .as_str()
                    .map(str::to_string)
            })
            .unwrap_or_default();
        !job.is_empty()
    });
    job
}

fn run_of<'a>(v: &'a serde_json::Value, label: &str) -> &'a serde_json::Value {
    v["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .find(|r| r["label"] == label)
        .unwrap_or_else(|| panic!("no run {label} in {v}"))
}

fn array_submissions(v: &serde_json::Value) -> usize {
    v["slurm_jobs"].as_array().expect("slurm_jobs").iter().filter(|j| j["kind"] == "array").count()
}

#[test]
fn slurm_sweep_completes_and_a_failing_task_is_retried() {
    let Some(c) = cluster("slurm_sweep_completes_and_a_failing_task_is_retried") else { return };
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(
        dir.path(),
        "slurm-ok",
        CONFIGS,
        "report_after = true\ncpus_per_task = 1\nmem = \"100M\"\ntime = \"10\"",
        3,
    );
    let out = sweep(c, "crash_once:A").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("submitted job array"), "{err}");
    assert!(err.contains("retry") && err.contains("simulated crash"), "the crash is reported and retried: {err}");
    assert!(err.contains("submitted the report as job"), "{err}");

    let store = dir.path().join("results/slurm-ok");
    let v = status(c, &store);
    assert_eq!(v["counts"]["done"], 3, "{v}");
    let a = run_of(&v, "A");
    assert_eq!(a["attempts"], 2, "{a}");
    assert_eq!(a["slurm"]["state"], "COMPLETED", "{a}");
    assert!(a["slurm"]["job_id"].as_str().expect("job id").contains('_'), "{a}");
    // One array for the sweep, one for the retry, and the report job.
    assert_eq!(array_submissions(&v), 2, "{v}");
    assert!(v["slurm_jobs"].as_array().expect("jobs").iter().any(|j| j["kind"] == "report"), "{v}");
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{} finished exactly once", r.display());
    }
    let stderr = std::fs::read_to_string(
        store.join("runs").join(a["run_id"].as_str().expect("id")).join("logs/attempt-1.stderr"),
    )
    .expect("stderr kept");
    assert!(stderr.contains("simulated crash"), "{stderr}");
    // The text status shows the job ids beside the run states.
    let out = tactile().env("SLURM_CONF", &c.conf).arg("status").arg(&store).output().expect("status");
    let shown = String::from_utf8_lossy(&out.stdout);
    assert!(shown.contains("slurm job") && shown.contains(a["slurm"]["job_id"].as_str().expect("id")), "{shown}");
    // Again: nothing is submitted.
    let out = sweep(c, "").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("3 done, 0 to run"), "{}", text(&out));
    assert_eq!(array_submissions(&status(c, &store)), 2);
}

#[test]
fn scancel_of_a_running_job_then_run_resumes_it_from_its_checkpoint() {
    let Some(c) = cluster("scancel_of_a_running_job_then_run_resumes_it_from_its_checkpoint") else { return };
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(dir.path(), "slurm-scancel", &CONFIGS[..1], "", 30);
    let store = dir.path().join("results/slurm-scancel");
    let child = sweep(c, "")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.1")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_for_checkpoints(&store, 1, Duration::from_secs(60));
    let job = wait_for_job_id(c, &store, "B1");
    let out = c.command("scancel").arg(&job).output().expect("scancel");
    assert!(out.status.success(), "{}", text(&out));
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(130), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cancelled in Slurm"), "{}", text(&out));
    assert_eq!(run_of(&status(c, &store), "B1")["status"], "pending");

    let out = sweep(c, "").arg("run").arg(&plan).env("EPOCH_S", "0.01").output().expect("resume");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resumed"), "{}", text(&out));
    let run = &run_dirs(&store)[0];
    assert_eq!(completions(run), 1);
    let events = std::fs::read_to_string(run.join("logs/attempt-2.events.jsonl")).expect("events of attempt 2");
    assert!(
        !events.contains("\"resumed_from_epoch\": 0") && events.contains("resumed_from_epoch"),
        "attempt 2 resumed from a checkpoint: {events}"
    );
}

#[test]
fn killed_orchestrator_reattaches_without_submitting_twice() {
    let Some(c) = cluster("killed_orchestrator_reattaches_without_submitting_twice") else { return };
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(dir.path(), "slurm-k9", CONFIGS, "", 20);
    let store = dir.path().join("results/slurm-k9");
    let mut child = sweep(c, "")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.1")
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    wait_until("a running task", Duration::from_secs(60), || {
        try_status(c, &store)
            .is_some_and(|v| v["runs"].as_array().is_some_and(|rs| rs.iter().any(|r| r["slurm"]["state"] == "RUNNING")))
    });
    child.kill().expect("kill -9");
    child.wait().expect("reap");
    assert!(run_dirs(&store).iter().any(|r| completions(r) == 0), "killed before the end");

    let out = sweep(c, "").arg("run").arg(&plan).env("EPOCH_S", "0.1").output().expect("reattach");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("reattached to"), "{}", text(&out));
    let v = status(c, &store);
    assert_eq!(v["counts"]["done"], 3, "{v}");
    assert_eq!(array_submissions(&v), 1, "no second submission: {v}");
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{} finished exactly once", r.display());
    }
}

#[test]
fn tactile_cancel_cancels_the_sweeps_jobs() {
    let Some(c) = cluster("tactile_cancel_cancels_the_sweeps_jobs") else { return };
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(dir.path(), "slurm-cancel", &CONFIGS[..2], "", 100);
    let store = dir.path().join("results/slurm-cancel");
    let child = sweep(c, "")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.1")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_until("a submission", Duration::from_secs(60), || {
        try_status(c, &store).is_some_and(|v| array_submissions(&v) == 1)
    });
    let out = tactile().env("SLURM_CONF", &c.conf).arg("cancel").arg(&store).output().expect("cancel");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cancelled Slurm job"), "{}", text(&out));
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(130), "{}", text(&out));
    let queue = c.command("squeue").args(["-h", "--name=tactile-slurm-cancel", "-o", "%i"]).output().expect("squeue");
    assert_eq!(String::from_utf8_lossy(&queue.stdout).trim(), "", "nothing left in the queue");
    let v = status(c, &store);
    assert!(v["runs"].as_array().expect("runs").iter().all(|r| r["status"] == "pending"), "{v}");
}

#[test]
fn dry_run_prints_the_sbatch_script_and_writes_nothing() {
    // No cluster needed: the dry run talks to no Slurm.
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(
        dir.path(),
        "slurm-dry",
        CONFIGS,
        "partition = \"cpu\"\narray_throttle = 2\ntime = \"02:00:00\"\nextra_sbatch = [\"--qos=long\"]\nreport_after = true",
        3,
    );
    let out = tactile_with_fake_worker("").args(["run", "--dry-run"]).arg(&plan).output().expect("dry run");
    assert!(out.status.success(), "{}", text(&out));
    let script = String::from_utf8_lossy(&out.stdout);
    for want in [
        "#SBATCH --array=0-2%2",
        "#SBATCH --partition=cpu",
        "#SBATCH --time=02:00:00",
        "#SBATCH --qos=long",
        "#SBATCH --signal=B:TERM@120",
        "fault_worker.py",
        "--dependency=afterany:",
        " report ",
    ] {
        assert!(script.contains(want), "{want} missing:\n{script}");
    }
    assert!(!dir.path().join("results").exists(), "a dry run writes nothing");
}

#[test]
fn no_sbatch_on_the_path_is_bad_input() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(dir.path(), "slurm-nopath", CONFIGS, "", 3);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("PATH", dir.path()).output().expect("run");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`sbatch` is not on the PATH") && err.contains("backend = \"local\""), "{err}");
}

#[test]
fn unknown_partition_shows_slurms_message_and_what_to_change() {
    let Some(c) = cluster("unknown_partition_shows_slurms_message_and_what_to_change") else { return };
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(dir.path(), "slurm-part", CONFIGS, "partition = \"nosuch\"", 3);
    let out = sweep(c, "").arg("run").arg(&plan).output().expect("run");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.to_lowercase().contains("invalid partition"), "Slurm's own message: {err}");
    assert!(
        err.contains("set `partition` in the plan's [slurm] table") && err.contains("debug"),
        "what to change: {err}"
    );
    // Nothing was recorded as submitted: the runs are still pending and the next try starts clean.
    let v = status_json(&dir.path().join("results/slurm-part"));
    assert_eq!(v["counts"]["pending"], 3, "{v}");
    assert_eq!(array_submissions(&v), 0, "{v}");
}

#[test]
fn sigterm_to_the_batch_shell_checkpoints_and_the_run_is_resubmitted() {
    // What Slurm does before the time limit (`--signal=B:TERM@N`) and on preemption: only the
    // batch shell is signalled, and it must pass the signal on to the worker.
    let Some(c) = cluster("sigterm_to_the_batch_shell_checkpoints_and_the_run_is_resubmitted") else { return };
    let dir = tempfile::tempdir().expect("tmp");
    let plan = slurm_plan(dir.path(), "slurm-term", &CONFIGS[..1], "time = \"10\"", 30);
    let store = dir.path().join("results/slurm-term");
    let child = sweep(c, "")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.1")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_for_checkpoints(&store, 1, Duration::from_secs(60));
    let job = wait_for_job_id(c, &store, "B1");
    let out = c.command("scancel").args(["--batch", "--signal=TERM"]).arg(&job).output().expect("scancel --signal");
    assert!(out.status.success(), "{}", text(&out));
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("stopped after a checkpoint"), "{}", text(&out));
    let v = status(c, &store);
    let run = run_of(&v, "B1");
    assert_eq!(
        (run["attempts"].as_u64(), run["failed_attempts"].as_u64()),
        (Some(2), Some(0)),
        "an interruption is not a failure: {run}"
    );
    let folder = &run_dirs(&store)[0];
    assert_eq!(completions(folder), 1);
    let events = std::fs::read_to_string(folder.join("logs/attempt-2.events.jsonl")).expect("events of attempt 2");
    assert!(!events.contains("\"resumed_from_epoch\": 0,"), "attempt 2 resumed from a checkpoint: {events}");
}
