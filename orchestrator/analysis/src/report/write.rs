//! The report written: Markdown, CSV and LaTeX tables in the study's layouts, SVG and PNG
//! figures, one self-contained HTML page and a JSON file, all from the model
//! ([`super::findings`]).

use super::analyse::{STUDY_MIN_CONFIGS, heat_regions, pictures_supported};
use super::findings::{ExperimentReport, ExtraImage, Progress, Report, SweepInteraction, Table, f2};
use super::page::{self, PageOptions};
use super::regimes;
use super::sensing;
use crate::claims::Speedup;
use crate::curve;
use crate::importance::{self, Importance, Observation};
use crate::plots::{self, CurveLine, CurvePlot, HeatMap, RankPlot, RankRow, esc};
use crate::sweep::slug;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tactile_core::TactileConfig;
use tactile_core::regions::{self, REGION_COUNT};

/// What the regions felt, in words (`task.touch`).
fn touch_sentence(touch: Option<&str>) -> String {
    match touch {
        Some("skin") => "The regions felt every contact on their skin (task.touch = skin), finger on finger and \
            finger on palm included: importance partly measures what the hand feels of itself."
            .into(),
        Some("object") | Some("object_native") => {
            format!("The regions felt the object only (task.touch = {}).", touch.unwrap_or_default())
        }
        Some(other) => format!("task.touch = {other}."),
        None => "What the regions felt is not recorded (no readable spec.json).".into(),
    }
}

/// File-name prefixes of what a report writes: in a folder without a manifest that the report
/// owns (the default `STORE/report` of earlier versions), [`clean`] takes these for its own.
pub const OUTPUT_PREFIXES: [&str; 17] = [
    "table1.",
    "table2.",
    "table2_additive.",
    "best_configs.",
    "heatmap_",
    "curves_",
    "ranking_",
    "hand_",
    "forces_",
    "report.json",
    "touch_regimes.",
    "touch_trend.",
    "regimes_",
    "sensing_",
    "pareto_",
    "selection_",
    "index.html",
];

/// The manifest a report leaves in its folder: the names of every file it wrote, so that the next
/// report replaces those and nothing else.
pub const MANIFEST: &str = ".tactile-report.json";

/// The files an earlier report wrote into `dir`: its manifest's list; without a manifest, in a
/// folder the report owns (`owned`: the default `STORE/report`), the files its prefixes name;
/// else none.
pub fn previous_outputs(dir: &Path, owned: bool) -> Result<Vec<String>, String> {
    let manifest = dir.join(MANIFEST);
    match std::fs::read_to_string(&manifest) {
        Ok(text) => serde_json::from_str::<Vec<String>>(&text).map_err(|e| {
            format!("{}: not a report manifest ({e}): remove it, or choose another --out", manifest.display())
        }),
        Err(_) if !owned => Ok(Vec::new()),
        Err(_) => {
            let Ok(entries) = std::fs::read_dir(dir) else { return Ok(Vec::new()) };
            Ok(entries
                .flatten()
                .filter(|e| e.path().is_file())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| OUTPUT_PREFIXES.iter().any(|p| n.starts_with(p)))
                .collect())
        }
    }
}

/// Remove what an earlier report wrote into `dir` ([`previous_outputs`]), so that a report never
/// shows a stale table or figure; a file it did not write is never touched.
pub fn clean(dir: &Path, owned: bool) -> Result<(), String> {
    for name in previous_outputs(dir, owned)? {
        // A manifest names files, never paths: a name with a separator is not ours to remove.
        if name.contains('/') || name.contains('\\') || name == ".." {
            continue;
        }
        let p = dir.join(&name);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|err| format!("{}: {err}", p.display()))?;
        }
    }
    let _ = std::fs::remove_file(dir.join(MANIFEST));
    Ok(())
}

/// An error naming `path` if it exists: after [`clean`], a file there is someone else's.
pub fn refuse_clash(path: &Path) -> Result<(), String> {
    if path.exists() {
        return Err(format!(
            "{} exists and is not a file an earlier report wrote (no report manifest lists it): a report replaces \
                only its own files; move it, or choose another --out",
            path.display()
        ));
    }
    Ok(())
}

/// The files of a report, written atomically into its folder as the page is assembled.
struct Output<'a> {
    dir: &'a Path,
    /// Written so far, relative to `dir`.
    files: Vec<String>,
    /// The page's body so far.
    html: String,
    /// Per experiment, the figure shown beside its answer.
    lead: Vec<(String, String)>,
    /// What could not be made (shown in the details).
    problems: Vec<String>,
    /// The curves' moving-average window (epochs).
    window: usize,
}

impl Output<'_> {
    /// Write `name` (atomically: a temporary file renamed over it); a file of that name this
    /// report did not write is an error.
    fn put(&mut self, name: &str, bytes: &[u8]) -> Result<(), String> {
        let p = self.dir.join(name);
        if !self.files.iter().any(|f| f == name) {
            refuse_clash(&p)?;
        }
        let tmp = self.dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, bytes)
            .and_then(|_| std::fs::rename(&tmp, &p))
            .map_err(|e| format!("{}: {e}", p.display()))?;
        self.files.push(name.to_string());
        Ok(())
    }

    /// Write `t` as `name.md`, `name.csv` and `name.tex` (booktabs), and add it to the page.
    fn table(&mut self, name: &str, t: &Table) -> Result<(), String> {
        self.put(&format!("{name}.md"), t.to_markdown().as_bytes())?;
        self.put(&format!("{name}.csv"), t.to_csv().as_bytes())?;
        self.put(&format!("{name}.tex"), t.to_latex().as_bytes())?;
        self.html.push_str(&t.to_html());
        Ok(())
    }

    /// Write `svg` as `name.svg` and, rendered by resvg, `name.png`, and add it to the page with
    /// `caption`; returns the page's HTML of it.
    fn figure(&mut self, name: &str, svg: &str, caption: &str) -> Result<String, String> {
        self.put(&format!("{name}.svg"), svg.as_bytes())?;
        match plots::png(svg) {
            Ok(png) => self.put(&format!("{name}.png"), &png)?,
            Err(e) => {
                if !self.problems.iter().any(|p| p.starts_with("PNG figures")) {
                    self.problems.push(format!("PNG figures not written: {e}"));
                }
            }
        }
        let html = page::figure(&page::inline_svg(svg), caption);
        self.html.push_str(&html);
        Ok(html)
    }
}

/// Write the report into `dir` (created); returns the files written, relative to `dir`. The page
/// opens with the answer of every experiment, then the tables and figures, then the details.
pub fn write(
    dir: &Path,
    report: &Report,
    extra: &[ExtraImage],
    notes: &[String],
    opts: &PageOptions,
) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for name in ["index.html", "report.json"] {
        refuse_clash(&dir.join(name))?;
    }
    let mut out = Output {
        dir,
        files: Vec::new(),
        html: String::from("<section id=\"results\"><h2>Tables and figures</h2>\n"),
        lead: Vec::new(),
        problems: Vec::new(),
        window: report.options.window,
    };
    let written = write_into(&mut out, report, extra, notes, opts);
    // The manifest lists what was written even when a clash stopped the report halfway, so that
    // the next report replaces those files and only those.
    let mut manifest = out.files.clone();
    if written.is_ok() {
        for x in extra {
            if let Some(n) = x.path.file_name().map(|n| n.to_string_lossy().into_owned()) {
                manifest.push(format!("{n}.json"));
                manifest.push(n);
            }
        }
    }
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| e.to_string())?;
    std::fs::write(dir.join(MANIFEST), text).map_err(|e| format!("{}: {e}", dir.join(MANIFEST).display()))?;
    written.map(|_| out.files)
}

fn write_into(
    out: &mut Output<'_>,
    report: &Report,
    extra: &[ExtraImage],
    notes: &[String],
    opts: &PageOptions,
) -> Result<(), String> {
    if let Some(t1) = &report.table1 {
        out.table("table1", t1)?;
    } else {
        out.html
            .push_str("<p class=\"note\">Table I: no experiment holds the latitude groups (design `latitude`).</p>\n");
    }
    if report.table2.header.len() > 1 {
        out.table("table2", &report.table2)?;
        out.table("table2_additive", &report.table2_additive)?;
    } else {
        out.html.push_str(
            "<p class=\"note\">Table II: no experiment has an importance design (`subsets`, \
            `fixed-plus` or `adaptive`), so there is no column to show.</p>\n",
        );
    }
    out.table("best_configs", &report.table_best)?;
    let mut regime_lead = String::new();
    if !report.regimes.is_empty() {
        out.html.push_str("<h3 id=\"regimes\">Touch across regimes</h3>\n");
        out.table("touch_regimes", &regimes::table(&report.regimes))?;
        out.table("touch_trend", &regimes::trend_table(&report.regimes))?;
        for t in &report.regimes {
            let svg = plots::ranking(&regimes::forest(t, &report.options.score.meaning(report.options.window)));
            let name = format!("regimes_{}", slug(&format!("{}_{}_{}", t.sweep, t.object, t.label)));
            let html = out.figure(&name, &svg, &format!("{} - B1 in every regime, paired by seed", t.label))?;
            let _ = writeln!(
                regime_lead,
                "<p><b>Touch across regimes ({}, {})</b> {}</p>{html}",
                esc(&t.sweep),
                esc(&t.label),
                esc(&t.sentence)
            );
        }
    }
    if !report.sensing.is_empty() {
        out.html.push_str("<h3 id=\"sensing\">Sensing models</h3>\n");
        out.table("sensing_models", &sensing::table(&report.sensing))?;
        out.table("sensing_ranking", &sensing::ranking_table(&report.sensing))?;
        if report.sensing.iter().any(|s| s.ranking.is_some()) {
            out.table("sensing_regions", &sensing::regions_table(&report.sensing))?;
        }
        let meaning = report.options.score.meaning(report.options.window);
        for s in &report.sensing {
            let mut figures = String::new();
            for c in &s.configs {
                let svg = plots::ranking(&sensing::forest(s, c, &meaning));
                let name = format!("sensing_{}", slug(&format!("{}_{}_{}", s.sweep, s.object, c.label)));
                figures +=
                    &out.figure(&name, &svg, &format!("{} - B1 under each sensing model, paired by seed", c.label))?;
            }
            if !s.pareto.is_empty() {
                let svg = plots::cost_score(&sensing::cost_plot(s, &meaning));
                let name = format!("pareto_{}", slug(&format!("{}_{}", s.sweep, s.object)));
                figures += &out.figure(&name, &svg, "Sensor cost against score, with the Pareto front")?;
            }
            let items: String =
                sensing::lines(s).iter().map(|l| format!("<li>{}.</li>", esc(l))).collect::<Vec<_>>().join("\n");
            let _ = writeln!(
                regime_lead,
                "<p><b>Sensing models ({}, {})</b>, reference {}:</p>\n<ul>\n{items}\n</ul>{figures}",
                esc(&s.sweep),
                esc(&s.object),
                esc(&s.reference)
            );
        }
    }
    for e in &report.experiments {
        write_experiment(out, e, extra)?;
    }
    out.html.push_str("</section>\n");
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    out.put("report.json", json.as_bytes())?;
    let lead = std::mem::take(&mut out.lead);
    let headlines =
        page::headline_section(report, &|e| lead.iter().find(|(n, _)| *n == e.name).map(|(_, h)| h.clone()));
    let mut answer = regime_lead + &headlines;
    for i in &report.interactions {
        let _ = writeln!(
            answer,
            "<p><b>Does importance depend on the object? ({})</b> {}</p>",
            esc(&i.sweep),
            esc(&interaction_sentence(i))
        );
    }
    let mut all_notes = notes.to_vec();
    all_notes.extend(out.problems.iter().cloned());
    let details = intro_html(report) + &page::details_section(report, &all_notes, opts);
    let title = format!(
        "Where touch matters: {}",
        report
            .experiments
            .iter()
            .map(|e| e.sweep.as_str())
            .fold(Vec::<&str>::new(), |mut v, s| {
                if !v.contains(&s) {
                    v.push(s)
                }
                v
            })
            .join(", ")
    );
    let refresh = opts.refresh_s.filter(|_| Progress::total(&report.experiments).in_progress());
    let results = std::mem::take(&mut out.html);
    let html = page::document(
        &title,
        &page::status_line(report, opts),
        &[
            ("answer", "The answer", answer),
            ("results", "Tables and figures", results),
            ("details", "Details", details),
        ],
        refresh,
    );
    out.put("index.html", html.as_bytes())?;
    Ok(())
}

/// The missing runs, for the details.
fn intro_html(report: &Report) -> String {
    let mut html = String::new();
    let _ = writeln!(
        html,
        "<p>Score: <b>{}</b>, {}. Region importance: the study's estimator and an additive model with {} bootstrap \
            replicates (top-k: {}), on the runs of importance designs (subsets, fixed-plus, adaptive).</p>",
        report.options.score.as_str(),
        esc(&report.options.score.meaning(report.options.window)),
        report.options.importance.bootstrap,
        report.options.importance.top_k
    );
    if report.partial {
        html.push_str("<div class=\"warn\"><b>Partial report.</b> Missing runs:<ul>");
        for e in report.experiments.iter().filter(|e| !e.missing.is_empty()) {
            let missing = e
                .missing
                .iter()
                .map(|m| format!("{} seed {} ({})", m.label, m.seed, m.reason))
                .collect::<Vec<_>>()
                .join("; ");
            let _ = write!(
                html,
                "<li>{}: {} of {} runs used; missing: {}</li>",
                esc(&e.name),
                e.runs_used,
                e.runs_planned,
                esc(&missing)
            );
        }
        html.push_str("</ul></div>");
    }
    html
}

/// The interaction test of a sweep in words.
pub fn interaction_sentence(i: &SweepInteraction) -> String {
    match (&i.test, &i.problem) {
        (Some(t), _) => format!(
            "{} objects ({}), {} shared configurations: permutation p = {} ({} permutations of the object labels \
                within each configuration){}; {:.0} % of the region-explained variation is object-specific. The test asks {}.",
            t.objects.len(),
            t.objects.join(", "),
            t.configs_used,
            f2(t.p_value, 3),
            t.permutations,
            t.f.map_or(String::new(), |f| format!(", F = {f:.2}")),
            t.object_specific_share * 100.0,
            t.tests
        ),
        (None, Some(p)) => format!("not tested: {p}"),
        _ => "not tested".into(),
    }
}

/// One experiment's section: its configurations, coverage, importance with heat maps,
/// learning curves and the images made elsewhere.
fn write_experiment(out: &mut Output<'_>, e: &ExperimentReport, extra: &[ExtraImage]) -> Result<(), String> {
    let slug = slug(&e.name);
    let _ = writeln!(
        out.html,
        "<h3 id=\"exp-{}\">{} (object: {})</h3><p>{} of {} runs used. {}{}</p>",
        page::anchor(&e.name),
        esc(&e.name),
        esc(&e.object),
        e.runs_used,
        e.runs_planned,
        esc(&touch_sentence(e.touch.as_deref())),
        if e.notes.is_empty() {
            String::new()
        } else {
            format!(" <a href=\"#details-{}\">Notes on these numbers</a>.", page::anchor(&e.name))
        }
    );
    out.html.push_str(&configs_table(e).to_html());
    if let Some(t) = &e.speed_target {
        let _ = writeln!(
            out.html,
            "<p>Speed-up: B1's mean smoothed curve starts at {:.2} and ends at {:.2} (mean of its last {:.0} %); the \
                target, {:.0} % of that rise, is {:.2}, which B1 reaches at epoch {} of {}. A configuration's speed-up is B1's epochs to the target over its own (&gt; N: never within its N epochs, so the speed-up is below B1's epochs over N); the interval is a percentile bootstrap (see each configuration's interval method in report.json).</p>",
            t.start,
            t.end,
            curve::TAIL_SHARE * 100.0,
            t.share * 100.0,
            t.level,
            t.baseline_epochs,
            t.epochs
        );
    }
    if let Some(imp) = &e.importance {
        write_importance(out, e, imp, &slug)?;
    }
    write_selection(out, e, &slug)?;
    if !e.curves.is_empty() {
        let lines: Vec<CurveLine> = e
            .curves
            .iter()
            .map(|c| CurveLine { label: c.label.clone(), seeds: c.seeds, mean: c.mean.clone(), band: c.band.clone() })
            .collect();
        let plot = CurvePlot {
            title: format!("{}: learning curves", e.name),
            y_label: format!("consecutive successes (moving average of {} epochs)", out.window),
            band_meaning: "Lines: the mean over seeds of each run's smoothed curve; bands: its 95 % t-interval over \
                seeds, epoch by epoch (none with one seed)."
                .into(),
            lines,
        };
        out.figure(
            &format!("curves_{slug}"),
            &plots::curves(&plot),
            "Learning curves: the mean over seeds with a 95 \
            % band; B1 (no touch) and B2 (fingertips) are always drawn where they finished.",
        )?;
    }
    for x in extra.iter().filter(|x| x.experiment == e.name) {
        match hand_figure(out, x) {
            Ok(html) => {
                out.html.push_str(&html);
                if x.lead {
                    out.lead.retain(|(n, _)| *n != e.name);
                    out.lead.push((e.name.clone(), html));
                }
            }
            Err(err) => {
                let _ = write!(out.html, "<p class=\"note\">{}: {}</p>", esc(&x.caption), esc(&err));
            }
        }
    }
    Ok(())
}

/// A rendered hand (`x.path`, with where its regions are in `x.path` + `.json`) with its labels
/// and colour bar, written as `x.name.svg` and `x.name.png`; returns its HTML for the page. A
/// render of a run's forces names, in its caption, the episodes it averages.
fn hand_figure(out: &mut Output<'_>, x: &ExtraImage) -> Result<String, String> {
    let png = std::fs::read(&x.path).map_err(|e| e.to_string())?;
    let side_path = PathBuf::from(format!("{}.json", x.path.display()));
    let side: serde_json::Value =
        std::fs::read_to_string(&side_path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
    let caption = match (side["steps"].as_u64(), side["episodes"].as_array()) {
        (Some(steps), Some(files)) if !files.is_empty() => {
            let names: Vec<&str> = files.iter().filter_map(|f| f.as_str()).collect();
            format!(
                "{}, over the {steps} steps of its {} recorded evaluation episode{} ({})",
                x.caption,
                names.len(),
                if names.len() == 1 { "" } else { "s" },
                names.join(", ")
            )
        }
        _ => x.caption.clone(),
    };
    let size = side["size"]
        .as_array()
        .map(|v| (v[0].as_u64().unwrap_or(0) as u32, v[1].as_u64().unwrap_or(0) as u32))
        .filter(|s| s.0 > 0 && s.1 > 0);
    let Some(size) = size else {
        return Ok(page::figure(&page::png_img(&png, &caption), &caption));
    };
    let range =
        side["range"].as_array().map_or((0.0, 1.0), |r| (r[0].as_f64().unwrap_or(0.0), r[1].as_f64().unwrap_or(1.0)));
    let on_scale = |v: f64| range.0 + v * (range.1 - range.0);
    let labels = regions::names()
        .filter_map(|n| {
            let at = side["regions"][n].as_array()?;
            let value = side["values"][n].as_f64().map(on_scale);
            let ci = x.intervals.get(n).map(|&(lo, hi)| (on_scale(lo), on_scale(hi)));
            Some(plots::HandLabel { name: n.to_string(), at: (at[0].as_f64()?, at[1].as_f64()?), value, ci })
        })
        .collect();
    let fig = plots::HandImage {
        title: caption.clone(),
        scale: side["scale"].as_str().unwrap_or(&x.scale).to_string(),
        with_bar: true,
        range,
        png,
        size,
        labels,
    };
    match plots::hand_image(&fig) {
        Ok((svg, png)) => {
            out.put(&format!("{}.svg", x.name), svg.as_bytes())?;
            out.put(&format!("{}.png", x.name), &png)?;
            let width = f64::from(size.0) / f64::from(plots::PNG_SCALE) + 40.0;
            Ok(page::figure(&page::png_img_at(&png, &caption, width.max(plots::HAND_FIGURE_WIDTH)), &caption))
        }
        Err(e) => {
            out.problems.push(format!("{caption}: labels not added ({e})"));
            Ok(page::figure(&page::png_img(&fig.png, &caption), &caption))
        }
    }
}

/// Greedy selection and the Pareto front ([`crate::adaptive::greedy_front`]): the best set of
/// every size the additive model predicts, fitted on the configuration means, with the sizes the
/// design identifies predicted and the front of predicted score against sensor count marked.
fn write_selection(out: &mut Output<'_>, e: &ExperimentReport, slug: &str) -> Result<(), String> {
    let obs: Vec<Observation> = e
        .configs
        .iter()
        .filter_map(|c| Some(Observation { config: TactileConfig::parse_id(&c.config)?, seed: 0, score: c.score }))
        .filter(|o| !o.config.is_empty() && o.score.is_finite())
        .collect();
    let pool: Vec<usize> = (0..REGION_COUNT).collect();
    let front = crate::adaptive::greedy_front(&obs, &pool, TactileConfig::NONE);
    if front.is_empty() {
        return Ok(());
    }
    let rows = front
        .iter()
        .map(|s| {
            vec![
                s.count.to_string(),
                s.regions.join(" "),
                s.predicted.map_or_else(|| "not identified".to_string(), |v| format!("{v:.3}")),
                s.interval.map_or_else(|| "-".to_string(), |(lo, hi)| format!("[{lo:.3}, {hi:.3}]")),
                format!("{:+.3}", s.summed_effect),
                if s.on_front { "yes".to_string() } else { String::new() },
            ]
        })
        .collect();
    let t = Table {
        caption: format!(
            "{}: greedy forward selection, the best set of each size that the additive model (fitted on the {} configuration means) predicts, built region by region from the largest effect; \
             the predicted score where the configurations identify it (configurations of one size identify predictions of that size only), with a 95 % interval; \
             the summed centred effect compares sets of one size; Pareto front: no smaller set is predicted to score as high",
            e.name,
            obs.len()
        ),
        header: [
            "sensors",
            "regions, in the order added",
            "predicted score",
            "95 % interval",
            "summed effect",
            "Pareto front",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    };
    out.table(&format!("selection_{slug}"), &t)
}

/// The configurations of an experiment as a table for the page.
fn configs_table(e: &ExperimentReport) -> Table {
    Table {
        caption: "Configurations".into(),
        header: [
            "configuration",
            "runs",
            "score",
            "95 % interval",
            "epochs to B1 final",
            "share",
            "study's speed-up",
            "epochs to target",
            "speed-up [95 %]",
            "P(> B1) [95 %]",
        ]
        .map(String::from)
        .to_vec(),
        rows: e
            .configs
            .iter()
            .map(|c| {
                vec![
                    c.label.clone(),
                    c.runs.to_string(),
                    format!("{:.2}", c.score),
                    c.score_ci.map_or("-".into(), |(a, b)| format!("[{a:.2}, {b:.2}]")),
                    c.epochs_to_baseline.map_or("-".into(), |v| v.to_string()),
                    c.share_to_baseline.map_or("-".into(), |v| format!("{:.0} %", v * 100.0)),
                    c.speedup_study.map_or("-".into(), |v| format!("{v:.1}x")),
                    c.speed.as_ref().map_or("-".into(), |s| {
                        s.epochs_to_target.map_or_else(|| format!("> {}", s.epochs), |e| e.to_string())
                    }),
                    c.speed.as_ref().map_or("-".into(), Speedup::display),
                    c.improvement_over_b1.as_ref().map_or("-".into(), |i| match i.ci {
                        Some((lo, hi)) => format!("{:.2} [{lo:.2}, {hi:.2}]", i.p),
                        None => format!("{:.2} (one seed)", i.p),
                    }),
                ]
            })
            .collect(),
    }
}

/// The regions whose study value rests on one or two configurations, as `FFdis (1), ...`.
fn thin_regions(imp: &Importance) -> Vec<String> {
    let names = regions::regions();
    imp.study
        .mean_score
        .iter()
        .zip(&imp.study.configs_per_region)
        .enumerate()
        .filter(|(_, (v, n))| v.is_some() && **n < STUDY_MIN_CONFIGS)
        .map(|(i, (_, n))| format!("{} ({n})", names[i].name))
        .collect()
}

fn write_importance(out: &mut Output<'_>, e: &ExperimentReport, imp: &Importance, slug: &str) -> Result<(), String> {
    let (study_ok, additive_ok) = pictures_supported(imp);
    let thin = thin_regions(imp);
    if !thin.is_empty() {
        let _ = writeln!(
            out.html,
            "<div class=\"warn\">The study's estimator: {} of the regions with a value rest on one or two \
                configurations each ({}): their values are one or two runs' scores, not a region's importance{}.</div>",
            thin.len(),
            esc(&thin.join(", ")),
            if study_ok { "" } else { ", so the study's estimator is not drawn on the hand" }
        );
    }
    if !additive_ok {
        let _ = writeln!(
            out.html,
            "<p class=\"note\">The additive model estimates no region's effect with this design ({} configurations \
                with touch): no heat map or ranking of it is drawn, and no statistic of it is given.</p>",
            imp.additive.configs_used
        );
    }
    let range_ci =
        imp.study.range_ci.map_or(String::new(), |(lo, hi)| format!(" (bootstrap 95 % interval [{lo:.1}, {hi:.1}])"));
    let range_p = imp.study.range_p_value.map_or(String::new(), |p| {
        format!(
            "; permutation p = {p:.3} against no region mattering (noise alone gives a median range of {} %)",
            f2(imp.study.range_null_median, 1)
        )
    });
    let a = &imp.additive;
    let pairs = match &a.family {
        Some(f) => format!(
            "{} of {} pairs of regions different at a family-wise {:.0} % level ({})",
            a.pairs.iter().filter(|p| p.different).count(),
            f.pairs,
            f.level * 100.0,
            f.method
        ),
        None => format!("pairs of regions not compared: {}", a.intervals),
    };
    let study_line = if study_ok {
        format!("Study's estimator: range {} % of the minimum{range_ci}{range_p}. ", f2(imp.study.range_pct_of_min, 1))
    } else {
        String::new()
    };
    let fit = if a.residual_df > 0 && a.residual_sd.is_finite() {
        format!(", R² {:.2}, residual sd {:.3}", a.r_squared, a.residual_sd)
    } else {
        ": saturated (no residual to estimate noise from)".to_string()
    };
    if additive_ok || study_ok {
        let _ = writeln!(
            out.html,
            "<p>{study_line}Additive model: {} runs, {} configurations, design rank {} ({} residual degrees of \
                freedom), {} of 19 regions estimable{fit}; {}.</p>",
            a.runs_used,
            a.configs_used,
            a.parameters,
            a.residual_df,
            a.estimable,
            esc(&pairs)
        );
    }
    let mut ranked: Vec<&importance::RegionEstimate> = a.regions.iter().filter(|r| r.rank.is_some()).collect();
    ranked.sort_by_key(|r| r.rank);
    let ranks = |r: &importance::RegionEstimate| {
        r.rank_set.map_or("-".into(), |(lo, hi)| if lo == hi { lo.to_string() } else { format!("{lo} to {hi}") })
    };
    let mut rows: Vec<Vec<String>> = ranked
        .into_iter()
        .map(|r| {
            vec![
                r.rank.map_or("-".into(), |v| v.to_string()),
                r.region.clone(),
                f2(r.effect, 3),
                r.ci.map_or("-".into(), |(a, b)| format!("[{a:.3}, {b:.3}]")),
                ranks(r),
                f2(r.p_top_k, 2),
            ]
        })
        .collect();
    rows.extend(a.regions.iter().filter(|r| r.rank.is_none()).map(|r| {
        vec![
            "-".into(),
            r.region.clone(),
            "not estimable".into(),
            r.not_estimable.clone().unwrap_or_default(),
            "-".into(),
            "-".into(),
        ]
    }));
    let ranking = Table {
        caption: format!(
            "Additive model per region: centred effect on the score with its bootstrap-t 95 % interval; plausible \
                ranks: the ranks the family-wise pair comparisons leave open (95 %, simultaneous); top-{} frequency: the share of bootstrap replicates in which the region is among the top {} (a bootstrap frequency, not a posterior probability)",
            a.top_k, a.top_k
        ),
        header: ["rank", "region", "effect", "95 % interval", "plausible ranks", "top-k frequency"]
            .map(String::from)
            .to_vec(),
        rows,
    };
    out.html.push_str("<div class=\"figs\">");
    for (additive, tag, title) in [(false, "study", "the study's estimator"), (true, "additive", "the additive model")]
    {
        if (additive && !additive_ok) || (!additive && !study_ok) {
            continue;
        }
        let (interval, scale) = if additive {
            (
                "Under each region: its 95 % bootstrap percentile interval on the same scale.",
                "normalised effect: 0 = least important region, 1 = most (additive model)",
            )
        } else {
            (
                "Under each region: its 95 % bootstrap percentile interval on the same scale.",
                "normalised mean score of the configurations with the region: 0 = least, 1 = most",
            )
        };
        let map = HeatMap {
            title: format!("{}: region importance, {title}", e.name),
            scale: scale.into(),
            interval: interval.into(),
            regions: heat_regions(imp, additive),
        };
        let html = out.figure(
            &format!("heatmap_{slug}_{tag}"),
            &plots::heat_map(&map),
            &format!("Region importance on the hand, {title}; hatched grey: no value."),
        )?;
        if additive == imp.additive.identified || !out.lead.iter().any(|(n, _)| *n == e.name) {
            out.lead.retain(|(n, _)| *n != e.name);
            out.lead.push((e.name.clone(), html));
        }
    }
    let rank = RankPlot {
        title: format!("{}: regions ranked (additive model)", e.name),
        x_label: "centred effect on the score (consecutive successes)".into(),
        footnote: format!(
            "Points: centred effects; bars: bootstrap-t 95 % intervals; plausible ranks: simultaneous 95 % set from \
                the family-wise pair comparisons; top-{}: bootstrap frequency.",
            imp.additive.top_k
        ),
        top_k: imp.additive.top_k,
        rows: imp
            .additive
            .regions
            .iter()
            .map(|r| RankRow {
                name: r.region.clone(),
                effect: r.effect.filter(|_| r.estimable),
                ci: r.ci,
                rank_set: r.rank_set,
                p_top_k: r.p_top_k,
                note: r.not_estimable.clone(),
            })
            .collect(),
    };
    if additive_ok {
        out.figure(
            &format!("ranking_{slug}"),
            &plots::ranking(&rank),
            "Regions ranked by the additive model's effect, with intervals and plausible ranks.",
        )?;
    }
    out.html.push_str("</div>");
    if additive_ok {
        out.html.push_str(&ranking.to_html());
    }
    Ok(())
}
