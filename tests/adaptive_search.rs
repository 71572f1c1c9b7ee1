//! An adaptive design carried by `tactile run` round after round with the fake worker
//! (tests/fault_worker.py): later rounds are chosen from the finished runs, kept in the store's
//! `rounds.json`, and a killed or repeated `tactile run` plans the same rounds (a lost or
//! damaged `rounds.json` too).

use crate::util::{completions, run_dirs, status_json, tactile_with_fake_worker, text, wait_until};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// 6 pool regions, 2 per configuration: a first round of 8, then rounds of 3 up to 14.
fn adaptive_plan(dir: &Path) -> PathBuf {
    let plan = format!(
        "[sweep]\nname = \"adaptive\"\nresults_dir = \"{}\"\njobs = 2\nmax_attempts = 2\n\n[budget]\nepochs = 3\nnum_envs = 2\ncheckpoint_every = 1\n\n[[object]]\nname = \"tennis\"\n\n\
         [[design]]\nkind = \"adaptive\"\npool = [\"FFdis\", \"MFdis\", \"RFdis\", \"LFdis\", \"THdis\", \
             \"THpalm\"]\nk = 2\ntop = 2\ninitial = 8\nbatch = 3\nbudget = 14\nconfidence = 0.95\n",
        dir.join("results").display()
    );
    let path = dir.join("adaptive.toml");
    std::fs::write(&path, plan).expect("write plan");
    path
}

fn rounds(store: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(store.join("rounds.json")).expect("rounds.json");
    serde_json::from_str::<serde_json::Value>(&text).expect("json")["rounds"].clone()
}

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
fn adaptive_rounds_are_chosen_run_and_resumed_the_same_way() {
    // Uninterrupted.
    let reference = tempfile::tempdir().expect("tmp");
    let plan = adaptive_plan(reference.path());
    let store = reference.path().join("results/adaptive");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("EPOCH_S", "0.01").output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        err.contains("tactile: adaptive round 2 (from 8 scored runs): 3 configurations: P(best 2 = "),
        "a second round is chosen and said: {err}"
    );
    assert!(err.contains("adaptive search after round"), "and why it stopped: {err}");
    assert!(!err.contains("the plan changed"), "a round is not a plan change: {err}");
    let chosen = rounds(&store);
    let later: usize =
        chosen.as_array().expect("rounds").iter().map(|r| r["configs"].as_array().expect("configs").len()).sum();
    assert!(later >= 3, "{chosen}");
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 8 + later as u64, "every round's runs are done: {v}");
    assert!(8 + later <= 14, "the budget of 14 configurations holds: {chosen}");
    let mut configs: Vec<String> = v["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .map(|r| r["config_id"].as_str().expect("config").to_string())
        .collect();
    configs.sort();
    configs.dedup();
    assert_eq!(configs.len(), 8 + later, "the rounds hold new configurations only");

    // Again: nothing runs, no new round, the same rounds.
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("again");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err.contains(&format!("{} done, 0 to run", 8 + later)), "{err}");
    assert!(!err.contains("adaptive round"), "no round chosen again: {err}");
    assert_eq!(rounds(&store), chosen);

    // Killed (kill -9) while a later round runs, then resumed: the same rounds and results.
    let dir = tempfile::tempdir().expect("tmp");
    let plan2 = adaptive_plan(dir.path());
    let store2 = dir.path().join("results/adaptive");
    let mut child = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan2)
        .env("EPOCH_S", "0.3")
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    wait_until("a second round", Duration::from_secs(120), || store2.join("rounds.json").exists());
    std::thread::sleep(Duration::from_millis(400));
    child.kill().expect("kill -9");
    child.wait().expect("reap");
    let killed = rounds(&store2);
    assert!(status_json(&store2)["counts"]["done"].as_u64().unwrap_or(0) < (8 + later) as u64, "killed before the end");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan2).env("EPOCH_S", "0.01").output().expect("resume");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err.contains("later round(s) of"), "the kept rounds are restored: {err}");
    assert_eq!(
        rounds(&store2).as_array().expect("rounds")[..killed.as_array().expect("rounds").len()],
        killed.as_array().expect("rounds")[..],
        "kept rounds unchanged"
    );
    assert_eq!(rounds(&store2), chosen, "the same rounds as the uninterrupted search");
    assert_eq!(scores(&store2), scores(&store), "the same runs and results");
    for r in run_dirs(&store2) {
        assert_eq!(completions(&r), 1, "{} finished exactly once", r.display());
    }

    // rounds.json damaged: set aside, and the rounds chosen again the same way.
    std::fs::write(store2.join("rounds.json"), "{\"version\": 1, \"rou").expect("tear");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan2).output().expect("damaged");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("set aside as"), "{}", text(&out));
    assert!(store2.join("rounds.json.damaged").exists());
    assert_eq!(rounds(&store2), chosen, "{}", text(&out));

    // rounds.json lost: chosen again from the finished runs, the same way, nothing run again.
    std::fs::remove_file(store2.join("rounds.json")).expect("remove");
    let out = tactile_with_fake_worker("").arg("run").arg(&plan2).output().expect("replay");
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(rounds(&store2), chosen, "{}", text(&out));
    for r in run_dirs(&store2) {
        assert_eq!(completions(&r), 1, "{} finished exactly once", r.display());
    }
}

#[test]
fn a_run_without_a_curve_is_scored_by_its_workers_score_of_the_same_kind() {
    // Every run writes its curve but one, whose result.json holds the worker's `tail` score: the
    // report's default score, so the adaptive model counts it as the report does.
    let dir = tempfile::tempdir().expect("tmp");
    let plan = adaptive_plan(dir.path());
    let out = tactile_with_fake_worker("no_metrics:MFdis+RFdis")
        .arg("run")
        .arg(&plan)
        .env("EPOCH_S", "0.01")
        .env("METRICS", "1")
        .output()
        .expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err.contains("tactile: adaptive round 2 (from 8 scored runs)"), "all 8 first-round runs are scored: {err}");
    let store = dir.path().join("results/adaptive");
    let missing = run_dirs(&store).into_iter().filter(|d| !d.join("metrics.jsonl").exists()).count();
    assert_eq!(missing, 1, "exactly one run has no curve");
}
