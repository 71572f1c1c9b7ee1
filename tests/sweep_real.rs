//! A tiny sweep with the real worker: MuJoCo physics and PPO, a few epochs.

use crate::util::{real_worker_available, run_dirs, status_json, tactile, text};

#[test]
fn tiny_real_sweep_trains_two_configurations() {
    if !real_worker_available() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let plan = dir.path().join("tiny.toml");
    std::fs::write(
        &plan,
        format!(
            "[sweep]\nname = \"tiny\"\nresults_dir = \"{}\"\njobs = 2\n\n[budget]\nepochs = 3\nnum_envs = 4\nhorizon = 8\ncheckpoint_every = 2\n\n[learner]\ndense_units = 64\nlstm_units = 64\n\n[[object]]\nname = \"tennis\"\n\n[[config]]\nlabel = \"B1\"\nregions = []\n\n[[config]]\nlabel = \"B2\"\nregions = [\"fingertips\"]\n",
            dir.path().join("results").display()
        ),
    )
    .expect("plan");
    let out = tactile().arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/tiny");
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 2, "{v}");
    for r in run_dirs(&store) {
        for f in ["spec.json", "result.json", "metrics.jsonl"] {
            assert!(r.join(f).exists(), "{} has {f}", r.display());
        }
        let metrics = std::fs::read_to_string(r.join("metrics.jsonl")).expect("metrics");
        assert_eq!(metrics.lines().count(), 3, "one line per epoch");
        let result: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(r.join("result.json")).expect("result")).expect("json");
        assert_eq!(result["epochs"], 3);
        assert_eq!(result["env_steps"], 3 * 8 * 4);
    }
}
