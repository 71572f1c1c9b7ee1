//! `tactile bench`: at tiny sizes (`--quick`), the JSON holds every figure docs/benchmarks.md
//! documents, under the documented names, and nothing it does not document.

use crate::util::{real_worker_available, root, tactile, text};
use serde_json::Value;

/// Keys that may be null: the GPU backend does not exist yet, and `--quick` skips the real
/// training runs of the scaling figure.
const MAY_BE_NULL: &[&str] = &["warp", "sweep.scaling", "warp.cuda_driver"];

/// The keys of docs/benchmarks.md's table: the first cell of each row, a dotted path in backticks.
fn documented_keys() -> Vec<String> {
    let doc = std::fs::read_to_string(root().join("docs/benchmarks.md")).expect("docs/benchmarks.md");
    doc.lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split_once("` |"))
        .map(|(key, _)| key.to_string())
        .collect()
}

/// The value at a dotted `path`: `Ok(None)` where a key allowed to be null is null on the way.
fn lookup<'a>(v: &'a Value, path: &str) -> Result<Option<&'a Value>, String> {
    let mut here = v;
    let mut walked = Vec::new();
    for part in path.split('.') {
        walked.push(part);
        here = here
            .get(part)
            .ok_or_else(|| format!("`{path}` is documented but `{}` is not in the JSON", walked.join(".")))?;
        if here.is_null() && MAY_BE_NULL.contains(&walked.join(".").as_str()) {
            return Ok(None);
        }
    }
    Ok(Some(here))
}

/// Every key of `v` below `prefix` that neither it nor an ancestor is documented.
fn undocumented(v: &Value, prefix: &str, keys: &[String], out: &mut Vec<String>) {
    if keys.iter().any(|k| k == prefix) {
        return;
    }
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                undocumented(child, &path, keys, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

#[test]
fn bench_json_has_every_documented_figure() {
    if !real_worker_available() {
        return;
    }
    let keys = documented_keys();
    assert!(keys.len() >= 30, "docs/benchmarks.md documents the keys in a table: {keys:?}");
    let out = tactile().args(["bench", "all", "--quick", "--json"]).output().expect("bench");
    assert!(out.status.success(), "{}", text(&out));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&out)));
    for key in &keys {
        match lookup(&v, key) {
            Ok(Some(x)) => assert!(!x.is_null() || MAY_BE_NULL.contains(&key.as_str()), "`{key}` is null"),
            Ok(None) => {}
            Err(e) => panic!("{e}\n{v:#}"),
        }
    }
    let mut missing = Vec::new();
    undocumented(&v, "", &keys, &mut missing);
    assert!(missing.is_empty(), "keys in the JSON that docs/benchmarks.md does not document: {missing:?}");
    assert_eq!(v["quick"], true);
    assert_eq!(v["machine"]["load_start"].as_array().map(Vec::len), Some(3));
    assert!(
        v["warnings"].as_array().expect("warnings").iter().any(|w| w.as_str().is_some_and(|w| w.contains("--quick"))),
        "{v:#}"
    );
    // The raw baseline is the physics the env runs: the env cannot beat it by much, even at tiny sizes.
    assert!(v["env"]["ratio_to_raw"]["median"].as_f64().expect("ratio") < 1.5, "{v:#}");
}

#[test]
fn bench_warp_reports_every_documented_figure_and_agrees_with_the_c_engine() {
    if !real_worker_available() {
        return;
    }
    let keys: Vec<String> = documented_keys().into_iter().filter(|k| k.starts_with("warp.")).collect();
    assert!(keys.len() >= 10, "{keys:?}");
    let out = tactile().args(["bench", "warp", "--quick", "--json"]).output().expect("bench warp");
    assert!(out.status.success(), "{}", text(&out));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&out)));
    for key in &keys {
        if let Err(e) = lookup(&v, key) {
            panic!("{e}\n{v:#}");
        }
    }
    let mut missing = Vec::new();
    undocumented(&v["warp"], "warp", &keys, &mut missing);
    assert!(missing.is_empty(), "keys in the JSON that docs/benchmarks.md does not document: {missing:?}");
    let parity = v["warp"]["parity"].as_object().expect("parity");
    assert_eq!(parity.len(), 3, "{v:#}");
    for (state, p) in parity {
        let f = |k: &str| p[k].as_f64().unwrap_or(f64::NAN);
        assert_eq!(p["contacts_c"], p["contacts_warp"], "{state}: {p}");
        assert!(f("sensordata_abs") < 5e-4 * f("force_scale").max(1.0), "{state}: {p}");
        assert!(f("qfrc_abs") < 5e-4 * f("qfrc_scale"), "{state}: {p}");
    }
    assert!(v["warp"]["warp_rows"][0]["env_steps_per_s"]["median"].as_f64().is_some_and(|x| x > 0.0), "{v:#}");
    assert!(text(&out).contains("bench_warp.py"), "the script it ran is named on stderr");
}
