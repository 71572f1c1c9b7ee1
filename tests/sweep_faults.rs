//! The local runner against a fake worker (tests/fault_worker.py) that crashes, hangs, prints
//! garbage or gets interrupted; `kill -9` of the orchestrator; the store lock; changed plans.

use crate::util::{
    completions, run_dirs, status_json, tactile_with_fake_worker, text, wait_for_checkpoints, wait_until, write_plan,
};
use std::path::Path;
use std::time::{Duration, Instant};

const CONFIGS: &[(&str, &str)] = &[("B1", ""), ("B2", "\"fingertips\""), ("A", "\"THdis\""), ("B", "\"MFpalm\"")];

fn scores(store: &Path) -> Vec<(String, f64)> {
    let v = status_json(store);
    let mut out: Vec<(String, f64)> = v["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .map(|r| (r["run_id"].as_str().expect("id").to_string(), r["score"].as_f64().unwrap_or(f64::NAN)))
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn clean_sweep_finishes_every_run_once_and_resume_is_a_no_op() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "clean", CONFIGS, "", 3);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(table.contains("configuration"), "summary table on stdout\n{}", text(&out));
    assert!(!table.contains("NaN"), "runs without metrics.jsonl show `-`, not NaN:\n{table}");
    let store = dir.path().join("results/clean");
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 4, "{v}");
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{}", r.display());
        assert!(r.join("spec.json").exists() && r.join("result.json").exists());
    }
    // Again: nothing to run, nothing run twice.
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("4 done, 0 to run"), "{}", text(&out));
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1);
    }
}

#[test]
fn crashed_worker_is_retried_with_its_stderr_kept() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "crash", CONFIGS, "", 3);
    let out = tactile_with_fake_worker("crash_once:A").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("retry"), "{}", text(&out));
    let store = dir.path().join("results/crash");
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 4, "{v}");
    let a = v["runs"].as_array().expect("runs").iter().find(|r| r["label"] == "A").expect("A").clone();
    assert_eq!(a["attempts"], 2);
    let run = store.join("runs").join(a["run_id"].as_str().expect("id"));
    let stderr = std::fs::read_to_string(run.join("logs/attempt-1.stderr")).expect("stderr kept");
    assert!(stderr.contains("simulated crash at epoch 2"), "{stderr}");
    assert_eq!(completions(&run), 1);
}

#[test]
fn run_that_keeps_crashing_fails_and_the_sweep_goes_on() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "fails", CONFIGS, "", 3);
    let out = tactile_with_fake_worker("crash:A,bad_input:B").arg("run").arg(&plan).output().expect("run");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let v = status_json(&dir.path().join("results/fails"));
    assert_eq!((v["counts"]["done"].as_u64(), v["counts"]["failed"].as_u64()), (Some(2), Some(2)), "{v}");
    let runs = v["runs"].as_array().expect("runs");
    let a = runs.iter().find(|r| r["label"] == "A").expect("A");
    assert_eq!(a["attempts"], 2, "max_attempts = 2");
    assert!(a["error"].as_str().expect("error").contains("simulated crash"), "{a}");
    let b = runs.iter().find(|r| r["label"] == "B").expect("B");
    assert_eq!(b["attempts"], 1, "bad input is not retried");
    assert!(b["error"].as_str().expect("error").contains("unknown task key"), "{b}");
}

#[test]
fn silent_worker_is_killed_and_retried() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "hang", &CONFIGS[..2], "silence_timeout_s = 2", 3);
    let started = Instant::now();
    let out = tactile_with_fake_worker("hang_once:B2,garbage:B1").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    assert!(started.elapsed() < Duration::from_secs(60), "the hang was cut short");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no output for 2 s"), "{err}");
    assert!(err.contains("unreadable worker line"), "garbage is reported: {err}");
    let v = status_json(&dir.path().join("results/hang"));
    assert_eq!(v["counts"]["done"], 2, "{v}");
}

#[test]
fn a_worker_line_that_is_not_utf8_is_a_warning_not_a_failure() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "bytes", &CONFIGS[..2], "", 3);
    let out = tactile_with_fake_worker("not_utf8:B2").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unreadable worker line") && err.contains("\\xff\\xfe latin-1 caf\\xe9"),
        "the bytes are escaped in the warning: {err}"
    );
    assert!(
        err.contains("the analysis, tables and figures: `tactile report"),
        "a finished sweep names its report: {err}"
    );
    let v = status_json(&dir.path().join("results/bytes"));
    assert_eq!(v["counts"]["done"], 2, "{v}");
    assert!(v["runs"].as_array().expect("runs").iter().all(|r| r["attempts"] == 1), "no retry: {v}");
}

fn done_count(store: &Path) -> usize {
    run_dirs(store).iter().filter(|r| r.join("result.json").exists()).count()
}

#[test]
fn kill_9_of_the_orchestrator_then_resume_finishes_every_run_exactly_once() {
    // Reference: the same sweep, uninterrupted.
    let reference = tempfile::tempdir().expect("tmp");
    let plan = write_plan(reference.path(), "k9", CONFIGS, "", 8);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.02").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));

    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "k9", CONFIGS, "", 8);
    let store = dir.path().join("results/k9");
    let mut child = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.1")
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    // Kill it while the first runs are done and others are half-way.
    wait_until("a finished run", Duration::from_secs(60), || store.join("runs").exists() && done_count(&store) >= 1);
    std::thread::sleep(Duration::from_millis(300));
    child.kill().expect("kill -9");
    child.wait().expect("reap");
    assert!(done_count(&store) < 4, "killed before the end");

    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.02").output().expect("resume");
    assert!(out.status.success(), "{}", text(&out));
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{} finished exactly once", r.display());
    }
    assert_eq!(scores(&store), scores(&reference.path().join("results/k9")), "same results as the uninterrupted sweep");
}

#[test]
fn second_orchestrator_on_the_same_store_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "lock", &CONFIGS[..2], "", 40);
    let store = dir.path().join("results/lock");
    let mut first = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.05")
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    wait_until("the store", Duration::from_secs(30), || store.join("index.sqlite").exists());
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("second");
    first.kill().expect("kill");
    first.wait().expect("reap");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("in use by another `tactile` process"), "{}", text(&out));
}

#[test]
fn a_deleted_lock_file_lets_no_second_orchestrator_in() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "unlocked", &CONFIGS[..2], "", 40);
    let store = dir.path().join("results/unlocked");
    let mut first = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.05")
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    wait_until("the store", Duration::from_secs(30), || {
        store.join("index.sqlite").exists() && store.join(".lock").exists()
    });
    std::fs::remove_file(store.join(".lock")).expect("the user deletes the lock file");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("second");
    let still_running = first.try_wait().expect("poll").is_none();
    first.kill().expect("kill");
    first.wait().expect("reap");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("in use by another `tactile` process") && err.contains(&format!("held by pid {}", first.id())),
        "the holder is named: {err}"
    );
    assert!(still_running, "the first orchestrator was left alone");
}

#[test]
fn ctrl_c_checkpoints_workers_and_the_next_run_resumes_them() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "sigint", &CONFIGS[..2], "", 30);
    let store = dir.path().join("results/sigint");
    let child = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.05")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_for_checkpoints(&store, 2, Duration::from_secs(30));
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill").args(["-INT", &pid]).status().expect("kill").success());
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(130), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("writing checkpoints"), "{}", text(&out));
    assert_eq!(done_count(&store), 0);

    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.005").output().expect("resume");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resumed"), "{}", text(&out));
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1);
        let first = std::fs::read_to_string(r.join("logs/attempt-2.events.jsonl")).expect("events");
        assert!(!first.contains("\"resumed_from_epoch\":0"), "attempt 2 resumed from a checkpoint: {first}");
    }
}

#[test]
fn changed_plan_adds_runs_and_says_so() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "grow", &CONFIGS[..2], "", 2);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let plan = write_plan(dir.path(), "grow", CONFIGS, "", 2);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the plan changed since the last run: 2 run(s) added"), "{err}");
    assert!(err.contains("2 done, 2 to run"), "{err}");
    assert!(
        err.contains("changed config[3]: (none) -> { label = \"A\", regions = [\"THdis\"] }"),
        "the changed entry is named in full: {err}"
    );
    assert!(dir.path().join("results/grow/plans/plan-002.toml").exists());
}

/// Voluntary context switches of the main thread of process `pid` (how often it went to sleep).
fn main_thread_wakeups(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/status"))
        .expect("status of the orchestrator's main thread");
    status
        .lines()
        .find_map(|l| l.strip_prefix("voluntary_ctxt_switches:"))
        .expect("voluntary_ctxt_switches")
        .trim()
        .parse()
        .expect("a count")
}

#[test]
fn waiting_orchestrator_sleeps_until_a_worker_speaks_or_its_silence_deadline() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "sleep", &CONFIGS[..1], "silence_timeout_s = 5", 3);
    let store = dir.path().join("results/sleep");
    let child = tactile_with_fake_worker("hang_once:B1")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.01")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // The worker reports epoch 1, then goes silent.
    wait_until("epoch 1", Duration::from_secs(30), || {
        store.join("runs").exists()
            && run_dirs(&store).first().is_some_and(|r| {
                std::fs::read_to_string(r.join("logs/attempt-1.events.jsonl"))
                    .is_ok_and(|t| t.contains("\"epoch\", \"epoch\": 1"))
            })
    });
    std::thread::sleep(Duration::from_millis(300));
    let before = main_thread_wakeups(child.id());
    std::thread::sleep(Duration::from_secs(2));
    let woke = main_thread_wakeups(child.id()) - before;
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success(), "{}", text(&out));
    assert!(woke <= 2, "the orchestrator woke {woke} times in 2 s of silence (a 5 Hz poll wakes 10 times)");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no output for 5 s"),
        "the silence deadline still ends the attempt: {}",
        text(&out)
    );
    assert_eq!(status_json(&store)["counts"]["done"], 1);
}

#[test]
fn a_missing_worker_program_is_bad_input() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "noworker", &CONFIGS[..1], "", 2);
    let out = crate::util::tactile()
        .env("TACTILE_WORKER", "/nonexistent/worker.py")
        .arg("run")
        .arg(&plan)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2), "a missing file is exit 2: {}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("check the program exists"), "{}", text(&out));
}

#[test]
fn a_worker_that_exits_0_without_a_result_is_explained() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "exit0", &CONFIGS[..1], "", 4);
    let out = tactile_with_fake_worker("exit0:B1").arg("run").arg(&plan).output().expect("run");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("exit code 0 without a result.json: the worker stopped as if done but wrote no result"),
        "{err}"
    );
}

#[test]
fn a_larger_configuration_added_later_does_not_silently_rerun_every_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "grow5", &[("B1", ""), ("A", "\"THdis\"")], "", 2);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    // B2 has five regions: the automatic slot count would go from 1 to 5.
    let plan = write_plan(dir.path(), "grow5", &[("B1", ""), ("A", "\"THdis\""), ("B2", "\"fingertips\"")], "", 2);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("observe 5 tactile slots, but the store's finished runs observe 1")
            && err.contains("`tactile_slots = 5` in [sweep]"),
        "{err}"
    );
    assert_eq!(status_json(&dir.path().join("results/grow5"))["counts"]["done"], 2, "nothing ran");
    // Said deliberately, it goes on.
    let plan = write_plan(
        dir.path(),
        "grow5",
        &[("B1", ""), ("A", "\"THdis\""), ("B2", "\"fingertips\"")],
        "tactile_slots = 5",
        2,
    );
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
fn a_harmless_plan_edit_keeps_the_finished_runs() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "harmless", &CONFIGS[..3], "", 4);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/harmless");
    // When the runs checkpoint, and a label: what they learn is the same.
    let text_ = std::fs::read_to_string(&plan)
        .expect("plan")
        .replace("checkpoint_every = 1", "checkpoint_every = 2")
        .replace("label = \"A\"", "label = \"thumb tip\"");
    std::fs::write(&plan, text_).expect("edit");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run again");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("3 run(s) of this plan differ from earlier runs of the store only in when they checkpoint"),
        "{err}"
    );
    assert!(err.contains("0 run(s) added"), "{err}");
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{} ran again: {err}", r.display());
    }
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 3, "{v}");
    assert!(
        v["runs"].as_array().expect("runs").iter().any(|r| r["label"] == "thumb tip"),
        "the new label is shown: {v}"
    );
    // What they learn changes: new runs.
    let text_ = std::fs::read_to_string(&plan).expect("plan").replace("epochs = 4", "epochs = 5");
    std::fs::write(&plan, text_).expect("edit");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run again");
    assert!(String::from_utf8_lossy(&out.stderr).contains("3 run(s) added"), "{}", text(&out));
}
