//! The local backend's GPU share: a plan on `task.device = "cuda"` gives every worker one GPU in
//! `CUDA_VISIBLE_DEVICES` and never more than `sweep.runs_per_gpu` workers per GPU (the fake
//! worker records what it was given), and a cuda plan on a machine without a GPU is refused.

use crate::util::{run_dirs, tactile_with_fake_worker, text, write_plan};

const CONFIGS: &[(&str, &str)] = &[
    ("A", "\"FFdis\""),
    ("B", "\"MFdis\""),
    ("C", "\"RFdis\""),
    ("D", "\"LFdis\""),
    ("E", "\"THdis\""),
    ("F", "\"THpalm\""),
];

/// `(gpu, start, end)` of every attempt of a store's runs.
fn attempts(store: &std::path::Path) -> Vec<(String, f64, f64)> {
    let mut out = Vec::new();
    for d in run_dirs(store) {
        for line in std::fs::read_to_string(d.join("gpu.log")).expect("gpu.log").lines() {
            let f: Vec<&str> = line.split_whitespace().collect();
            out.push((f[0].to_string(), f[1].parse().expect("start"), f[2].parse().expect("end")));
        }
    }
    out
}

#[test]
fn workers_get_one_gpu_each_and_share_it_as_the_plan_says() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "gpus", CONFIGS, "runs_per_gpu = 1\n\n[task]\ndevice = \"cuda\"", 4);
    let out = tactile_with_fake_worker("")
        .arg("run")
        .arg(&plan)
        .args(["--jobs", "4"])
        .env("CUDA_VISIBLE_DEVICES", "3,7")
        .env("EPOCH_S", "0.15")
        .output()
        .expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let a = attempts(&dir.path().join("results/gpus"));
    assert_eq!(a.len(), CONFIGS.len(), "{a:?}");
    assert!(a.iter().all(|(g, _, _)| g == "3" || g == "7"), "every worker was given one of the GPUs: {a:?}");
    assert!(a.iter().any(|(g, _, _)| g == "3") && a.iter().any(|(g, _, _)| g == "7"), "both GPUs were used: {a:?}");
    for (i, x) in a.iter().enumerate() {
        for y in &a[i + 1..] {
            let overlap = x.1 < y.2 && y.1 < x.2;
            assert!(!(overlap && x.0 == y.0), "two workers on GPU {} at once with runs_per_gpu = 1: {x:?} {y:?}", x.0);
        }
    }
}

#[test]
fn a_cuda_plan_is_refused_where_no_gpu_is_given() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = write_plan(dir.path(), "nogpu", &CONFIGS[..1], "\n[task]\ndevice = \"cuda\"", 2);
    let out = tactile_with_fake_worker("").arg("run").arg(&plan).env("CUDA_VISIBLE_DEVICES", "").output().expect("run");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("CUDA_VISIBLE_DEVICES is empty"), "{}", text(&out));
}
