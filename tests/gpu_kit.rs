//! `tactile gpu kit`: the offline kit for a GPU node, built here for another Python (3.12 where
//! one is installed), split into parts, and installed with its own `install.sh` into an empty
//! target that the other Python then imports from.

use crate::util::{real_worker_available, root, tactile, text};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A Python 3.12 of this machine (on PATH or under pyenv), else the base Python the worker
/// environment was made with: the kit is built for it and installed beside it.
fn target_python() -> (PathBuf, String) {
    let mut candidates: Vec<PathBuf> = vec!["python3.12".into()];
    if let Ok(home) = std::env::var("HOME")
        && let Ok(d) = std::fs::read_dir(Path::new(&home).join(".pyenv/versions"))
    {
        let mut found: Vec<PathBuf> =
            d.flatten().map(|e| e.path()).filter(|p| p.to_string_lossy().contains("/3.12")).collect();
        found.sort();
        candidates.extend(found.into_iter().map(|p| p.join("bin/python")));
    }
    candidates.push("python3.11".into());
    candidates.push("python3".into());
    for c in candidates {
        let out =
            Command::new(&c).args(["-c", "import sys; print(f'{sys.version_info[0]}.{sys.version_info[1]}')"]).output();
        if let Ok(o) = out
            && o.status.success()
        {
            return (c, String::from_utf8_lossy(&o.stdout).trim().to_string());
        }
    }
    panic!("no Python 3 on this machine");
}

#[test]
fn a_kit_for_another_python_installs_offline_from_parts_and_refuses_a_damaged_one() {
    if !real_worker_available() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let (python, version) = target_python();
    // The node has every pin but three, and torch and numpy at other versions.
    let pins = std::fs::read_to_string(root().join("python_worker/requirements.txt")).expect("pins");
    let freeze: String = pins
        .lines()
        .filter(|l| l.contains("==") && !l.starts_with('#'))
        .filter(|l| !["mujoco==", "mcap==", "lz4=="].iter().any(|p| l.starts_with(p)))
        .map(|l| match l.split_once("==") {
            Some(("torch", _)) => "torch==2.11.0".to_string(),
            Some(("numpy", _)) => "numpy==2.5.0".to_string(),
            _ => l.to_string(),
        })
        .map(|l| l + "\n")
        .collect();
    std::fs::write(dir.path().join("freeze.txt"), freeze).expect("freeze");
    let kit = dir.path().join("kit");
    let out = tactile()
        .args(["gpu", "kit", "--python", &version, "--part-mib", "1", "--profile", "dev", "--have"])
        .arg(dir.path().join("freeze.txt"))
        .arg("--out")
        .arg(&kit)
        .output()
        .expect("gpu kit");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the node runs torch 2.11.0 (pinned 2.15.0)"), "{err}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(kit.join("manifest.json")).expect("manifest")).expect("json");
    assert_eq!(manifest["kit_for"]["python"], version.as_str());
    let names: Vec<&str> =
        manifest["files"].as_array().expect("files").iter().filter_map(|f| f["name"].as_str()).collect();
    let tag = format!("cp{}", version.replace('.', ""));
    for want in ["wheels/mujoco-3.11.0-", "wheels/mcap-1.6.0-", "wheels/lz4-4.4.5-", "wheels/tactile-"] {
        let w = names.iter().find(|n| n.starts_with(want)).unwrap_or_else(|| panic!("{want} missing: {names:?}"));
        assert!(w.contains(&tag) || w.contains("-abi3-") || w.contains("-none-any"), "{w} is not for Python {version}");
    }
    assert!(
        !names.iter().any(|n| n.contains("torch-") || n.contains("nvidia") || n.contains("warp_lang")),
        "{names:?}"
    );
    let runs_with = manifest["runs_with"].to_string();
    assert!(runs_with.contains("\"torch\"") && runs_with.contains("\"numpy\""), "{runs_with}");
    for f in ["tests/test_warp.py", "benchmarks/bench_warp.py", "install.sh", "SHA256SUMS"] {
        assert!(kit.join(f).is_file(), "{f} missing");
    }
    // Every file fits the part size; the wheels larger than it are in parts.
    let mut parted = 0;
    for f in walk(&kit) {
        let size = f.metadata().expect("meta").len();
        assert!(size <= 1 << 20, "{} is {size} bytes", f.display());
        parted += usize::from(f.to_string_lossy().contains(".whl.part"));
    }
    assert!(parted > 3, "the mujoco wheel is cut into parts");

    // Installed with the kit's own script, into an empty target, for the other Python.
    let target = dir.path().join("target");
    let install = |kit: &Path, py: &Path| {
        Command::new("bash").arg(kit.join("install.sh")).arg(&target).env("PYTHON", py).output().expect("install.sh")
    };
    let out = install(&kit, &python);
    assert!(out.status.success(), "{}", text(&out));
    let out = Command::new(&python)
        .args(["-c", "import tactile._core as c, mcap, lz4; print(c.VERSION, c.NUM_REGIONS)"])
        .env("PYTHONPATH", &target)
        .output()
        .expect("import");
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains(" 19"), "{}", text(&out));
    assert!(
        std::fs::read_dir(&target)
            .expect("target")
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with("mujoco-3.11.0"))
    );

    // A damaged part is refused, and so is another Python.
    let part = walk(&kit)
        .into_iter()
        .find(|f| f.to_string_lossy().contains("mujoco-3.11.0") && f.to_string_lossy().ends_with(".part001"))
        .expect("a part");
    let mut bytes = std::fs::read(&part).expect("part");
    bytes[100] ^= 0xff;
    std::fs::write(&part, bytes).expect("write");
    let out = install(&kit, &python);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("damaged or missing"), "{}", text(&out));
    let other = if version == "3.11" { "python3.12" } else { "python3.11" };
    if Command::new(other).arg("--version").output().is_ok_and(|o| o.status.success()) {
        let out = install(&kit, Path::new(other));
        assert_eq!(out.status.code(), Some(2), "{}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(&format!("this kit is for Python {version}")),
            "{}",
            text(&out)
        );
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).expect("dir").flatten() {
        let p = e.path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}
