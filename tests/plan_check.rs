//! `tactile plan check`: located errors for broken plans, and the expansion of good ones.

use crate::util::{tactile, text};

const GOOD: &str = r#"[sweep]
name = "check"
seeds = [0, 1]

[budget]
epochs = 10
num_envs = 8

[[object]]
name = "tennis"

[[object]]
name = "golf"
mass = 0.05

[[design]]
kind = "baselines"

[[config]]
regions = ["THdis", "MFpalm", "palm"]
"#;

fn check(text_: &str) -> std::process::Output {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("plan.toml");
    std::fs::write(&p, text_).expect("write");
    tactile().args(["plan", "check"]).arg(&p).output().expect("run")
}

#[test]
fn good_plan_expands_with_counts_and_estimates() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("plan.toml");
    std::fs::write(&p, GOOD).expect("write");
    let out = tactile().args(["plan", "check", "--json"]).arg(&p).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["counts"]["runs"], 12, "3 configs x 2 objects x 2 seeds");
    assert_eq!(v["tactile_slots"], 6, "the largest configuration: THdis + 5 palm regions");
    assert_eq!(v["env_steps_per_run"], 10 * 16 * 8);
    let runs = v["runs"].as_array().expect("runs");
    assert_eq!(runs[0]["label"], "B1", "baselines run first");
    assert_eq!(runs[1]["label"], "B2");
    assert_eq!(runs[6]["seed"], 1, "seed by seed");
    assert!(v["core_hours"].as_f64().expect("f64") > 0.0);
    // Coverage of the two configurations with touch (B2 and THdis+MFpalm+palm): THdis is in both.
    assert_eq!(v["coverage"]["configs"], 2);
    let thdis = v["coverage"]["regions"]
        .as_array()
        .expect("regions")
        .iter()
        .find(|r| r["region"] == "THdis")
        .expect("THdis")
        .clone();
    assert_eq!(thdis["count"], 2);
    assert_eq!(thdis["partners"], 4 + 5, "the other fingertips and the five palm regions");
    // Human output says the same.
    let out = tactile().args(["plan", "check"]).arg(&p).output().expect("run");
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("= 12 runs"), "{s}");
}

#[test]
fn broken_plans_name_the_place_and_the_fix() {
    // (what is broken, replace this, with this, expected message part, expected line)
    let cases: &[(&str, &str, &str, &str, usize)] = &[
        ("unknown region", "\"THdis\"", "\"THdist\"", "unknown region `THdist` (did you mean `THdis`?)", 20),
        ("unknown group", "\"palm\"", "\"palms\"", "did you mean `palm`?", 20),
        ("unknown object", "\"golf\"", "\"gold\"", "unknown object `gold` (did you mean `golf`?)", 13),
        ("unknown key", "num_envs = 8", "num_envs = 8\nnum_env = 2", "unknown field `num_env`", 8),
        ("wrong type", "epochs = 10", "epochs = \"ten\"", "invalid type: string \"ten\", expected i64", 6),
        ("impossible budget", "epochs = 10", "epochs = 0", "budget.epochs must be at least 1", 6),
        ("duplicate seed", "seeds = [0, 1]", "seeds = [0, 0]", "seed 0 is listed twice", 3),
        (
            "duplicate config",
            "\"THdis\", \"MFpalm\", \"palm\"]",
            "\"THdis\"]\n\n[[config]]\nregions = [\"THdis\"]",
            "configuration `THdis` is listed twice (first on line 20)",
            23,
        ),
        ("unknown design", "\"baselines\"", "\"baseline\"", "did you mean `baselines`?", 17),
        ("bad mass", "mass = 0.05", "mass = -1.0", "object.mass must be between 0 and 5 kg", 14),
        (
            "bad backend",
            "seeds = [0, 1]",
            "seeds = [0, 1]\nbackend = \"slurmm\"",
            "unknown backend `slurmm` (did you mean `slurm`?)",
            4,
        ),
        ("not TOML", "[budget]", "[budget", "unclosed table, expected `]`", 5),
    ];
    for (what, from, to, expected, line) in cases {
        assert!(GOOD.contains(from), "{what}: the base plan has no `{from}`");
        let out = check(&GOOD.replacen(from, to, 1));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: exit code\n{}", text(&out));
        assert!(err.contains(expected), "{what}: expected `{expected}` in\n{err}");
        assert!(err.contains(&format!("plan.toml:{line}:")), "{what}: expected line {line} in\n{err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
}

#[test]
fn missing_plan_file_is_bad_input() {
    let out = tactile().args(["plan", "check", "/nonexistent/plan.toml"]).output().expect("run");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read the plan"), "{}", text(&out));
}

#[test]
fn docs_plan_md_is_the_generated_reference() {
    let out = tactile().args(["plan", "reference"]).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let docs = std::fs::read_to_string(crate::util::root().join("docs/plan.md")).expect("docs/plan.md");
    assert_eq!(
        docs,
        String::from_utf8_lossy(&out.stdout),
        "docs/plan.md is stale: regenerate it with `cargo run -- plan reference > docs/plan.md`"
    );
}

#[test]
fn shipped_plans_are_valid() {
    let mut plans = Vec::new();
    for dir in ["sweeps", "sweeps/study"] {
        if let Ok(entries) = std::fs::read_dir(crate::util::root().join(dir)) {
            plans.extend(entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "toml")));
        }
    }
    assert!(!plans.is_empty());
    for p in plans {
        let out = tactile().args(["plan", "check"]).arg(&p).output().expect("run");
        assert!(out.status.success(), "{}: {}", p.display(), text(&out));
    }
}

#[test]
fn a_warp_plan_on_the_cpu_device_is_told_its_estimate_is_the_c_engines() {
    let warp_cpu =
        GOOD.replace("[[object]]\nname = \"tennis\"", "[task]\nphysics = \"warp\"\n\n[[object]]\nname = \"tennis\"");
    let out = check(&warp_cpu);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("Warp's CPU device runs MuJoCo Warp's generic kernels"), "{}", text(&out));
    let out = check(GOOD);
    assert!(!text(&out).contains("Warp's CPU device"), "{}", text(&out));
    let on_gpu = warp_cpu.replace("physics = \"warp\"", "physics = \"warp\"\ndevice = \"cuda\"");
    assert!(!text(&check(&on_gpu)).contains("Warp's CPU device"), "{}", text(&check(&on_gpu)));
}

#[test]
fn a_closed_stdout_ends_a_printing_command_quietly() {
    // `tactile plan reference | head -0`: the reader is gone before the first line.
    for args in [vec!["plan", "reference"], vec!["plan", "check", "sweeps/claims/touch-regimes.toml"]] {
        let mut child = tactile()
            .args(&args)
            .current_dir(crate::util::root())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{args:?}: {err}");
        assert_ne!(out.status.code(), Some(101), "{args:?}: a panic's exit code");
    }
}

#[test]
fn setup_refuses_to_rebuild_an_environment_a_running_sweep_uses() {
    // A running `tactile run` holds the environment's lock shared; here the test holds it.
    let dir = tempfile::tempdir().expect("tmp");
    let venv = dir.path().join("venv");
    let lock = std::fs::File::create(venv.with_extension("lock")).expect("lock file");
    lock.lock_shared().expect("shared lock");
    let out = tactile().env("TACTILE_VENV", &venv).args(["setup", "--force"]).output().expect("setup");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is in use by a running `tactile run`"), "{}", text(&out));
    assert!(!venv.exists(), "nothing was touched");
    drop(lock);
}
