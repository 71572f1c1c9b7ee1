//! The run folders are the truth: a store whose index is lost or unreadable is rebuilt from them
//! and runs nothing twice (after a finished sweep, and mid-sweep with the orchestrator killed);
//! a torn `result.json` or checkpoint is reported with its path and its run resumes; a full disk
//! is a clear error that loses nothing; `tactile status --verify` lists what is wrong.

use crate::util::{
    checkpoints, completions, copy_tree, fill_disk, run_dirs, small_tmpfs, status_json, tactile,
    tactile_with_fake_worker, text, wait_until, write_plan,
};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

const CONFIGS: &[(&str, &str)] = &[
    ("B1", ""),
    ("B2", "\"fingertips\""),
    ("A", "\"THdis\""),
    ("B", "\"MFpalm\""),
    ("C", "\"FFdis\""),
    ("D", "\"RFdis\""),
];

/// What `tactile status --json` says of every run, in id order (fields a rebuilt index must
/// give back as they were).
fn runs(store: &Path) -> Vec<serde_json::Value> {
    let v = status_json(store);
    let mut out: Vec<serde_json::Value> = v["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .map(|r| {
            let keep = [
                "run_id",
                "label",
                "status",
                "in_plan",
                "attempts",
                "failed_attempts",
                "epochs_done",
                "env_steps",
                "consecutive_successes",
                "score",
                "wall_s",
            ];
            keep.iter().map(|k| (k.to_string(), r[*k].clone())).collect::<serde_json::Map<_, _>>().into()
        })
        .collect();
    out.sort_by(|a, b| a["run_id"].as_str().cmp(&b["run_id"].as_str()));
    out
}

fn scores(store: &Path) -> Vec<(String, serde_json::Value)> {
    runs(store).into_iter().map(|r| (r["run_id"].as_str().expect("id").to_string(), r["score"].clone())).collect()
}

fn remove_index(store: &Path) {
    for name in ["index.sqlite", "index.sqlite-wal", "index.sqlite-shm"] {
        let _ = std::fs::remove_file(store.join(name));
    }
}

fn run(plan: &Path, epoch_s: &str) -> Output {
    tactile_with_fake_worker("").arg("run").arg(plan).env("EPOCH_S", epoch_s).output().expect("run")
}

fn verify(store: &Path) -> Output {
    tactile().args(["status", "--verify"]).arg(store).output().expect("verify")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run folder of the run labelled `label`.
fn folder(store: &Path, label: &str) -> PathBuf {
    let v = status_json(store);
    let r = v["runs"].as_array().expect("runs").iter().find(|r| r["label"] == label).expect("label").clone();
    store.join("runs").join(r["run_id"].as_str().expect("id"))
}

/// Keep the first half of a file: a write torn by a crash or a full disk.
fn tear(path: &Path) {
    let bytes = std::fs::read(path).expect("read");
    std::fs::write(path, &bytes[..bytes.len() / 2]).expect("tear");
}

#[test]
fn index_removed_after_a_finished_sweep_is_rebuilt_and_nothing_runs_again() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "lost", CONFIGS, "", 3);
    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/lost");
    let before = runs(&store);

    remove_index(&store);
    let out = tactile().arg("status").arg(&store).output().expect("status");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        stderr(&out).contains("index.sqlite is missing; `tactile run` on the sweep's plan rebuilds it"),
        "{}",
        text(&out)
    );
    let out = verify(&store);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("the index is missing"), "{}", text(&out));

    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    let err = stderr(&out);
    assert!(err.contains("index.sqlite is missing: rebuilding it from the 6 run folder(s)"), "{err}");
    assert!(err.contains("rebuilt index.sqlite from the run folders: 6 run(s) (6 done, 0 failed, 0 to run)"), "{err}");
    assert_eq!(err.matches(": done (its result.json, score").count(), 6, "one decision per run: {err}");
    assert!(err.contains("6 runs: 6 done, 0 to run"), "{err}");
    assert!(!err.contains("the plan changed"), "the plan revision came back from plans/: {err}");
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{} finished once", r.display());
    }
    assert_eq!(runs(&store), before, "the rebuilt index says what the lost one said");

    // An unreadable index (not a database at all) is set aside and rebuilt the same way.
    remove_index(&store);
    std::fs::write(store.join("index.sqlite"), "this is a torn line, not a database\n").expect("garbage");
    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    assert!(stderr(&out).contains("is unreadable (file is not a database): set aside as"), "{}", text(&out));
    assert!(store.join("index.sqlite.damaged").exists());
    assert_eq!(runs(&store), before);
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1);
    }
    let out = verify(&store);
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("the store is sound"), "{}", text(&out));
}

#[test]
fn index_removed_mid_sweep_and_the_orchestrator_killed_then_every_run_finishes_exactly_once() {
    let configs = &CONFIGS[..4];
    let reference = tempfile::tempdir().expect("tmp");
    let plan = write_plan(reference.path(), "midway", configs, "", 8);
    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));

    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "midway", configs, "", 8);
    let store = dir.path().join("results/midway");
    let mut child = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.1")
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let finished = |s: &Path| run_dirs(s).iter().filter(|r| r.join("result.json").exists()).count();
    wait_until("a finished run", Duration::from_secs(60), || store.join("runs").exists() && finished(&store) >= 1);
    remove_index(&store);
    // The orchestrator goes on a little on the deleted file (starting another run), then dies.
    std::thread::sleep(Duration::from_millis(400));
    child.kill().expect("kill -9");
    child.wait().expect("reap");
    assert!(finished(&store) < 4, "killed before the end");

    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    assert!(stderr(&out).contains("index.sqlite is missing: rebuilding it from the 4 run folder(s)"), "{}", text(&out));
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{} finished exactly once\n{}", r.display(), text(&out));
    }
    assert_eq!(
        scores(&store),
        scores(&reference.path().join("results/midway")),
        "same results as the uninterrupted sweep"
    );
    let out = verify(&store);
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
fn torn_result_json_is_reported_and_its_run_resumes_from_its_checkpoint() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "torn", &CONFIGS[..4], "", 3);
    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/torn");
    let before = scores(&store);
    let a = folder(&store, "A");
    let result = a.join("result.json");
    tear(&result);

    let out = verify(&store);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(listed.contains(&format!("problem: {}: damaged (EOF while parsing", result.display())), "{listed}");
    assert!(listed.contains("sets it aside and resumes the run from its checkpoint"), "{listed}");

    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "20"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        stderr(&out).contains(&format!("tactile: warning: {} is damaged (EOF while parsing", result.display())),
        "{}",
        text(&out)
    );
    assert!(
        stderr(&out).contains("3 of 4 runs used (1 missing)"),
        "left out as unfinished, not trusted: {}",
        text(&out)
    );

    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    assert!(stderr(&out).contains(&format!("{} is damaged (EOF while parsing", result.display())), "{}", text(&out));
    assert!(
        stderr(&out).contains("the run is unfinished: it resumes from its checkpoint at epoch 3"),
        "{}",
        text(&out)
    );
    assert!(stderr(&out).contains("4 runs: 3 done, 1 to run"), "{}", text(&out));
    assert!(a.join("result.json.damaged").exists(), "the torn file is kept");
    for r in run_dirs(&store) {
        // The torn run's worker wrote its result a second time (from its last checkpoint).
        assert_eq!(completions(&r), if r == a { 2 } else { 1 }, "{}", r.display());
    }
    assert_eq!(scores(&store), before);
    let events = std::fs::read_to_string(a.join("logs/attempt-2.events.jsonl")).expect("events");
    assert!(events.contains("\"resumed_from_epoch\": 3"), "resumed, not trained again: {events}");
    let out = verify(&store);
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
fn torn_checkpoint_is_set_aside_and_the_run_resumes_from_the_one_before() {
    let reference = tempfile::tempdir().expect("tmp");
    let plan = write_plan(reference.path(), "ckpt", &CONFIGS[..2], "", 30);
    let out = run(&plan, "0.002");
    assert!(out.status.success(), "{}", text(&out));

    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "ckpt", &CONFIGS[..2], "", 30);
    let store = dir.path().join("results/ckpt");
    let child = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.05")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_until("two checkpoints of each run", Duration::from_secs(30), || {
        store.join("runs").exists()
            && run_dirs(&store).len() == 2
            && run_dirs(&store).iter().all(|r| checkpoints(r).len() == 2)
    });
    assert!(
        std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill").success()
    );
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(130), "{}", text(&out));

    let b1 = folder(&store, "B1");
    let kept = checkpoints(&b1);
    let (older, newest) = (kept[0].clone(), kept[1].clone());
    let epoch =
        |p: &Path| p.file_name().and_then(|n| n.to_str()).and_then(|n| n[6..11].parse::<u64>().ok()).expect("epoch");
    tear(&newest);
    let out = verify(&store);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout)
            .contains(&format!("problem: {}: damaged (no end-of-archive record", newest.display())),
        "{}",
        text(&out)
    );

    let out = run(&plan, "0.002");
    assert!(out.status.success(), "{}", text(&out));
    let err = stderr(&out);
    assert!(
        err.contains(&format!("{} is damaged (no end-of-archive record", newest.display()))
            && err.contains("resumes from the checkpoint before it"),
        "{err}"
    );
    let events = std::fs::read_to_string(b1.join("logs/attempt-2.events.jsonl")).expect("events");
    assert!(
        events.contains(&format!("\"resumed_from_epoch\": {}", epoch(&older))),
        "resumed from epoch {}: {events}",
        epoch(&older)
    );
    assert!(
        newest.with_file_name(format!("{}.damaged", newest.file_name().expect("name").to_string_lossy())).exists(),
        "kept aside"
    );
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1);
    }
    assert_eq!(
        scores(&store),
        scores(&reference.path().join("results/ckpt")),
        "same results as the uninterrupted sweep"
    );

    // A torn checkpoint of a finished run: reported, and the run stays done.
    let last = checkpoints(&b1).pop().expect("a checkpoint");
    tear(&last);
    let out = verify(&store);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("nothing needs it: the run is finished"), "{}", text(&out));
    let out = run(&plan, "0.002");
    assert!(out.status.success() && stderr(&out).contains("2 runs: 2 done, 0 to run"), "{}", text(&out));
    assert_eq!(completions(&b1), 1);
}

/// `tactile run` stopped on the full disk with an error that says so and what to do, and left
/// the finished results and the index as they were.
fn assert_stopped_by_the_full_disk(out: &Output, store: &Path, results: &[String]) {
    assert_eq!(out.status.code(), Some(1), "{}", text(out));
    let err = stderr(out);
    assert!(err.contains("free some space and run the same command again (finished runs are kept)"), "{err}");
    assert!(
        !err.contains("rebuilding") && !store.join("index.sqlite.damaged").exists(),
        "a full disk is not a damaged index: {err}"
    );
    let now: Vec<String> = run_dirs(store)
        .iter()
        .filter(|r| r.join("result.json").exists())
        .map(|r| std::fs::read_to_string(r.join("result.json")).expect("result"))
        .collect();
    assert_eq!(now, results, "finished results untouched");
}

#[test]
fn full_disk_is_a_clear_error_that_loses_no_finished_run() {
    let Some(disk) = small_tmpfs("full_disk_is_a_clear_error_that_loses_no_finished_run", "16m") else { return };
    // The same sweep grown by two runs (written first: both plans are `full.toml` to write_plan).
    let grown = disk.path().join("grown.toml");
    std::fs::rename(write_plan(disk.path(), "full", &CONFIGS[..4], "", 3), &grown).expect("grown plan");
    let plan = write_plan(disk.path(), "full", &CONFIGS[..2], "", 3);
    let out = run(&plan, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    let store = disk.path().join("results/full");
    // A look with `tactile status` leaves the index's write-ahead log and shared memory behind.
    let before = runs(&store);
    let results: Vec<String> =
        run_dirs(&store).iter().map(|r| std::fs::read_to_string(r.join("result.json")).expect("result")).collect();

    // Full while the index's files are all there: the first write fails.
    let filler = fill_disk(disk.path());
    let out = run(&grown, "0.01");
    assert!(
        stderr(&out).contains("No space left on device") || stderr(&out).contains("database or disk is full"),
        "{}",
        text(&out)
    );
    assert_stopped_by_the_full_disk(&out, &store, &results);
    assert_eq!(runs(&store), before, "the index is as it was");
    std::fs::remove_file(&filler).expect("free space");

    // Full after the last orchestrator closed the index (SQLite removed its shared memory then):
    // opening it fails, with only "disk I/O error" from SQLite.
    let out = run(&plan, "0.01");
    assert!(out.status.success() && !store.join("index.sqlite-shm").exists(), "{}", text(&out));
    let filler = fill_disk(disk.path());
    let out = run(&grown, "0.01");
    assert!(stderr(&out).contains("index.sqlite: disk I/O error: the disk is full"), "{}", text(&out));
    assert_stopped_by_the_full_disk(&out, &store, &results);
    let out = tactile().arg("status").arg(&store).output().expect("status");
    assert!(!out.status.success() && stderr(&out).contains("the disk is full; free some space"), "{}", text(&out));
    std::fs::remove_file(&filler).expect("free space");

    let out = run(&grown, "0.01");
    assert!(out.status.success(), "{}", text(&out));
    assert!(stderr(&out).contains("4 runs: 2 done, 2 to run"), "{}", text(&out));
    for r in run_dirs(&store) {
        assert_eq!(completions(&r), 1, "{}", r.display());
    }
    let out = verify(&store);
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
fn a_spec_edited_after_the_run_was_made_is_damage_and_the_plans_run_trains_again() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "edited", &CONFIGS[..2], "", 6);
    let store = dir.path().join("results/edited");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    // Someone shortens one run's training by hand: epochs 6 -> 2, the id left as it was.
    let run = run_dirs(&store).into_iter().next().expect("a run");
    let mut spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("spec.json")).expect("spec")).expect("json");
    spec["budget"]["epochs"] = 2.into();
    std::fs::write(run.join("spec.json"), serde_json::to_string_pretty(&spec).expect("json")).expect("write");

    let verify = tactile().args(["status", "--verify"]).arg(&store).output().expect("verify");
    assert_ne!(verify.status.code(), Some(0), "the store is not sound: {}", text(&verify));
    assert!(text(&verify).contains("does not hash to its run_id"), "{}", text(&verify));
    let rep = tactile().args(["report", "--no-mujoco", "--bootstrap", "20"]).arg(&store).output().expect("report");
    assert!(rep.status.success(), "{}", text(&rep));
    assert!(
        String::from_utf8_lossy(&rep.stderr).contains("does not hash to its run_id"),
        "the report names the damage: {}",
        text(&rep)
    );

    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run again");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("set aside")
            && err.contains("wrote the plan's spec of the run again")
            && err.contains("trains again from the start"),
        "{err}"
    );
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("spec.json")).expect("spec")).expect("json");
    assert_eq!(spec["budget"]["epochs"], 6, "the plan's spec is back");
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("result.json")).expect("result")).expect("json");
    assert_eq!(result["epochs"], 6);
    assert_eq!(completions(&run), 2, "trained again under the plan's spec");
    assert!(run.join("spec.json.damaged").exists() && run.join("result.json.damaged").exists(), "nothing is deleted");
    let verify = tactile().args(["status", "--verify"]).arg(&store).output().expect("verify");
    assert_eq!(verify.status.code(), Some(0), "{}", text(&verify));
}

#[test]
fn a_lost_index_and_a_lost_spec_keep_a_finished_run_finished_and_no_log_is_overwritten() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "nospec", &CONFIGS[..3], "", 4);
    let store = dir.path().join("results/nospec");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let dirs = run_dirs(&store);
    // Index gone; one run's spec gone, another's torn.
    std::fs::remove_file(store.join("index.sqlite")).expect("rm index");
    std::fs::remove_file(dirs[0].join("spec.json")).expect("rm spec");
    std::fs::write(dirs[1].join("spec.json"), "{\"schema_version\": 2, \"run_").expect("tear spec");
    // The third has neither its spec nor its result any more: it must run again, as attempt 2.
    std::fs::remove_file(store.join("index.sqlite-wal")).ok();
    std::fs::remove_file(dirs[2].join("spec.json")).expect("rm spec");
    std::fs::remove_file(dirs[2].join("result.json")).expect("rm result");
    std::fs::remove_dir_all(dirs[2].join("checkpoints")).expect("rm checkpoints");
    let first_log = std::fs::read_to_string(dirs[2].join("logs/attempt-1.events.jsonl")).expect("log");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run again");
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(completions(&dirs[0]), 1, "a finished run with a lost spec is not relaunched: {}", text(&out));
    assert_eq!(completions(&dirs[1]), 1, "nor one with a torn spec: {}", text(&out));
    assert_eq!(completions(&dirs[2]), 2);
    assert_eq!(
        std::fs::read_to_string(dirs[2].join("logs/attempt-1.events.jsonl")).expect("log"),
        first_log,
        "attempt 1's log is kept"
    );
    assert!(dirs[2].join("logs/attempt-2.events.jsonl").exists(), "the new attempt is number 2");
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 3, "{v}");
}

#[test]
fn a_run_that_gave_up_stays_failed_when_the_index_is_rebuilt() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "gaveup", &CONFIGS[..2], "", 4);
    let store = dir.path().join("results/gaveup");
    let out = tactile_with_fake_worker("crash:B2").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let b2 = run_dirs(&store)
        .into_iter()
        .find(|d| d.file_name().is_some_and(|n| n.to_string_lossy().starts_with("t11111")))
        .expect("B2's folder");
    assert!(b2.join("logs/attempt-2.stderr").exists() && !b2.join("logs/attempt-3.stderr").exists());
    std::fs::remove_file(store.join("index.sqlite")).expect("rm index");
    let out =
        tactile_with_fake_worker("crash:B2").arg("run").arg(&plan).env("EPOCH_S", "0.0").output().expect("run again");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("failed: it gave up after attempt 2"), "{err}");
    assert!(!b2.join("logs/attempt-3.stderr").exists(), "not retried: {err}");
    let v = status_json(&store);
    assert_eq!(v["counts"]["failed"], 1, "{v}");
    let out = tactile_with_fake_worker("")
        .args(["run", "--retry-failed"])
        .arg(&plan)
        .env("EPOCH_S", "0.0")
        .output()
        .expect("retry");
    assert!(out.status.success(), "{}", text(&out));
    assert!(b2.join("logs/attempt-3.stderr").exists(), "--retry-failed tries it again");
    assert_eq!(status_json(&store)["counts"]["done"], 2);
}

#[test]
fn a_store_on_a_read_only_mount_can_be_read() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "ro", &CONFIGS[..2], "", 4);
    let out = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.0")
        .env("METRICS", "1")
        .output()
        .expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let Some(mount) = small_tmpfs("a_store_on_a_read_only_mount_can_be_read", "64m") else { return };
    let store = mount.path().join("ro");
    copy_tree(&dir.path().join("results/ro"), &store);
    let remount =
        std::process::Command::new("mount").args(["-o", "remount,ro"]).arg(mount.path()).status().expect("mount");
    assert!(remount.success(), "remount read-only");
    assert!(std::fs::write(store.join("probe"), "x").is_err(), "the mount is read-only");

    let status = tactile().args(["status", "--json"]).arg(&store).output().expect("status");
    assert!(status.status.success(), "{}", text(&status));
    let v: serde_json::Value = serde_json::from_slice(&status.stdout).expect("json");
    assert_eq!(v["counts"]["done"], 2, "{v}");
    let verify = tactile().args(["status", "--verify"]).arg(&store).output().expect("verify");
    assert_eq!(verify.status.code(), Some(0), "a healthy index on a read-only mount is not damaged: {}", text(&verify));
    assert!(
        text(&verify).contains("cannot be written here"),
        "--verify tells a read-only store from a damaged one: {}",
        text(&verify)
    );
    let elsewhere = dir.path().join("rep");
    let rep = tactile()
        .args(["report", "--no-mujoco", "--bootstrap", "20", "--out"])
        .arg(&elsewhere)
        .arg(&store)
        .output()
        .expect("report");
    assert!(rep.status.success(), "{}", text(&rep));
    assert!(elsewhere.join("index.html").exists());
}

#[test]
fn a_torn_last_metrics_line_is_one_rule_for_verify_and_report() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "tornline", &CONFIGS[..2], "", 4);
    let store = dir.path().join("results/tornline");
    let out = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.0")
        .env("METRICS", "1")
        .output()
        .expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let run = run_dirs(&store).into_iter().next().expect("a run");
    let mut metrics = std::fs::read_to_string(run.join("metrics.jsonl")).expect("metrics");
    metrics.push_str("{\"epoch\": 5, \"consec");
    std::fs::write(run.join("metrics.jsonl"), metrics).expect("tear");
    let verify = tactile().args(["status", "--verify"]).arg(&store).output().expect("verify");
    assert_eq!(verify.status.code(), Some(0), "a torn last line is no damage: {}", text(&verify));
    assert!(text(&verify).contains("its last line (5) is torn"), "but it is said: {}", text(&verify));
    let rep = tactile().args(["report", "--no-mujoco", "--bootstrap", "20"]).arg(&store).output().expect("report");
    assert!(rep.status.success(), "{}", text(&rep));
    assert!(
        String::from_utf8_lossy(&rep.stderr).contains("the last line (5) of metrics.jsonl is torn"),
        "the report says the same: {}",
        text(&rep)
    );
    // A torn line that is not the last is damage for both.
    let mut broken = std::fs::read_to_string(run.join("metrics.jsonl")).expect("metrics");
    broken = broken.replacen("{\"epoch\":", "{\"epo", 1);
    std::fs::write(run.join("metrics.jsonl"), broken).expect("break");
    let verify = tactile().args(["status", "--verify"]).arg(&store).output().expect("verify");
    assert_ne!(verify.status.code(), Some(0), "{}", text(&verify));
}
