//! A tiny sweep with the real worker: MuJoCo physics and PPO, a few epochs.

use crate::util::{real_worker_available, run_dirs, status_json, tactile, text};
use std::collections::BTreeMap;
use std::path::Path;

/// Read an episode with the Rust `mcap` crate (not the Python writer): messages per topic,
/// metadata record names, chunk compressions.
fn read_episode(path: &Path) -> (BTreeMap<String, usize>, Vec<String>, Vec<String>) {
    let buf = std::fs::read(path).expect("read mcap");
    let mut counts = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).expect("mcap") {
        let m = m.expect("message");
        assert_eq!(m.channel.message_encoding, "protobuf", "{}", m.channel.topic);
        assert_eq!(m.channel.schema.as_ref().expect("schema").encoding, "protobuf");
        *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
    }
    let mut metadata = Vec::new();
    for r in mcap::read::LinearReader::new(&buf).expect("mcap") {
        if let mcap::records::Record::Metadata(md) = r.expect("record") {
            metadata.push(md.name);
        }
    }
    let summary = mcap::Summary::read(&buf).expect("summary").expect("has a summary");
    let compressions = summary.chunk_indexes.iter().map(|c| c.compression.clone()).collect();
    (counts, metadata, compressions)
}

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
            "[sweep]\nname = \"tiny\"\nresults_dir = \"{}\"\njobs = 2\n\n[budget]\nepochs = 3\nnum_envs = 4\nhorizon \
                = 8\ncheckpoint_every = 2\n\n[learner]\ndense_units = 64\nlstm_units = 64\n\n[[object]]\nname = \"tennis\"\n\n[[config]]\nlabel = \"B1\"\nregions = []\n\n[[config]]\nlabel = \"B2\"\nregions = [\"fingertips\"]\n",
            dir.path().join("results").display()
        ),
    )
    .expect("plan");
    let out = tactile().arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/tiny");
    let v = status_json(&store);
    assert_eq!(v["counts"]["done"], 2, "{v}");
    // The closing table says what one seed per configuration cannot do.
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("2 rows rest on one seed each: one seed cannot rank configurations"), "{stdout}");
    // The table and the closing lines fit a 100-column terminal.
    let stderr = String::from_utf8_lossy(&out.stderr);
    let summary = stderr.split("summary:").nth(1).expect("a summary");
    for line in stdout.lines().chain(summary.lines()) {
        assert!(line.chars().count() <= 100, "{} columns: {line}", line.chars().count());
    }
    for r in run_dirs(&store) {
        for f in ["spec.json", "result.json", "metrics.jsonl"] {
            assert!(r.join(f).exists(), "{} has {f}", r.display());
        }
        let metrics = std::fs::read_to_string(r.join("metrics.jsonl")).expect("metrics");
        assert_eq!(metrics.lines().count(), 3, "one line per epoch");
        // TensorBoard event files beside them, one folder per run named by label, object and seed.
        let tb: Vec<_> =
            std::fs::read_dir(r.join("tensorboard")).expect("tensorboard/").flatten().map(|e| e.path()).collect();
        assert_eq!(tb.len(), 1, "{tb:?}");
        let name = tb[0].file_name().expect("name").to_string_lossy().into_owned();
        assert!(name.ends_with("_tennis_s0") && (name.starts_with("B1") || name.starts_with("B2")), "{name}");
        assert!(
            std::fs::read_dir(&tb[0])
                .expect("events")
                .flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents.")),
            "{}",
            tb[0].display()
        );
        let result: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(r.join("result.json")).expect("result")).expect("json");
        assert_eq!(result["epochs"], 3);
        assert_eq!(result["env_steps"], 3 * 8 * 4);
        // The evaluation episode at the end, read back by another MCAP implementation.
        let episodes: Vec<_> = std::fs::read_dir(r.join("episodes"))
            .expect("episodes/")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
            .collect();
        assert_eq!(episodes.len(), 1, "{}", r.display());
        let (counts, metadata, compressions) = read_episode(&episodes[0]);
        let steps = counts["/episode/step"];
        assert!(steps > 0);
        for topic in ["/tf", "/object/pose", "/target/pose"] {
            assert_eq!(counts[topic], steps, "one {topic} message per control step");
        }
        assert!(metadata.contains(&"tactile.run".to_string()), "{metadata:?}");
        assert!(!compressions.is_empty() && compressions.iter().all(|c| c == "zstd"), "{compressions:?}");
    }
}

#[test]
fn kill_9_of_tactile_leaves_the_real_worker_checkpointing_its_last_epoch() {
    if !real_worker_available() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let plan = dir.path().join("k9.toml");
    std::fs::write(
        &plan,
        format!(
            "[sweep]\nname = \"k9\"\nresults_dir = \"{}\"\njobs = 1\n\n[budget]\nepochs = 40\nnum_envs = 4\nhorizon = \
                8\ncheckpoint_every = 40\neval_episodes = 0\n\n[learner]\ndense_units = 32\nlstm_units = 32\n\n[[object]]\nname = \"tennis\"\n\n[[config]]\nlabel = \"B1\"\nregions = []\n",
            dir.path().join("results").display()
        ),
    )
    .expect("plan");
    let mut child = tactile()
        .arg("run")
        .arg(&plan)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let store = dir.path().join("results/k9");
    let lines = |r: &Path| std::fs::read_to_string(r.join("metrics.jsonl")).map_or(0, |t| t.lines().count());
    crate::util::wait_until("two epochs", std::time::Duration::from_secs(180), || {
        store.join("runs").is_dir() && run_dirs(&store).first().is_some_and(|r| lines(r) >= 2)
    });
    // Between two checkpoints (the next is at epoch 40): the orchestrator dies without a word.
    assert!(std::process::Command::new("kill").args(["-9", &child.id().to_string()]).status().expect("kill").success());
    child.wait().expect("reap");
    let run = run_dirs(&store).remove(0);
    crate::util::wait_until("the worker's checkpoint", std::time::Duration::from_secs(120), || {
        !crate::util::checkpoints(&run).is_empty()
    });
    let saved = crate::util::checkpoints(&run);
    let stderr = std::fs::read_to_string(run.join("logs/attempt-1.stderr")).expect("stderr");
    assert!(!stderr.contains("Traceback"), "no crash: {stderr}");
    assert!(stderr.contains("received SIGTERM") || stderr.contains("end of stdout is closed"), "{stderr}");
    let name =
        saved.last().and_then(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).expect("a checkpoint");
    let epoch: u64 = name.trim_start_matches("epoch-").trim_end_matches(".pt").parse().expect("epoch");
    assert!((2..40).contains(&epoch), "the last finished epoch, not a scheduled checkpoint: {name}");
    let out = tactile().arg("run").arg(&plan).output().expect("resume");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains(&format!("after epoch {epoch}")), "{}", text(&out));
}

#[test]
fn doctor_checks_what_the_report_needs_and_says_where_its_time_goes() {
    if !real_worker_available() {
        return;
    }
    let out = tactile().arg("doctor").output().expect("doctor");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("start the worker's Python three times"), "{stdout}");
    assert!(stdout.contains("(started and imported in ") && stdout.contains("(the GPU check took "), "{stdout}");
    // CI installs a font and OSMesa, as the README's test command asks.
    assert!(stdout.contains("report figures   a font for the PNG figures' text is installed"), "{}", text(&out));
    assert!(stdout.contains("report hand      MuJoCo renders offscreen (MUJOCO_GL="), "{}", text(&out));
    // Without an offscreen context the report leaves the hand out; the doctor says so and how to fix it.
    let out = tactile().arg("doctor").env("MUJOCO_GL", "no-such-backend").output().expect("doctor");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("report hand      WARNING: MuJoCo cannot render offscreen (MUJOCO_GL=no-such-backend)")
            && stdout.contains("apt-get install libosmesa6"),
        "{stdout}"
    );
}
