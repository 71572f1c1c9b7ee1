//! Recorded episodes turned into Rerun recordings.
//!
//! A short episode of the real environment is recorded into a run folder (by
//! `python_worker/tests/test_viewer.py`, which uses `tactile.sim.factory` and `tactile.episodes.recording`),
//! `tactile view RUN_DIR --save out.rrd` writes the recording, and Rerun's own CLI checks it
//! (`rerun rrd verify`, `rerun rrd print -v`): the hand bodies, object, target, regions and
//! forces are there, with one sample per step. Skipped, with the reason printed, without the
//! worker environment or without rerun-sdk in it (a failure when `TACTILE_REQUIRE_WORKER=1`).

use crate::util::{
    real_worker_available, root, run_dirs, skipped, tactile, tactile_with_fake_worker, text, write_plan,
};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const STEPS: usize = 20;

fn venv() -> PathBuf {
    std::env::var("TACTILE_VENV").map(PathBuf::from).unwrap_or_else(|_| root().join(".tactile/venv"))
}

/// The worker environment with rerun-sdk (and its `rerun` CLI), or a printed reason to skip.
fn viewer_available() -> bool {
    if !real_worker_available() {
        return false;
    }
    let ok = venv().join("bin/rerun").is_file();
    if !ok {
        assert!(
            std::env::var("TACTILE_REQUIRE_WORKER").as_deref() != Ok("1"),
            "rerun-sdk is missing in {}; run `cargo run -- setup` (python_worker/requirements.txt pins it)",
            venv().display()
        );
        skipped(&format!("rerun-sdk is not installed in {} (run `cargo run -- setup`)", venv().display()));
    }
    ok
}

/// A run folder with one recorded episode of at most `steps` steps (spec.json, scene.xml,
/// metrics.jsonl); the number of steps recorded.
fn make_run(dir: &Path, steps: usize) -> usize {
    let out = Command::new(venv().join("bin/python"))
        .arg(root().join("python_worker/tests/test_viewer.py"))
        .arg(dir)
        .arg(steps.to_string())
        .env("CI", "1")
        .output()
        .expect("python");
    assert!(out.status.success(), "making the run folder failed\n{}", text(&out));
    let made: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&out)));
    let n = made["steps"].as_u64().expect("steps") as usize;
    assert!(n > 0 && n <= steps, "{made}");
    n
}

fn rerun_cli(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(venv().join("bin/rerun"))
        .args(args)
        .env("CI", "1")
        .env_remove("FORCE_RERUN_ANALYTICS")
        .output()
        .expect("rerun")
}

/// `entity@Archetype:component` -> rows over all chunks, from `rerun rrd print -v`.
fn chunk_rows(print: &str) -> HashMap<String, usize> {
    let mut rows = HashMap::new();
    for line in print.lines() {
        let Some(rest) = line.strip_prefix("Chunk(") else { continue };
        let Some(n) =
            rest.split(" with ").nth(1).and_then(|s| s.split(' ').next()).and_then(|s| s.parse::<usize>().ok())
        else {
            continue;
        };
        let Some(cols) = line.split("data columns: [").nth(1).and_then(|s| s.strip_suffix(']')) else { continue };
        for c in cols.split(' ') {
            *rows.entry(c.to_string()).or_insert(0) += n;
        }
    }
    rows
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn save_writes_a_recording_with_the_hand_regions_and_forces_per_step() {
    if !viewer_available() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let run = dir.path().join("run-1");
    let steps = make_run(&run, STEPS);
    let rrd = dir.path().join("out.rrd");
    let out = tactile().arg("view").arg(&run).arg("--save").arg(&rrd).output().expect("view");
    assert!(out.status.success(), "{}", text(&out));
    assert!(rrd.is_file(), "{}", text(&out));

    let verify = rerun_cli(&["rrd".as_ref(), "verify".as_ref(), rrd.as_os_str()]);
    assert!(verify.status.success(), "rerun rrd verify\n{}", text(&verify));
    let print = rerun_cli(&["rrd".as_ref(), "print".as_ref(), "-v".as_ref(), rrd.as_os_str()]);
    assert!(print.status.success(), "rerun rrd print\n{}", text(&print));
    let rows = chunk_rows(&String::from_utf8_lossy(&print.stdout));
    let want_per_step = [
        "/world/hand/palm@Transform3D:translation",
        "/world/hand/ffdistal@Transform3D:quaternion",
        "/world/hand/thdistal@Transform3D:translation",
        "/world/object@Transform3D:translation",
        "/world/target@Transform3D:translation",
        "/world/regions/FFdis@Transform3D:translation",
        "/world/regions/FFdis@Boxes3D:colors",
        "/world/regions/THpalm@Boxes3D:colors",
        "/world/forces/FFdis@Arrows3D:vectors",
        "/world/forces/THdis@Arrows3D:vectors",
        "/plots/force/FFdis@Scalars:scalars",
        "/plots/force/LFpalm@Scalars:scalars",
        "/plots/reward/total@Scalars:scalars",
        "/plots/error/rotation@Scalars:scalars",
    ];
    for col in want_per_step {
        assert_eq!(rows.get(col).copied(), Some(steps), "{col}: expected {steps} rows (one per step); all: {rows:?}");
    }
    let want_once = [
        "/world/hand/palm@Mesh3D:vertex_positions",
        "/world/hand/ffdistal@Mesh3D:triangle_indices",
        "/world/object/shape@Ellipsoids3D:half_sizes",
        "/world/object/com@Points3D:positions",
        "/world/target/shape@Ellipsoids3D:half_sizes",
        "/world/regions/FFdis@Boxes3D:half_sizes",
        "/plots/events/success@Scalars:scalars",
        "/plots/events/drop@Scalars:scalars",
        "/__properties/run@config",
        "/__properties/run@object",
        "/__properties/run@seed",
    ];
    for col in want_once {
        assert_eq!(rows.get(col).copied(), Some(1), "{col}: expected once; all: {rows:?}");
    }
    // Hand bodies with meshes: forearm, wrist, palm, 4 x 4 finger links (knuckle, proximal,
    // middle, distal), the little finger's metacarpal and 5 thumb links.
    let bodies =
        rows.keys().filter(|k| k.starts_with("/world/hand/") && k.ends_with("@Mesh3D:vertex_positions")).count();
    assert_eq!(bodies, 25, "hand bodies with meshes: {rows:?}");
}

#[test]
fn bad_input_says_what_to_do() {
    if !viewer_available() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    // A run without episodes: how to record one.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    std::fs::write(empty.join("spec.json"), "{}").expect("spec");
    let out = tactile().arg("view").arg(&empty).arg("--save").arg(dir.path().join("x.rrd")).output().expect("view");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        stderr(&out).contains("no recorded episodes")
            && stderr(&out).contains("evaluate --run-dir")
            && stderr(&out).contains("--record"),
        "{}",
        text(&out)
    );

    // A damaged episode file: what is wrong and how to get a good one.
    let good = dir.path().join("good");
    make_run(&good, 4);
    let damaged = dir.path().join("damaged");
    std::fs::create_dir_all(damaged.join("episodes")).expect("mkdir");
    std::fs::copy(good.join("spec.json"), damaged.join("spec.json")).expect("copy");
    let ep = std::fs::read_dir(good.join("episodes")).expect("episodes").flatten().next().expect("an episode").path();
    let bytes = std::fs::read(&ep).expect("read");
    std::fs::write(damaged.join("episodes").join(ep.file_name().expect("name")), &bytes[..bytes.len() / 2])
        .expect("write");
    let out = tactile().arg("view").arg(&damaged).arg("--save").arg(dir.path().join("y.rrd")).output().expect("view");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(stderr(&out).contains("damaged") && stderr(&out).contains("--record"), "{}", text(&out));
    assert!(!dir.path().join("y.rrd").exists());

    // No display and no --save: use --save.
    let out =
        tactile().arg("view").arg(&good).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().expect("view");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(stderr(&out).contains("--save FILE.rrd"), "{}", text(&out));

    // Nothing there.
    let out = tactile().arg("view").arg(dir.path().join("nope")).output().expect("view");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn sweep_store_lists_its_runs_and_views_the_chosen_one() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "viewsweep", &[("A", "\"THdis\""), ("B", "\"FFdis\"")], "", 1);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/viewsweep");
    let runs = run_dirs(&store);
    assert_eq!(runs.len(), 2);
    let ids: Vec<String> = runs.iter().map(|r| r.file_name().expect("id").to_string_lossy().into_owned()).collect();

    // No choice: the list on stdout, a hint and exit 2 (needs no Python).
    let out = tactile().arg("view").arg(&store).output().expect("view");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(ids.iter().all(|id| stdout.contains(id.as_str())), "{}", text(&out));
    assert!(stderr(&out).contains("--run RUN_ID"), "{}", text(&out));
    let out = tactile().arg("view").arg(&store).args(["--run", "no-such-run"]).output().expect("view");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));

    if !viewer_available() {
        return;
    }
    let steps = make_run(&runs[0], 6);
    let rrd = dir.path().join("picked.rrd");
    let out =
        tactile().arg("view").arg(&store).args(["--run", &ids[0]]).arg("--save").arg(&rrd).output().expect("view");
    assert!(out.status.success(), "{}", text(&out));
    let print = rerun_cli(&["rrd".as_ref(), "print".as_ref(), "-v".as_ref(), rrd.as_os_str()]);
    let rows = chunk_rows(&String::from_utf8_lossy(&print.stdout));
    assert_eq!(rows.get("/world/hand/ffdistal@Transform3D:translation").copied(), Some(steps), "{rows:?}");

    // Learning curves of the runs that have metrics.
    let curves = dir.path().join("curves.rrd");
    let out = tactile().arg("view").arg(&store).arg("--curves").arg("--save").arg(&curves).output().expect("view");
    assert!(out.status.success(), "{}", text(&out));
    let print = rerun_cli(&["rrd".as_ref(), "print".as_ref(), "-v".as_ref(), curves.as_os_str()]);
    let rows = chunk_rows(&String::from_utf8_lossy(&print.stdout));
    let cs: Vec<_> = rows
        .iter()
        .filter(|(k, _)| k.starts_with("/curves/consecutive_successes/") && k.ends_with("@Scalars:scalars"))
        .collect();
    assert_eq!(cs.len(), 1, "{rows:?}");
    assert_eq!(*cs[0].1, 5, "{rows:?}");
}
