//! `tactile report` and `tactile importance` on small synthetic sweeps: a store made by the fake
//! worker, given learning curves with planted region effects; partial and empty sweeps; bad CSVs;
//! and the HTML page opened in headless Chromium.

use crate::util::{copy_tree, root, run_dirs, skipped, tactile, tactile_with_fake_worker, text, wait_until};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A sweep with the baselines and 24 pair-balanced 5-region configurations, two seeds, run by the fake
/// worker; then every finished run gets a `metrics.jsonl` whose curve rises to a level set by
/// planted region effects (THpalm best, FFmid worst), so the report has something to find.
fn synthetic_store(dir: &Path, name: &str, faults: &str) -> PathBuf {
    let plan = format!(
        "[sweep]\nname = \"{name}\"\nresults_dir = \"{}\"\njobs = 2\nmax_attempts = 1\nseeds = [0, \
            1]\n\n[budget]\nepochs = 2\nnum_envs = 2\ncheckpoint_every = 1\n\n[[object]]\nname = \"tennis\"\n\n[[design]]\nkind = \"baselines\"\n\n[[design]]\nkind = \"subsets\"\nk = 5\ncount = 24\nseed = 1\n",
        dir.join("results").display()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, plan).expect("plan");
    let out = tactile_with_fake_worker(faults).env("EPOCH_S", "0.0").arg("run").arg(&path).output().expect("run");
    assert!(!faults.is_empty() || out.status.success(), "{}", text(&out));
    let store = dir.join("results").join(name);
    for run in run_dirs(&store) {
        if !run.join("result.json").exists() {
            continue;
        }
        let spec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("spec.json")).expect("spec")).expect("json");
        let regions: Vec<String> = spec["config"]["regions"]
            .as_array()
            .expect("regions")
            .iter()
            .map(|r| r.as_str().expect("name").to_string())
            .collect();
        let seed = spec["seed"].as_u64().expect("seed") as f64;
        let effect: f64 = regions
            .iter()
            .map(|r| match r.as_str() {
                "THpalm" => 3.0,
                "FFmid" => -2.0,
                _ => 0.0,
            })
            .sum();
        let level = if regions.is_empty() { 10.0 } else { 20.0 + effect + 0.2 * seed };
        let mut lines = String::new();
        for e in 1..=120 {
            let v = level * (1.0 - (-(e as f64) / if regions.is_empty() { 60.0 } else { 20.0 }).exp());
            lines.push_str(&format!(
                "{{\"epoch\":{e},\"env_steps\":{},\"consecutive_successes\":{v},\"episode_return\":0.0}}\n",
                e * 32
            ));
        }
        std::fs::write(run.join("metrics.jsonl"), lines).expect("metrics");
    }
    store
}

#[test]
fn report_of_a_synthetic_sweep_has_every_table_figure_and_number() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = synthetic_store(dir.path(), "synth", "");
    // The MuJoCo hand is painted where the worker environment is (CI: always).
    let worker_env = root().join(".tactile/venv/bin/python").exists();
    let mut cmd = tactile();
    cmd.args(["report", "--bootstrap", "200"]);
    if !worker_env {
        skipped("the MuJoCo hand in the report, no worker environment (tactile setup)");
        cmd.arg("--no-mujoco");
    }
    let out = cmd.arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let rep = store.join("report");
    let fonts = fonts_installed();
    if !fonts {
        skipped("the PNG figures, no font installed (apt-get install fonts-dejavu-core)");
    }
    for f in [
        "index.html",
        "report.json",
        "table2.md",
        "table2.csv",
        "table2_additive.csv",
        "best_configs.md",
        "heatmap_synth_study.svg",
        "heatmap_synth_additive.png",
        "curves_synth.svg",
        "curves_synth.png",
        "ranking_synth.svg",
        "ranking_synth.png",
    ] {
        assert!(rep.join(f).exists() || !fonts && f.ends_with(".png"), "{f} missing\n{}", text(&out));
    }
    // Every figure's PNG is the SVG with its text, rendered at twice its size.
    let svg = std::fs::read_to_string(rep.join("curves_synth.svg")).expect("svg");
    assert!(
        svg.contains("training epoch")
            && svg.contains("consecutive successes (moving average of 50 epochs)")
            && svg.contains("B1 (mean of 2 seeds with band)")
            && svg.contains("B2 (mean of 2 seeds with band)"),
        "{svg}"
    );
    if fonts {
        let png = std::fs::read(rep.join("curves_synth.png")).expect("png");
        let width = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        let svg_width: u32 = svg
            .split("width=\"")
            .nth(1)
            .and_then(|w| w.split('"').next())
            .and_then(|w| w.parse().ok())
            .expect("svg width");
        assert_eq!(width, 2 * svg_width);
    }
    let heat = std::fs::read_to_string(rep.join("heatmap_synth_additive.svg")).expect("svg");
    assert!(
        heat.contains(">THpalm<") && heat.contains(">1.00<") && heat.contains("0 = least important region, 1 = most"),
        "names, values, colour bar"
    );
    let hand_painted = rep.join("hand_synth.png").exists();
    if worker_env && std::env::var_os("CI").is_some() {
        assert!(hand_painted, "CI has OSMesa: the MuJoCo hand is in the report\n{}", text(&out));
    }
    if hand_painted {
        let hand = std::fs::read_to_string(rep.join("hand_synth.svg")).expect("hand svg");
        assert!(
            hand.contains("data:image/png;base64,")
                && hand.contains(">THpalm<")
                && hand.contains("normalised importance"),
            "labels and colour bar over the render"
        );
    } else {
        skipped(&format!(
            "the MuJoCo hand was not painted here (no OpenGL): {}",
            String::from_utf8_lossy(&out.stderr).lines().find(|l| l.contains("MuJoCo")).unwrap_or_default()
        ));
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rep.join("report.json")).expect("json")).expect("parses");
    let e = &json["experiments"][0];
    assert_eq!(e["runs_used"], 52, "{e}");
    assert_eq!(e["runs_planned"], 52);
    assert_eq!(json["partial"], false);
    // The planted best and worst regions come out on top and at the bottom.
    let regions = e["importance"]["additive"]["regions"].as_array().expect("regions");
    let rank = |n: &str| regions.iter().find(|r| r["region"] == n).expect("region")["rank"].as_u64().expect("rank");
    assert_eq!(rank("THpalm"), 1, "{}", e["importance"]["additive"]);
    assert_eq!(rank("FFmid") as usize, regions.iter().filter(|r| r["estimable"] == true).count());
    assert_eq!(e["importance"]["study"]["normalised"][regions_index("THpalm")], 1.0);
    // B2 reaches B1's final level sooner: a speed-up above 1.
    let b2 = e["configs"].as_array().expect("configs").iter().find(|c| c["label"] == "B2").expect("B2");
    assert!(b2["speedup"].as_f64().expect("speed-up") > 1.0, "{b2}");
    assert!(
        b2["speed"]["interval"].as_str().expect("what the interval resamples").starts_with("seeds"),
        "two seeds each: {b2}"
    );
    assert!(b2["speed"]["ci"][0].as_f64().expect("lower") <= b2["speedup"].as_f64().expect("point"), "{b2}");
    assert_eq!(e["importance_design"], true);
    let html = std::fs::read_to_string(rep.join("index.html")).expect("html");
    assert!(html.matches("<svg").count() >= 4, "inline figures");
    assert!(!html.contains("http://") && !html.contains("https://"), "self-contained: no URL at all");
    // The answer first: B2 against B1, the speed-up, the best regions; then the tables, then the details.
    let at = |s: &str| html.find(s).unwrap_or_else(|| panic!("{s} missing from the page"));
    assert!(at("The answer</h2>") < at("Table II") && at("Table II") < at("Details</h2>"));
    assert!(
        at("Does touch help?") < at("Does it learn faster?")
            && at("Does it learn faster?") < at("Where does touch matter?")
    );
    assert!(
        html.contains("B2 (fingertips) - B1 (no touch)")
            && html.contains("95 % t-interval of the differences paired by seed, over 2 seeds"),
        "the answer says B2 against B1 with its interval, paired by seed"
    );
    assert!(
        html.contains("THpalm (+") && html.contains("plausible ranks"),
        "the best region first, with its plausible ranks"
    );
    assert!(
        html.contains("52 of 52 runs done") && html.contains("class=\"sortable\"") && html.contains("@media print")
    );
    assert!(html.contains("tactile view ") && html.contains("/runs/"), "every run with its viewer command");
    assert_eq!(json["headlines"][0]["touch"]["significant"], true, "{}", json["headlines"]);
    assert!(
        json["headlines"][0]["regions"].as_str().expect("regions").starts_with("best regions (additive model"),
        "{}",
        json["headlines"]
    );
    let md = std::fs::read_to_string(rep.join("table2.md")).expect("md");
    assert!(md.contains("| THpalm | 1.000 |"), "{md}");
    // `tactile importance` on the same scores as a CSV gives the same study estimator.
    let mut csv = String::from("config,object,seed,score\n");
    // Region importance uses the runs of the importance design only (not B1, nor B2 unless the
    // subsets design generated the fingertips too).
    for r in e["configs"].as_array().expect("configs").iter().filter(|c| c["role"] == "importance") {
        csv.push_str(&format!(
            "\"{}\",tennis,0,{}\n",
            r["regions"].as_array().expect("r").iter().map(|v| v.as_str().expect("s")).collect::<Vec<_>>().join("+"),
            r["score"]
        ));
    }
    let csv_path = dir.path().join("scores.csv");
    std::fs::write(&csv_path, csv).expect("csv");
    let out =
        tactile().args(["importance", "--json", "--bootstrap", "50"]).arg(&csv_path).output().expect("importance");
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let a = &v["objects"][0]["importance"]["study"]["normalised"];
    let b = &e["importance"]["study"]["normalised"];
    for i in 0..19 {
        match (a[i].as_f64(), b[i].as_f64()) {
            (Some(x), Some(y)) => assert!((x - y).abs() < 1e-9, "region {i}: {x} vs {y}"),
            (x, y) => assert_eq!(x, y),
        }
    }
    chromium_renders(&rep.join("index.html"), dir.path());
}

/// Whether a font is installed for the PNG figures (CI installs fonts-dejavu-core).
fn fonts_installed() -> bool {
    fn any_font(dir: &Path, depth: usize) -> bool {
        std::fs::read_dir(dir).is_ok_and(|d| {
            d.flatten().any(|e| {
                let p = e.path();
                if p.is_dir() {
                    depth > 0 && any_font(&p, depth - 1)
                } else {
                    p.extension().is_some_and(|x| x == "ttf" || x == "otf" || x == "ttc")
                }
            })
        })
    }
    any_font(Path::new("/usr/share/fonts"), 4)
}

fn regions_index(name: &str) -> usize {
    [
        "FFdis", "FFmid", "FFprox", "FFpalm", "MFdis", "MFmid", "MFprox", "MFpalm", "RFdis", "RFmid", "RFprox",
        "RFpalm", "LFdis", "LFmid", "LFprox", "LFpalm", "THdis", "THprox", "THpalm",
    ]
    .iter()
    .position(|n| *n == name)
    .expect("region")
}

/// Open the page in headless Chromium with the network shut off: every image loads, every figure
/// has a size, no script error or console message, nothing fetched; the screenshot is kept as
/// `target/test-artefacts/report.png`. Skipped (with the reason printed) where Chromium is not
/// installed (CI: `apt-get install -y chromium`).
fn chromium_renders(html: &Path, tmp: &Path) {
    let Some(bin) = ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|b| std::process::Command::new(b).arg("--version").output().is_ok_and(|o| o.status.success()))
    else {
        skipped("headless Chromium check, no `chromium` on PATH (apt-get install -y chromium)");
        return;
    };
    let chromium = |extra: &[String], page: &Path| {
        let out = std::process::Command::new(bin)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--hide-scrollbars",
                "--enable-logging=stderr",
                "--v=0",
            ])
            .arg("--host-resolver-rules=MAP * ~NOTFOUND")
            .arg(format!("--user-data-dir={}", tmp.join("chromium-profile").display()))
            .args(extra)
            .arg(format!("file://{}", page.display()))
            .output()
            .expect("chromium");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "chromium failed: {err}");
        // The page's own console messages and errors (Chromium's own log lines name no file:// source).
        let console: Vec<&str> = err
            .lines()
            .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught") || l.contains("Failed to load resource"))
            .collect();
        assert!(console.is_empty(), "console: {console:?}");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    // A copy of the page with a probe that records script errors and, once loaded, what loaded.
    let text = std::fs::read_to_string(html).expect("html");
    let probe = "<script>window.__errors=[];window.addEventListener('error',function(e){window.__errors.push(String(e.message||e.type));},true);window.addEventListener('load',function(){var im=Array.prototype.slice.call(document.images);var bad=im.filter(function(i){return !(i.complete&&i.naturalWidth>0);}).length;var sv=Array.prototype.slice.call(document.querySelectorAll('figure svg'));var flat=sv.filter(function(s){var r=s.getBoundingClientRect();return !(r.width>0&&r.height>0);}).length;var p=document.createElement('pre');p.id='probe';p.textContent='images='+im.length+' broken='+bad+' figures='+sv.length+' flat='+flat+' errors='+window.__errors.length+' sortable='+document.querySelectorAll('table.sortable th[tabindex]').length;document.body.appendChild(p);});</script>";
    let probed = tmp.join("probed.html");
    std::fs::write(&probed, text.replacen("<head>", &format!("<head>{probe}"), 1)).expect("probe");
    let dom = chromium(&["--virtual-time-budget=5000".into(), "--dump-dom".into()], &probed);
    let line = dom
        .split("<pre id=\"probe\">")
        .nth(1)
        .and_then(|s| s.split("</pre>").next())
        .unwrap_or_else(|| panic!("the probe did not run: {}", &dom[dom.len().saturating_sub(500)..]));
    let field = |k: &str| -> usize {
        line.split(&format!("{k}="))
            .nth(1)
            .and_then(|v| v.split(' ').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{k} in {line}"))
    };
    assert_eq!(field("broken"), 0, "an image did not load: {line}");
    assert_eq!(field("flat"), 0, "a figure has no size: {line}");
    assert_eq!(field("errors"), 0, "script errors: {line}");
    assert!(field("figures") >= 4 && field("sortable") > 0, "{line}");
    let images = field("images");
    if text.contains("<img") {
        assert!(images > 0, "{line}");
    }
    // The screenshot, kept for people to look at.
    let artefacts = std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(|| root().join("target"), PathBuf::from)
        .join("test-artefacts");
    std::fs::create_dir_all(&artefacts).expect("artefacts folder");
    let shot = artefacts.join("report.png");
    let _ = std::fs::remove_file(&shot);
    chromium(&["--window-size=1280,2400".into(), format!("--screenshot={}", shot.display())], html);
    let png = std::fs::read(&shot).expect("screenshot written");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A blank page compresses to a few kilobytes; tables, heat maps and curves make it far larger.
    assert!(png.len() > 40_000, "screenshot is only {} bytes: the figures did not render", png.len());
    eprintln!("report screenshot: {}", shot.display());
}

#[test]
fn partial_sweeps_say_what_is_missing_and_empty_ones_are_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = synthetic_store(dir.path(), "part", "crash:B2");
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "20"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("partial, 50 of 52 runs used (2 missing)"), "{}", text(&out));
    let html = std::fs::read_to_string(store.join("report/index.html")).expect("html");
    assert!(html.contains("Partial report") && html.contains("B2 seed 0"), "partial banner");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(store.join("report/report.json")).expect("json"))
            .expect("parses");
    assert_eq!(json["partial"], true);
    assert_eq!(json["experiments"][0]["missing"].as_array().expect("missing").len(), 2);

    // No finished run at all.
    let plan = format!(
        "[sweep]\nname = \"none\"\nresults_dir = \"{}\"\nmax_attempts = 1\n\n[budget]\nepochs = 2\nnum_envs = \
            2\n\n[[object]]\nname = \"tennis\"\n\n[[config]]\nlabel = \"B1\"\nregions = []\n",
        dir.path().join("results").display()
    );
    std::fs::write(dir.path().join("none.toml"), plan).expect("plan");
    let _ = tactile_with_fake_worker("crash:B1")
        .env("EPOCH_S", "0.0")
        .arg("run")
        .arg(dir.path().join("none.toml"))
        .output()
        .expect("run");
    let out = tactile().args(["report", "--no-mujoco"]).arg(dir.path().join("results/none")).output().expect("report");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no finished runs"), "{}", text(&out));
    let out = tactile().args(["report"]).arg(dir.path()).output().expect("report");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn latitude_sweep_gives_table_one_with_speed_ups() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = format!(
        "[sweep]\nname = \"lat\"\nresults_dir = \"{}\"\njobs = 2\n\n[budget]\nepochs = 2\nnum_envs = \
            2\n\n[[object]]\nname = \"tennis\"\n\n[[design]]\nkind = \"baselines\"\n\n[[design]]\nkind = \"latitude\"\n",
        dir.path().join("results").display()
    );
    std::fs::write(dir.path().join("lat.toml"), plan).expect("plan");
    let out = tactile_with_fake_worker("")
        .env("EPOCH_S", "0.0")
        .arg("run")
        .arg(dir.path().join("lat.toml"))
        .output()
        .expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results/lat");
    // B1 levels off at 10 after 200 epochs; the rows reach it sooner, the fingertips fastest.
    for run in run_dirs(&store) {
        let spec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("spec.json")).expect("spec")).expect("json");
        let tau = match spec["config"]["label"].as_str().expect("label") {
            "B1" => 100.0,
            "B2" => 10.0,
            "middle" => 25.0,
            "proximal" => 30.0,
            _ => 15.0,
        };
        let level = if tau == 100.0 { 10.0 } else { 14.0 };
        let lines: String = (1..=300)
            .map(|e| {
                format!("{{\"epoch\":{e},\"consecutive_successes\":{}}}\n", level * (1.0 - (-(e as f64) / tau).exp()))
            })
            .collect();
        std::fs::write(run.join("metrics.jsonl"), lines).expect("metrics");
    }
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "10"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let t1 = std::fs::read_to_string(store.join("report/table1.md")).expect("table1");
    assert!(t1.contains("| Exp 1 | distal phalanges | middle phalanges | proximal phalanges | upper palm |"), "{t1}");
    let speed: Vec<f64> = t1
        .lines()
        .find(|l| l.starts_with("| convergence speed"))
        .expect("row")
        .split('|')
        .filter_map(|c| c.trim().strip_suffix('x'))
        .map(|v| v.parse().expect("number"))
        .collect();
    assert_eq!(speed.len(), 4, "{t1}");
    assert!(speed[0] > speed[1] && speed[1] > speed[2] && speed[2] > 1.0, "{t1}");
    // The additive model cannot separate four disjoint rows: said, not hidden.
    let html = std::fs::read_to_string(store.join("report/index.html")).expect("html");
    assert!(html.contains("not identified"), "note on the additive model");
}

#[test]
fn importance_csv_errors_name_the_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("s.csv");
    std::fs::write(&p, "config,object,seed,score\nTHdis+FFdis,tennis,0,1.5\nTHdis+FFtip,tennis,0,2\n").expect("csv");
    let out = tactile().arg("importance").arg(&p).output().expect("importance");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("s.csv:3: unknown region `FFtip`"), "{err}");
    // A spreadsheet's byte-order mark before the header, and a row pasted twice and one in
    // conflict: read, and both named.
    let mut csv = String::from("\u{feff}config,object,seed,score\n");
    for (i, c) in
        ["THdis+FFdis", "THdis+MFdis", "FFdis+MFdis", "THdis+RFdis", "FFdis+RFdis", "MFdis+RFdis"].iter().enumerate()
    {
        csv += &format!("{c},tennis,0,{}\n", 1.0 + i as f64);
    }
    csv += "THdis+FFdis,tennis,0,1\nTHdis+MFdis,tennis,0,9\n";
    std::fs::write(&p, csv).expect("csv");
    let out = tactile().arg("importance").arg(&p).output().expect("importance");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("no `config` column"), "the BOM is skipped: {err}");
    assert!(err.contains("s.csv:8: FFdis+THdis (tennis) seed 0 repeats line 2"), "{err}");
    assert!(err.contains("s.csv:9: MFdis+THdis (tennis) seed 0 conflicts with line 3"), "{err}");
}

#[test]
fn importance_with_nothing_estimable_says_why_and_fails() {
    // Two configurations of regions that always appear together: no centred effect can be told
    // apart, so there is no ranking to give.
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("s.csv");
    std::fs::write(&p, "config,object,seed,score\nFFdis+MFdis,tennis,0,1.5\nFFdis+MFdis,tennis,1,1.7\nTHdis+LFdis,tennis,0,2.5\nTHdis+LFdis,tennis,1,2.1\n").expect("csv");
    let out = tactile().arg("importance").arg(&p).output().expect("importance");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no region effect is estimable for tennis"), "{err}");
    assert!(err.contains("cannot be separated by this design"), "the aliased regions are named: {err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("n/e"), "not estimable in the table: {stdout}");
}

#[test]
fn missing_metrics_are_reported_and_short_curves_flagged() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = synthetic_store(dir.path(), "holes", "");
    let runs = run_dirs(&store);
    // One run's curve has a null (a non-finite value the worker wrote as null), another stops after 30 epochs.
    let (holed, short) = (&runs[3], &runs[4]);
    let holed_text = std::fs::read_to_string(holed.join("metrics.jsonl")).expect("metrics");
    let mut lines: Vec<String> = holed_text.lines().map(str::to_string).collect();
    lines[9] = "{\"epoch\":10,\"consecutive_successes\":null}".into();
    std::fs::write(holed.join("metrics.jsonl"), lines.join("\n") + "\n").expect("write");
    let short_text = std::fs::read_to_string(short.join("metrics.jsonl")).expect("metrics");
    std::fs::write(
        short.join("metrics.jsonl"),
        short_text.lines().take(30).map(|l| format!("{l}\n")).collect::<String>(),
    )
    .expect("write");
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "20"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(store.join("report/report.json")).expect("json"))
            .expect("parses");
    let e = &json["experiments"][0];
    // The holed run's curve is not used; its result.json (of the default score) stands in for it,
    // with the hole named.
    assert_eq!(e["missing"].as_array().expect("missing").len(), 0, "{e}");
    let notes: Vec<&str> = e["notes"].as_array().expect("notes").iter().filter_map(|n| n.as_str()).collect();
    let note = notes.iter().find(|n| n.contains("no readable metrics.jsonl")).unwrap_or_else(|| panic!("{notes:?}"));
    assert!(note.contains("line 10 (epoch 10)") && note.contains("not read as 0"), "{note}");
    // Without a result.json score of that kind the run is missing, with the same reason.
    let result = holed.join("result.json");
    let mut r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).expect("result")).expect("json");
    r["score_kind"] = "mean".into();
    std::fs::write(&result, r.to_string()).expect("write");
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "20"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(store.join("report/report.json")).expect("json"))
            .expect("parses");
    let e = &json["experiments"][0];
    let missing = e["missing"].as_array().expect("missing");
    assert_eq!(missing.len(), 1, "{missing:?}");
    let reason = missing[0]["reason"].as_str().expect("reason");
    assert!(reason.contains("line 10 (epoch 10)") && reason.contains("not read as 0"), "{reason}");
    let flagged = e["short_curves"].as_array().expect("short curves");
    assert_eq!(flagged.len(), 1, "{flagged:?}");
    assert_eq!(flagged[0]["flags"][0]["flag"], "shorter_than_window");
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("short curve, 30 epochs, fewer than the 50-epoch smoothing window"),
        "{}",
        text(&out)
    );
}

#[test]
fn importance_csv_with_two_objects_tests_whether_importance_depends_on_the_object() {
    const NAMES: [&str; 19] = [
        "FFdis", "FFmid", "FFprox", "FFpalm", "MFdis", "MFmid", "MFprox", "MFpalm", "RFdis", "RFmid", "RFprox",
        "RFpalm", "LFdis", "LFmid", "LFprox", "LFpalm", "THdis", "THprox", "THpalm",
    ];
    // 57 five-region configurations (five regions spaced 1, 2 or 3 apart around the catalog), the
    // same on both objects; the golf ball's region effects are the tennis ball's reversed.
    let mut csv = String::from("config,object,seed,score\n");
    for stride in 1..=3 {
        for start in 0..19 {
            let regions: Vec<usize> = (0..5).map(|j| (start + j * stride) % 19).collect();
            let config = regions.iter().map(|r| NAMES[*r]).collect::<Vec<_>>().join("+");
            let noise = ((start * 7 + stride * 3) % 5) as f64 * 0.05;
            let tennis: f64 = regions.iter().map(|r| *r as f64 * 0.3).sum::<f64>() + noise;
            let golf: f64 = regions.iter().map(|r| (18 - r) as f64 * 0.3).sum::<f64>() + 2.0 - noise;
            csv.push_str(&format!("{config},tennis,0,{tennis}\n{config},golf,0,{golf}\n"));
        }
    }
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("two.csv");
    std::fs::write(&p, csv).expect("csv");
    let out = tactile().args(["importance", "--json", "--bootstrap", "99"]).arg(&p).output().expect("importance");
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let i = &v["interaction"];
    assert_eq!(i["objects"], serde_json::json!(["golf", "tennis"]), "{i}");
    assert_eq!(i["configs_used"], 57);
    assert!(i["p_value"].as_f64().expect("p") < 0.05, "opposite effects: {i}");
    let out = tactile().args(["importance", "--bootstrap", "99"]).arg(&p).output().expect("importance");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(
            "does importance depend on the object? 2 objects, 57 shared configurations: permutation p = 0.010"
        ),
        "{}",
        text(&out)
    );
}

#[test]
fn report_of_a_running_sweep_says_how_far_it_is_and_watch_follows_it_to_the_end() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = format!(
        "[sweep]\nname = \"live\"\nresults_dir = \"{}\"\njobs = 1\nseeds = [0]\n\n[budget]\nepochs = 30\nnum_envs = \
            2\ncheckpoint_every = 10\n\n[[object]]\nname = \"tennis\"\n\n[[design]]\nkind = \
            \"baselines\"\n\n[[config]]\nlabel = \"palm\"\nregions = [\"palm\"]\n",
        dir.path().join("results").display()
    );
    std::fs::write(dir.path().join("live.toml"), plan).expect("plan");
    let store = dir.path().join("results/live");
    let mut run = tactile_with_fake_worker("")
        .env("EPOCH_S", "0.1")
        .env("METRICS", "1")
        .arg("run")
        .arg(dir.path().join("live.toml"))
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let done = || {
        tactile()
            .args(["status", "--json"])
            .arg(&store)
            .output()
            .ok()
            .and_then(|o| serde_json::from_slice::<serde_json::Value>(&o.stdout).ok())
            .map_or(0, |v| v["runs"].as_array().map_or(0, |r| r.iter().filter(|r| r["status"] == "done").count()))
    };
    wait_until("the first run finishes", Duration::from_secs(60), || {
        store.join("index.sqlite").exists() && done() >= 1
    });
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "10"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "a store that is still running gets a report: {}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("of 3 runs done") && err.contains("still running"), "{err}");
    let html = std::fs::read_to_string(store.join("report/index.html")).expect("html");
    assert!(
        html.contains("of 3 runs done") && html.contains("The sweep is still running"),
        "the page says how far the sweep is"
    );
    // --watch writes it again as runs finish and stops when none is running or waiting.
    let watch = tactile()
        .args(["report", "--no-mujoco", "--bootstrap", "10", "--watch", "1"])
        .arg(&store)
        .output()
        .expect("watch");
    assert!(watch.status.success(), "{}", text(&watch));
    assert!(run.wait().expect("run").success());
    let html = std::fs::read_to_string(store.join("report/index.html")).expect("html");
    assert!(
        html.contains("3 of 3 runs done") && !html.contains("http-equiv=\"refresh\""),
        "the last report is complete and does not reload"
    );
    assert!(String::from_utf8_lossy(&watch.stderr).contains("3 of 3 runs done"), "{}", text(&watch));
}

/// A sweep with B1, B2 and three regimes, four seeds, run by the fake worker; every run's curve
/// rises to B1's level `10 + n_s` (a seed effect both configurations share) or B2's `10 + n_s +
/// gains[regime] + e`, so the report has a planted gain per regime to find.
fn regime_store(dir: &Path, name: &str, gains: [f64; 3]) -> PathBuf {
    let plan = format!(
        "[sweep]\nname = \"{name}\"\nresults_dir = \"{}\"\njobs = 2\nmax_attempts = 1\nseeds = [0, 1, 2, \
            3]\n\n[budget]\nepochs = 2\nnum_envs = 2\ncheckpoint_every = 1\n\n[[object]]\nname = \"tennis\"\n\n[[design]]\nkind = \"baselines\"\n\n[[regime]]\nlabel = \"clear\"\n\n[[regime]]\nlabel = \"noisy\"\ntask = {{ object_pos_noise_std = 0.01 }}\n\n[[regime]]\nlabel = \"blind\"\ntask = {{ obs_space = \"blind\" }}\n",
        dir.join("results").display()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, plan).expect("plan");
    let out = tactile_with_fake_worker("").env("EPOCH_S", "0.0").arg("run").arg(&path).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.join("results").join(name);
    let seed_effect = [0.8, -0.6, 0.3, -0.5];
    let extra = [0.1, -0.1, 0.05, -0.05];
    for run in run_dirs(&store) {
        let spec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("spec.json")).expect("spec")).expect("json");
        let regime =
            ["clear", "noisy", "blind"].iter().position(|g| spec["regime"] == *g).expect("every run has its regime");
        let seed = spec["seed"].as_u64().expect("seed") as usize;
        let touch = !spec["config"]["regions"].as_array().expect("regions").is_empty();
        let level = 10.0 + seed_effect[seed] + if touch { gains[regime] + extra[(seed + regime) % 4] } else { 0.0 };
        let lines: String = (1..=120)
            .map(|e| {
                format!(
                    "{{\"epoch\":{e},\"env_steps\":{},\"consecutive_successes\":{},\"episode_return\":0.0}}\n",
                    e * 32,
                    level * (1.0 - (-(e as f64) / 10.0).exp())
                )
            })
            .collect();
        std::fs::write(run.join("metrics.jsonl"), lines).expect("metrics");
    }
    store
}

#[test]
fn a_regime_sweep_answers_whether_the_touch_gain_grows_as_vision_degrades() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = regime_store(dir.path(), "regimes", [0.0, 1.0, 2.0]);
    let status = crate::util::status_json(&store);
    let regimes: Vec<&str> =
        status["runs"].as_array().expect("runs").iter().map(|r| r["regime"].as_str().expect("a regime")).collect();
    assert_eq!(regimes.iter().filter(|g| **g == "blind").count(), 8, "status says each run's regime: {regimes:?}");
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "200"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("touch across regimes") && err.contains("the gain grows along the regimes"), "{err}");
    let rep = store.join("report");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rep.join("report.json")).expect("json")).expect("parses");
    let names: Vec<&str> = json["experiments"]
        .as_array()
        .expect("experiments")
        .iter()
        .map(|e| e["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["regimes/clear", "regimes/noisy", "regimes/blind"], "one experiment per regime, in plan order");
    let t = &json["regimes"][0];
    assert_eq!(t["label"], "B2");
    let rows = t["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 3);
    // Paired by seed the shared seed effect cancels: each gain is the planted one plus the mean of
    // four of `extra`, which is 0.
    for (row, want) in rows.iter().zip([0.0, 1.0, 2.0]) {
        let gain = row["paired"]["mean"].as_f64().expect("gain");
        assert!((gain - want).abs() < 0.02, "{row}");
        assert_eq!(row["paired_seeds"].as_array().expect("seeds").len(), 4);
        let (plo, phi) = (row["paired"]["ci"][0].as_f64().expect("lo"), row["paired"]["ci"][1].as_f64().expect("hi"));
        let (wlo, whi) = (row["welch"][1][0].as_f64().expect("lo"), row["welch"][1][1].as_f64().expect("hi"));
        assert!(phi - plo < (whi - wlo) / 3.0, "pairing removes the seed effect: {row}");
    }
    let slope = t["trend"]["slope"].as_f64().expect("slope");
    assert!((slope - 1.0).abs() < 0.02, "{t}");
    assert!(
        t["trend"]["ci"][0].as_f64().expect("lo") > 0.5 && t["trend"]["test"]["p_value"].as_f64().expect("p") < 0.01,
        "{t}"
    );
    for f in [
        "touch_regimes.csv",
        "touch_regimes.md",
        "touch_regimes.tex",
        "touch_trend.csv",
        "regimes_regimes_tennis_B2.svg",
    ] {
        assert!(
            rep.join(f).exists(),
            "{f} missing: {:?}",
            std::fs::read_dir(&rep).expect("report dir").flatten().map(|e| e.file_name()).collect::<Vec<_>>()
        );
    }
    let csv = std::fs::read_to_string(rep.join("touch_regimes.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 1 + 3, "{csv}");
    assert!(csv.lines().nth(3).expect("row 3").starts_with("regimes,tennis,B2,blind,"), "{csv}");
    let html = std::fs::read_to_string(rep.join("index.html")).expect("html");
    assert!(html.contains("Touch across regimes (regimes, B2)"), "the answer leads with the comparison across regimes");

    // Published as docs/results/<plan>/store holds it (plan copies and each run's spec.json,
    // result.json and metrics.jsonl; no index, no checkpoints), the report rebuilds the same numbers.
    let published = dir.path().join("published");
    copy_tree(&store.join("plans"), &published.join("plans"));
    for run in run_dirs(&store) {
        let to = published.join("runs").join(run.file_name().expect("name"));
        std::fs::create_dir_all(&to).expect("mkdir");
        for f in ["spec.json", "result.json", "metrics.jsonl"] {
            std::fs::copy(run.join(f), to.join(f)).expect("copy");
        }
    }
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "200"]).arg(&published).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no index: rebuilding it from the run folders"),
        "{}",
        text(&out)
    );
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(published.join("report/report.json")).expect("json"))
            .expect("parses");
    assert_eq!(again["regimes"], json["regimes"], "the published runs give the same answer");

    // No planted interaction: the same gain everywhere is not a trend.
    let flat = regime_store(dir.path(), "flat", [1.0, 1.0, 1.0]);
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "200"]).arg(&flat).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not told apart from none"), "{}", text(&out));

    // The pilot's noise sizes a plan: B2 - B1 with one seed (the study's design) against four.
    let study = dir.path().join("one-seed.toml");
    std::fs::write(
        &study,
        "[sweep]\nname = \"one\"\nseeds = [0]\n\n[budget]\nepochs = 2\n\n[[object]]\nname = \
        \"tennis\"\n\n[[design]]\nkind = \"baselines\"\n\n[[design]]\nkind = \"subsets\"\nk = 5\ncount = 24\n",
    )
    .expect("plan");
    let out = tactile()
        .args(["plan", "check", "--json", "--effect", "0.5", "--pilot"])
        .arg(&store)
        .arg(&study)
        .output()
        .expect("check");
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let p = &v["power"];
    // The pooled seed sd, by hand: B1 cells have sd(seed_effect); B2 cells sd(seed_effect + extra
    // in the regime's order); pooled over the six cells of 4 seeds.
    let sd = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    let s = [0.8, -0.6, 0.3, -0.5];
    let e = [0.1, -0.1, 0.05, -0.05];
    let mut ss = 3.0 * 3.0 * sd(&s).powi(2);
    for g in 0..3 {
        let v: Vec<f64> = (0..4).map(|k| s[k] + e[(k + g) % 4]).collect();
        ss += 3.0 * sd(&v).powi(2);
    }
    let sigma = (ss / 18.0).sqrt();
    let got = p["pilot"]["sigma"].as_f64().expect("sigma");
    assert!((got - sigma).abs() < 1e-3, "sigma {got} against {sigma} by hand: {p}");
    let one = p["two_configs"]["unpaired"].as_f64().expect("mde");
    assert!((one - (1.959_964 + 0.841_621) * sigma * 2f64.sqrt()).abs() < 1e-2, "{p}");
    assert!(
        p["two_configs"]["paired"].as_f64().expect("paired") < one / 3.0,
        "paired differences cancel the seed effect"
    );
    assert!(p["needs"]["seeds_unpaired"].as_u64().expect("n") > p["needs"]["seeds_paired"].as_u64().expect("n"));
    assert_eq!(p["regions"]["estimable"], 19);
    let text_out = tactile()
        .args(["plan", "check", "--pilot"])
        .arg(dir.path().join("nowhere"))
        .arg(&study)
        .output()
        .expect("check");
    assert_eq!(text_out.status.code(), Some(2), "a missing pilot store is bad input: {}", text(&text_out));
}

#[test]
fn a_report_into_a_users_folder_replaces_only_its_own_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = regime_store(dir.path(), "mine", [0.0, 1.0, 2.0]);
    let out = dir.path().join("paper");
    std::fs::create_dir_all(&out).expect("mkdir");
    // The user's own files, some with names a report could have written.
    for (name, body) in [
        ("heatmap_draft.svg", "<svg/>"),
        ("curves_by_hand.png", "png"),
        ("notes.txt", "mine"),
        ("report.json.bak", "{}"),
    ] {
        std::fs::write(out.join(name), body).expect("write");
    }
    let report = |out: &Path| {
        tactile()
            .args(["report", "--no-mujoco", "--bootstrap", "50", "--out"])
            .arg(out)
            .arg(&store)
            .output()
            .expect("report")
    };
    for round in 0..2 {
        let o = report(&out);
        assert!(o.status.success(), "round {round}: {}", text(&o));
        for (name, body) in [
            ("heatmap_draft.svg", "<svg/>"),
            ("curves_by_hand.png", "png"),
            ("notes.txt", "mine"),
            ("report.json.bak", "{}"),
        ] {
            assert_eq!(
                std::fs::read_to_string(out.join(name)).expect("kept"),
                body,
                "round {round}: {name} is the user's"
            );
        }
        assert!(out.join("index.html").exists() && out.join("touch_regimes.csv").exists());
        let manifest: Vec<String> =
            serde_json::from_str(&std::fs::read_to_string(out.join(".tactile-report.json")).expect("manifest"))
                .expect("list");
        assert!(
            manifest.contains(&"index.html".to_string()) && !manifest.contains(&"notes.txt".to_string()),
            "{manifest:?}"
        );
    }
    // A file of the user's where the report would write one of its own: an error naming it, and
    // nothing of the user's is touched.
    let other = dir.path().join("other");
    std::fs::create_dir_all(&other).expect("mkdir");
    std::fs::write(other.join("index.html"), "my page").expect("write");
    let o = report(&other);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("index.html exists and is not a file an earlier report wrote"), "{err}");
    assert_eq!(std::fs::read_to_string(other.join("index.html")).expect("kept"), "my page");
    // A clash halfway (the user's best_configs.md) stops the report there; once the user moves
    // the file, the next report replaces what the stopped one wrote.
    std::fs::remove_file(other.join("index.html")).expect("rm");
    std::fs::write(other.join("best_configs.md"), "my table").expect("write");
    let o = report(&other);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(other.join("best_configs.md")).expect("kept"), "my table");
    std::fs::rename(other.join("best_configs.md"), dir.path().join("moved.md")).expect("mv");
    let o = report(&other);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_design_that_identifies_no_region_draws_no_heat_map() {
    // The quickstart's design: B1, B2 and one 5-region configuration, one seed.
    let dir = tempfile::tempdir().expect("tmp");
    let plan = crate::util::write_plan(
        dir.path(),
        "thin",
        &[("B1", ""), ("B2", "\"fingertips\""), ("best", "\"THdis\", \"THprox\", \"THpalm\", \"RFdis\", \"MFdis\"")],
        "",
        3,
    );
    run_with_metrics(&plan);
    let store = dir.path().join("results/thin");
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "50"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let rep = store.join("report");
    let names: Vec<String> = std::fs::read_dir(&rep)
        .expect("report dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names.iter().any(|n| n.starts_with("heatmap_") || n.starts_with("ranking_")),
        "no heat map or ranking from two configurations: {names:?}"
    );
    let html = std::fs::read_to_string(rep.join("index.html")).expect("html");
    assert!(
        html.contains("rest on one or two configurations each")
            && html.contains("FFdis (1)")
            && html.contains("THpalm (1)"),
        "the warning names each region's count"
    );
    assert!(
        !html.contains("residual sd NaN") && !html.contains("% of the minimum"),
        "no statistic of a saturated model"
    );
    let curves = std::fs::read_to_string(rep.join("curves_thin.svg")).expect("curves");
    assert!(
        curves.contains("best (") && curves.contains("B1 (") && curves.contains("B2 ("),
        "every configuration of a small experiment is drawn: {curves}"
    );
}

#[test]
fn two_stores_of_one_sweep_name_never_share_a_figure() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = crate::util::write_plan(dir.path(), "twin", &[("B1", ""), ("B2", "\"fingertips\"")], "", 3);
    run_with_metrics(&plan);
    copy_tree(&dir.path().join("results/twin"), &dir.path().join("results/twin-copy"));
    let out = tactile()
        .args(["report", "--no-mujoco", "--bootstrap", "20"])
        .arg(dir.path().join("results"))
        .output()
        .expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("results/report/report.json")).expect("json"))
            .expect("parses");
    let names: Vec<&str> = json["experiments"]
        .as_array()
        .expect("experiments")
        .iter()
        .map(|e| e["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["twin", "twin (twin-copy)"]);
    let rep = dir.path().join("results/report");
    assert!(
        rep.join("curves_twin.svg").exists() && rep.join("curves_twin__twin-copy_.svg").exists(),
        "{:?}",
        std::fs::read_dir(&rep).expect("report dir").flatten().map(|e| e.file_name()).collect::<Vec<_>>()
    );
}

#[test]
fn the_published_touch_regimes_report_is_what_its_runs_give() {
    // docs/results/touch-regimes holds the report and the runs it came from; the answer the README
    // quotes must come back from those runs.
    let (ours, theirs) = published_report("touch-regimes", &["--curves", "B1,B2,all19"]);
    assert_eq!(ours["regimes"], theirs["regimes"], "the comparison across regimes");
    assert_eq!(ours["headlines"], theirs["headlines"], "every regime's answer");
    let gains: Vec<f64> = ours["regimes"][0]["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| r["paired"]["mean"].as_f64().expect("gain"))
        .collect();
    let rounded: Vec<String> = gains.iter().map(|g| format!("{g:+.2}")).collect();
    assert_eq!(rounded, ["-0.68", "-0.38", "-0.15"], "the README quotes these");
}

#[test]
fn the_published_sensing_report_is_what_its_runs_give() {
    // docs/results/sensing-fingertips holds the report and the runs it came from; the answer its
    // README quotes must come back from those runs.
    let (ours, theirs) = published_report("sensing-fingertips", &[]);
    assert_eq!(ours["sensing"], theirs["sensing"], "the comparison of the sensing models");
    assert_eq!(ours["headlines"], theirs["headlines"], "every model's answer");
    let s = &ours["sensing"][0];
    let b2 = s["configs"].as_array().expect("configs").iter().find(|c| c["label"] == "B2").expect("B2");
    let gains: Vec<String> = b2["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            format!(
                "{} {:+.2}",
                r["model"].as_str().expect("model"),
                r["gain"]["paired"]["mean"].as_f64().expect("gain")
            )
        })
        .collect();
    assert_eq!(gains, ["wrench6 +0.09", "force3 +0.58", "normal +0.27", "binary +0.36"], "the README quotes these");
    let t = &s["ranking"]["interaction"];
    assert_eq!(
        format!("{:.2} {:.3}", t["f"].as_f64().expect("f"), t["test"]["p_value"].as_f64().expect("p")),
        "1.34 0.261"
    );
}

/// The `report.json` that `tactile report --no-mujoco ARGS` makes from the runs published in
/// `docs/results/NAME/store` (copied, so the store's index is rebuilt from its folders), and the
/// published `report.json`.
fn published_report(name: &str, args: &[&str]) -> (serde_json::Value, serde_json::Value) {
    let published = root().join("docs/results").join(name);
    let dir = tempfile::tempdir().expect("tmp");
    let store = dir.path().join("store");
    copy_tree(&published.join("store/plans"), &store.join("plans"));
    for run in std::fs::read_dir(published.join("store/runs")).expect("runs").flatten() {
        copy_tree(&run.path(), &store.join("runs").join(run.file_name()));
    }
    let out = tactile()
        .args(["report", "--no-mujoco"])
        .args(args)
        .arg("--out")
        .arg(dir.path().join("rep"))
        .arg(&store)
        .output()
        .expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).expect("report.json")).expect("json")
    };
    (read(&dir.path().join("rep/report.json")), read(&published.join("report.json")))
}

/// Run `plan` with the fake worker at no cost per epoch, writing `metrics.jsonl`.
fn run_with_metrics(plan: &Path) {
    let out = tactile_with_fake_worker("")
        .env("EPOCH_S", "0.0")
        .env("METRICS", "1")
        .arg("run")
        .arg(plan)
        .output()
        .expect("run");
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
fn a_sensing_sweep_compares_the_models_with_costs_and_says_what_it_cannot_rank() {
    let dir = tempfile::tempdir().expect("tmp");
    let plan = format!(
        "[sweep]\nname = \"sensing\"\nresults_dir = \"{}\"\njobs = 2\nmax_attempts = 1\nseeds = [0, 1, 2, 3]\n\n\
         [budget]\nepochs = 2\nnum_envs = 2\ncheckpoint_every = 1\n\n[[object]]\nname = \"tennis\"\n\n\
         [[design]]\nkind = \"baselines\"\n\n[[sensing]]\nencoding = \"wrench6\"\ncost = 10\n\n\
         [[sensing]]\nencoding = \"force3\"\ncost = 4\n\n[[sensing]]\nencoding = \"binary\"\ncost = 1\n",
        dir.path().join("results").display()
    );
    let path = dir.path().join("sensing.toml");
    std::fs::write(&path, plan).expect("plan");
    let out = tactile_with_fake_worker("").env("EPOCH_S", "0.0").arg("run").arg(&path).output().expect("run");
    assert!(out.status.success(), "{}", text(&out));
    let store = dir.path().join("results").join("sensing");
    let runs = run_dirs(&store);
    assert_eq!(runs.len(), 4 * (1 + 3), "B1 once per seed, B2 under each of three models");
    let status = crate::util::status_json(&store);
    let models: Vec<Option<&str>> =
        status["runs"].as_array().expect("runs").iter().map(|r| r["sensing"].as_str()).collect();
    assert_eq!(models.iter().filter(|m| **m == Some("binary")).count(), 4, "status says each run's model: {models:?}");
    assert_eq!(models.iter().filter(|m| m.is_none()).count(), 4, "B1 has none: {models:?}");
    // B2 gains 2.0 over B1 with the six-axis sensor, 1.9 with the three-axis one, 0.2 with a switch.
    let gains = [("wrench6", 2.0), ("force3", 1.9), ("binary", 0.2)];
    let seed_effect = [0.8, -0.6, 0.3, -0.5];
    let extra = [0.02, -0.02, 0.01, -0.01];
    for run in runs {
        let spec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("spec.json")).expect("spec")).expect("json");
        let seed = spec["seed"].as_u64().expect("seed") as usize;
        let gain = match spec["sensing"].as_str() {
            Some(m) => {
                assert_eq!(spec["task"]["tactile_encoding"], m, "the model's settings are the run's");
                gains.iter().find(|g| g.0 == m).expect("a planned model").1 + extra[seed]
            }
            None => {
                assert!(spec["config"]["regions"].as_array().expect("regions").is_empty(), "only B1 has no model");
                0.0
            }
        };
        let level = 10.0 + seed_effect[seed] + gain;
        let lines: String = (1..=120)
            .map(|e| {
                format!(
                    "{{\"epoch\":{e},\"env_steps\":{},\"consecutive_successes\":{},\"episode_return\":0.0}}\n",
                    e * 32,
                    level * (1.0 - (-(e as f64) / 10.0).exp())
                )
            })
            .collect();
        std::fs::write(run.join("metrics.jsonl"), lines).expect("metrics");
    }
    let out = tactile().args(["report", "--no-mujoco", "--bootstrap", "200"]).arg(&store).output().expect("report");
    assert!(out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sensing models:"), "{err}");
    assert!(!err.contains("partial"), "B1's runs are every model's and counted once: {err}");
    let rep = store.join("report");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rep.join("report.json")).expect("json")).expect("parses");
    let names: Vec<&str> = json["experiments"]
        .as_array()
        .expect("experiments")
        .iter()
        .map(|e| e["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["sensing/wrench6", "sensing/force3", "sensing/binary"], "one experiment per model, plan order");
    let s = &json["sensing"][0];
    assert_eq!(s["reference"], "wrench6");
    let b2 = &s["configs"][0];
    assert_eq!(b2["label"], "B2");
    let rows = b2["rows"].as_array().expect("rows");
    for (row, (model, want)) in rows.iter().zip(gains) {
        assert_eq!(row["model"], model);
        let gain = row["gain"]["paired"]["mean"].as_f64().expect("gain");
        assert!((gain - want).abs() < 0.03, "{row}");
    }
    assert_eq!(rows[0]["cost"], 50.0, "five fingertips at 10");
    // The tolerance is 10 % of wrench6's score (about 1.2): force3 is 0.1 below, binary 1.8.
    assert_eq!(rows[1]["within_tolerance"], true, "{}", rows[1]);
    assert_eq!(rows[2]["within_tolerance"], false, "{}", rows[2]);
    assert_eq!(b2["cheapest"], "force3");
    let front: Vec<String> = s["pareto"]
        .as_array()
        .expect("pareto")
        .iter()
        .filter(|p| p["on_front"] == true)
        .map(|p| format!("{} {}", p["label"].as_str().unwrap_or(""), p["model"].as_str().unwrap_or("-")))
        .collect();
    assert_eq!(front, ["B1 -", "B2 binary", "B2 force3", "B2 wrench6"], "every step up in cost buys score here");
    assert!(s["ranking"].is_null());
    assert!(s["ranking_problem"].as_str().expect("why").contains("identifies 0 centred region effect"), "{s}");
    for f in [
        "sensing_models.csv",
        "sensing_models.md",
        "sensing_ranking.csv",
        "sensing_sensing_tennis_B2.svg",
        "pareto_sensing_tennis.svg",
    ] {
        assert!(rep.join(f).exists(), "{f} missing");
    }
    let html = std::fs::read_to_string(rep.join("index.html")).expect("page");
    assert!(
        html.contains("Sensing models (sensing, tennis)") && html.contains("The cheapest model shown to be within"),
        "the answer leads the page"
    );
}
