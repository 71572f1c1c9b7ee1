//! The report of a sweep: every number (per run, per configuration, per region) assembled from
//! the experiments, and written as Markdown and CSV tables in the study's layouts, SVG and PNG
//! figures, one self-contained HTML page and a JSON file.

use crate::curve::{self, ScoreKind};
use crate::figures::{self, CurveLine, HeatRegion};
use crate::importance::{self, ConfigScore, Importance, ImportanceOptions, Observation};
use crate::stats;
use crate::sweep::Experiment;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tactile_core::design::{latitude_groups, Coverage};
use tactile_core::regions::{self, REGION_COUNT};
use tactile_core::TactileConfig;

/// What to compute.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportOptions {
    /// Moving-average window (epochs).
    pub window: usize,
    /// Which number of the smoothed curve is a run's score.
    pub score: ScoreKind,
    /// Bootstrap and top-k settings.
    pub importance: ImportanceOptions,
    /// Labels (or region lists like `THdis+FFdis`) of the configurations whose curves are drawn.
    pub curves: Vec<String>,
    /// Best configurations listed per experiment.
    pub best: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions { window: curve::DEFAULT_WINDOW, score: ScoreKind::Mean, importance: ImportanceOptions::default(), curves: vec!["B1".into(), "B2".into()], best: 10 }
    }
}

/// A table: header and rows of formatted cells.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// Caption.
    pub caption: String,
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// As GitHub Markdown.
    pub fn to_markdown(&self) -> String {
        let mut s = format!("{}\n\n| {} |\n|{}\n", self.caption, self.header.join(" | "), "---|".repeat(self.header.len()));
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }

    /// As CSV.
    pub fn to_csv(&self) -> String {
        let cell = |c: &String| if c.contains(',') || c.contains('"') { format!("\"{}\"", c.replace('"', "\"\"")) } else { c.clone() };
        let mut s = self.header.iter().map(cell).collect::<Vec<_>>().join(",") + "\n";
        for r in &self.rows {
            s += &(r.iter().map(cell).collect::<Vec<_>>().join(",") + "\n");
        }
        s
    }

    fn to_html(&self) -> String {
        let mut s = format!("<h3>{}</h3><table><tr>", esc(&self.caption));
        for h in &self.header {
            let _ = write!(s, "<th>{}</th>", esc(h));
        }
        s.push_str("</tr>");
        for r in &self.rows {
            s.push_str("<tr>");
            for c in r {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
            s.push_str("</tr>");
        }
        s + "</table>\n"
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// A run that did not contribute, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissingRun {
    /// Run id.
    pub run_id: String,
    /// Configuration label.
    pub label: String,
    /// Seed.
    pub seed: u64,
    /// Its state.
    pub status: String,
    /// Why it is left out.
    pub reason: String,
}

/// One configuration of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfigSummary {
    /// Canonical id.
    pub config: String,
    /// Label.
    pub label: String,
    /// Region names.
    pub regions: Vec<String>,
    /// Finished runs (seeds) used.
    pub runs: usize,
    /// Mean score over seeds.
    pub score: f64,
    /// 95 % t-interval over seeds.
    pub score_ci: Option<(f64, f64)>,
    /// Final value of the mean smoothed curve.
    pub smoothed_final: f64,
    /// Epochs of the mean curve.
    pub epochs: usize,
    /// Epochs the mean smoothed curve needs to reach B1's final level.
    pub epochs_to_baseline: Option<usize>,
    /// The same as a share of its training.
    pub share_to_baseline: Option<f64>,
    /// B1's epochs to its own final level divided by this configuration's (the study's "3.2x").
    pub speedup: Option<f64>,
}

/// A learning curve over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveSummary {
    /// Label.
    pub label: String,
    /// Configuration id.
    pub config: String,
    /// Seeds averaged.
    pub seeds: usize,
    /// Mean smoothed curve.
    pub mean: Vec<f64>,
    /// 95 % t-band over seeds (two or more seeds).
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// Everything about one experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExperimentReport {
    /// Name.
    pub name: String,
    /// Sweep.
    pub sweep: String,
    /// Object.
    pub object: String,
    /// Runs in the plan.
    pub runs_planned: usize,
    /// Finished runs with a score.
    pub runs_used: usize,
    /// Runs left out.
    pub missing: Vec<MissingRun>,
    /// B1's final smoothed level.
    pub baseline_final: Option<f64>,
    /// Epochs B1 needs to reach it.
    pub baseline_epochs: Option<usize>,
    /// Per configuration, in plan order.
    pub configs: Vec<ConfigSummary>,
    /// Region importance (where at least two configurations with touch finished).
    pub importance: Option<Importance>,
    /// Why importance is missing or limited.
    pub notes: Vec<String>,
    /// Best configurations with touch.
    pub best: Vec<ConfigScore>,
    /// Curves of the chosen configurations.
    pub curves: Vec<CurveSummary>,
    /// How often each region appears among the finished configurations.
    pub coverage: Vec<usize>,
    /// Least and most frequent pair count.
    pub pair_range: (usize, usize),
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Options used.
    pub options: ReportOptions,
    /// Per experiment.
    pub experiments: Vec<ExperimentReport>,
    /// Table I (latitude), if any experiment holds the latitude groups.
    pub table1: Option<Table>,
    /// Table II, the study's estimator.
    pub table2: Table,
    /// Table II, the additive model with intervals.
    pub table2_additive: Table,
    /// Best configurations per experiment.
    pub table_best: Table,
    /// Some runs are missing.
    pub partial: bool,
}

/// A band: lower and upper values per epoch.
type Band = (Vec<f64>, Vec<f64>);

/// A scored run: configuration, label, seed, score, smoothed curve.
type Scored = (TactileConfig, String, u64, f64, Option<Vec<f64>>);

fn mean_curves(curves: &[&Vec<f64>]) -> (Vec<f64>, Option<Band>) {
    let len = curves.iter().map(|c| c.len()).min().unwrap_or(0);
    let mut mean = Vec::with_capacity(len);
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for i in 0..len {
        let v: Vec<f64> = curves.iter().map(|c| c[i]).collect();
        let (m, ci) = stats::mean_ci(&v);
        mean.push(m);
        if let Some((a, b)) = ci {
            lo.push(a);
            hi.push(b);
        }
    }
    let band = (curves.len() >= 2).then_some((lo, hi));
    (mean, band)
}

fn analyze_experiment(e: &Experiment, opts: &ReportOptions) -> ExperimentReport {
    let mut missing = Vec::new();
    let mut notes = Vec::new();
    // (config, label, seed, score, smoothed curve)
    let mut used: Vec<Scored> = Vec::new();
    let mut fallback: Vec<String> = Vec::new();
    for r in &e.runs {
        if !r.done {
            missing.push(MissingRun { run_id: r.run_id.clone(), label: r.label.clone(), seed: r.seed, status: r.status.clone(), reason: format!("not finished ({})", r.status) });
            continue;
        }
        match &r.curve {
            Some(c) => {
                let sm = curve::moving_average(c, opts.window);
                let score = curve::score(c, opts.window, opts.score).unwrap_or(0.0);
                used.push((r.config, r.label.clone(), r.seed, score, Some(sm)));
            }
            None => match r.result_score {
                Some(s) if opts.score == ScoreKind::Mean && opts.window == curve::DEFAULT_WINDOW => {
                    fallback.push(format!("{} seed {} ({})", r.label, r.seed, r.problem.clone().unwrap_or_default()));
                    used.push((r.config, r.label.clone(), r.seed, s, None));
                }
                _ => missing.push(MissingRun {
                    run_id: r.run_id.clone(),
                    label: r.label.clone(),
                    seed: r.seed,
                    status: r.status.clone(),
                    reason: r.problem.clone().unwrap_or_else(|| "no metrics.jsonl".into()),
                }),
            },
        }
    }

    if !fallback.is_empty() {
        notes.push(format!(
            "{} finished run(s) have no readable metrics.jsonl: their scores are the worker's result.json scores and they have no curves: {}",
            fallback.len(),
            fallback.join("; ")
        ));
    }

    // Configurations in plan order.
    let mut order: Vec<(TactileConfig, String)> = Vec::new();
    for r in &e.runs {
        if !order.iter().any(|(c, _)| *c == r.config) {
            order.push((r.config, r.label.clone()));
        }
    }
    let curves_of = |c: TactileConfig| -> Vec<&Vec<f64>> { used.iter().filter(|u| u.0 == c).filter_map(|u| u.4.as_ref()).collect() };
    let baseline = order.iter().find(|(c, l)| c.is_empty() || l == "B1").map(|(c, _)| *c);
    let (baseline_final, baseline_epochs) = match baseline.map(curves_of) {
        Some(cs) if !cs.is_empty() => {
            let (m, _) = mean_curves(&cs);
            let last = m.last().copied();
            (last, last.and_then(|l| curve::epochs_to_reach(&m, l)))
        }
        _ => {
            notes.push("no finished B1 (no touch) run: convergence speed against the baseline is not available".into());
            (None, None)
        }
    };
    let mut configs = Vec::new();
    for (c, label) in &order {
        let scores: Vec<f64> = used.iter().filter(|u| u.0 == *c).map(|u| u.3).collect();
        if scores.is_empty() {
            continue;
        }
        let (score, score_ci) = stats::mean_ci(&scores);
        let cs = curves_of(*c);
        let (m, _) = mean_curves(&cs);
        let to_base = baseline_final.and_then(|l| curve::epochs_to_reach(&m, l));
        configs.push(ConfigSummary {
            config: c.id(),
            label: label.clone(),
            regions: c.names().into_iter().map(str::to_string).collect(),
            runs: scores.len(),
            score,
            score_ci,
            smoothed_final: m.last().copied().unwrap_or(f64::NAN),
            epochs: m.len(),
            epochs_to_baseline: to_base,
            share_to_baseline: to_base.map(|t| t as f64 / m.len().max(1) as f64),
            speedup: match (baseline_epochs, to_base) {
                (Some(b), Some(t)) if t > 0 => Some(b as f64 / t as f64),
                _ => None,
            },
        });
    }

    // Importance on the configurations with touch.
    let obs: Vec<Observation> = used.iter().filter(|u| !u.0.is_empty()).map(|u| Observation { config: u.0, seed: u.2, score: u.3 }).collect();
    let distinct: Vec<TactileConfig> = {
        let mut v: Vec<TactileConfig> = obs.iter().map(|o| o.config).collect();
        v.sort();
        v.dedup();
        v
    };
    let importance = if distinct.len() >= 2 {
        match importance::importance(&obs, &opts.importance) {
            Ok(i) => {
                if !i.additive.identified {
                    notes.push(format!(
                        "the additive model has {} parameters but only {} distinct configurations: its effects are not identified (a latitude or explicit design); read the study's estimator and the configuration scores instead",
                        i.additive.parameters, i.additive.configs_used
                    ));
                }
                Some(i)
            }
            Err(err) => {
                notes.push(format!("region importance: {err}"));
                None
            }
        }
    } else {
        notes.push(format!("region importance needs at least two finished configurations with touch; this experiment has {}", distinct.len()));
        None
    };
    let best: Vec<ConfigScore> = importance::config_scores(&obs).into_iter().take(opts.best).collect();

    // Curves of the chosen configurations.
    let mut curves = Vec::new();
    for want in &opts.curves {
        let hit = order.iter().find(|(c, l)| l == want || c.to_string() == *want || c.id() == *want);
        if let Some((c, l)) = hit {
            let cs = curves_of(*c);
            if !cs.is_empty() {
                let (mean, band) = mean_curves(&cs);
                curves.push(CurveSummary { label: l.clone(), config: c.id(), seeds: cs.len(), mean, band });
            }
        }
    }
    if curves.is_empty() {
        // Fall back to the baseline and the best configuration.
        let mut picks: Vec<TactileConfig> = baseline.into_iter().collect();
        picks.extend(best.first().and_then(|b| TactileConfig::parse_id(&b.config)));
        for c in picks {
            let cs = curves_of(c);
            if !cs.is_empty() {
                let label = order.iter().find(|o| o.0 == c).map_or_else(|| c.to_string(), |o| o.1.clone());
                let (mean, band) = mean_curves(&cs);
                curves.push(CurveSummary { label, config: c.id(), seeds: cs.len(), mean, band });
            }
        }
    }

    let cov = Coverage::of(&distinct);
    let pairs: Vec<usize> = (0..REGION_COUNT).flat_map(|a| ((a + 1)..REGION_COUNT).map(move |b| (a, b))).map(|(a, b)| cov.pair[a][b]).collect();
    ExperimentReport {
        name: e.name.clone(),
        sweep: e.sweep.clone(),
        object: e.object.clone(),
        runs_planned: e.runs.len(),
        runs_used: used.len(),
        missing,
        baseline_final,
        baseline_epochs,
        configs,
        importance,
        notes,
        best,
        curves,
        coverage: cov.region.to_vec(),
        pair_range: (pairs.iter().copied().min().unwrap_or(0), pairs.iter().copied().max().unwrap_or(0)),
    }
}

fn f2(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
}

/// Analyse experiments. A set with no finished run at all is an error.
pub fn analyze(experiments: &[Experiment], opts: &ReportOptions) -> Result<Report, String> {
    let reports: Vec<ExperimentReport> = experiments.iter().map(|e| analyze_experiment(e, opts)).collect();
    if reports.iter().all(|r| r.runs_used == 0) {
        let planned: usize = reports.iter().map(|r| r.runs_planned).sum();
        return Err(format!("no finished runs to analyse ({planned} runs planned, none done with metrics); run the sweep first (`tactile run PLAN`) or check `tactile status`"));
    }
    let names: Vec<&str> = regions::names().collect();

    // Table I: the latitude groups, from the experiments of a `latitude` design (configurations
    // labelled by their row; the distal row may carry the label B2, so rows also match by regions).
    let rows = latitude_groups(regions::index_of(tactile_core::design::LATITUDE_THUMB_MIDDLE));
    let row_names: Vec<&str> = rows.iter().map(|(l, _)| l.as_str()).collect();
    let latitude_exps: Vec<&ExperimentReport> = reports.iter().filter(|r| r.configs.iter().any(|c| row_names.contains(&c.label.as_str()))).collect();
    let mut cells: Vec<Option<&ConfigSummary>> = Vec::new();
    for (lat, cfg) in &rows {
        let hit = latitude_exps.iter().flat_map(|r| r.configs.iter()).find(|c| c.label == lat.as_str() || c.config == cfg.id());
        cells.push(hit);
    }
    let table1 = cells.iter().any(Option::is_some).then(|| Table {
        caption: format!("Table I: impact of sensor placement latitude (score: {} of the smoothed consecutive-successes curve, window {})", opts.score.as_str(), opts.window),
        header: ["Exp 1", "distal phalanges", "middle phalanges", "proximal phalanges", "upper palm"].map(String::from).to_vec(),
        rows: vec![
            std::iter::once("consecutive successes".to_string()).chain(cells.iter().map(|c| f2(c.map(|c| c.score), 2))).collect(),
            std::iter::once("convergence speed".to_string()).chain(cells.iter().map(|c| c.and_then(|c| c.speedup).map_or("-".into(), |s| format!("{s:.1}x")))).collect(),
            std::iter::once("epochs to B1's final level".to_string())
                .chain(cells.iter().map(|c| match c.and_then(|c| c.epochs_to_baseline.zip(c.share_to_baseline)) {
                    Some((e, s)) => format!("{e} ({:.0} %)", s * 100.0),
                    None => "-".into(),
                }))
                .collect(),
        ],
    });

    // Table II.
    let with_imp: Vec<&ExperimentReport> = reports.iter().filter(|r| r.importance.is_some()).collect();
    let mut header = vec!["region".to_string()];
    header.extend(with_imp.iter().map(|r| format!("{} ({})", r.sweep, r.object)));
    let mut t2 = Vec::new();
    let mut t2a = Vec::new();
    for (i, n) in names.iter().enumerate() {
        let mut row = vec![n.to_string()];
        let mut rowa = vec![n.to_string()];
        for r in &with_imp {
            let imp = r.importance.as_ref().expect("filtered");
            row.push(f2(imp.study.normalised[i], 3));
            let e = &imp.additive.regions[i];
            rowa.push(match (e.normalised, e.normalised_ci) {
                (Some(v), Some((lo, hi))) => format!("{v:.3} [{lo:.2}, {hi:.2}]"),
                (Some(v), None) => format!("{v:.3}"),
                _ => "-".into(),
            });
        }
        t2.push(row);
        t2a.push(rowa);
    }
    let mut range_row = vec!["range (% of min)".to_string()];
    range_row.extend(with_imp.iter().map(|r| f2(r.importance.as_ref().and_then(|i| i.study.range_pct_of_min), 1)));
    t2.push(range_row);
    let mut runs_row = vec!["runs used".to_string()];
    runs_row.extend(with_imp.iter().map(|r| r.importance.as_ref().map_or(0, |i| i.additive.runs_used).to_string()));
    t2.push(runs_row.clone());
    t2a.push(runs_row);
    let table2 = Table { caption: "Table II: relative importance of the 19 regions, the study's estimator (mean score of the configurations containing the region, 0 worst, 1 best; - : fixed or absent)".into(), header: header.clone(), rows: t2 };
    let table2_additive = Table {
        caption: format!("Table II (additive model): normalised effects with bootstrap 95 % intervals ({} replicates)", opts.importance.bootstrap),
        header,
        rows: t2a,
    };
    let mut best_rows = Vec::new();
    for r in &reports {
        for b in r.best.iter().take(5) {
            best_rows.push(vec![
                r.name.clone(),
                b.regions.join("+"),
                b.runs.to_string(),
                format!("{:.2}", b.mean),
                b.ci.map_or("-".into(), |(lo, hi)| format!("[{lo:.2}, {hi:.2}]")),
                f2(b.predicted, 2),
            ]);
        }
    }
    let table_best = Table {
        caption: "Best configurations (mean score over seeds, 95 % t-interval, additive-model prediction)".into(),
        header: ["experiment", "configuration", "runs", "score", "95 % interval", "predicted"].map(String::from).to_vec(),
        rows: best_rows,
    };
    let partial = reports.iter().any(|r| !r.missing.is_empty());
    Ok(Report { options: opts.clone(), experiments: reports, table1, table2, table2_additive, table_best, partial })
}

/// A file-name-safe form of an experiment name.
pub fn slug(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Heat-map regions of an experiment: `additive` picks the model, else the study's estimator.
pub fn heat_regions(imp: &Importance, additive: bool) -> Vec<HeatRegion> {
    regions::regions()
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (value, ci) = if additive {
                (imp.additive.regions[i].normalised, imp.additive.regions[i].normalised_ci)
            } else {
                (imp.study.normalised[i], imp.study.normalised_ci[i])
            };
            HeatRegion { name: r.name.clone(), draw: r.draw, value, ci, finger: r.finger.as_str().to_string() }
        })
        .collect()
}

/// An image made elsewhere (the MuJoCo-painted hand) to include in the page.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraImage {
    /// Experiment name it belongs to.
    pub experiment: String,
    /// Caption.
    pub caption: String,
    /// The PNG file.
    pub path: PathBuf,
}

/// File-name prefixes of what a report writes (and [`clean`] removes).
pub const OUTPUT_PREFIXES: [&str; 8] = ["table1.", "table2.", "table2_additive.", "best_configs.", "heatmap_", "curves_", "hand_", "report.json"];

/// Remove the files an earlier report wrote into `dir` (only those, by name), so that a report
/// never shows a stale table or figure. `index.html` is replaced by [`write`].
pub fn clean(dir: &Path) -> Result<(), String> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if e.path().is_file() && OUTPUT_PREFIXES.iter().any(|p| name.starts_with(p)) {
            std::fs::remove_file(e.path()).map_err(|err| format!("{}: {err}", e.path().display()))?;
        }
    }
    Ok(())
}

/// Write the report into `dir` (created); returns the files written, relative to `dir`.
pub fn write(dir: &Path, report: &Report, extra: &[ExtraImage], notes: &[String]) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> Result<(), String> {
        let p = dir.join(name);
        let tmp = dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, bytes).and_then(|_| std::fs::rename(&tmp, &p)).map_err(|e| format!("{}: {e}", p.display()))?;
        files.push(name.to_string());
        Ok(())
    };
    let mut html_body = String::new();
    let _ = writeln!(html_body, "<h1>Tactile sweep report</h1>");
    let _ = writeln!(
        html_body,
        "<p>Score: <b>{}</b> of the consecutive-successes curve smoothed over {} epochs. Region importance: the study's estimator and an additive model with {} bootstrap replicates (top-k: {}).</p>",
        report.options.score.as_str(),
        report.options.window,
        report.options.importance.bootstrap,
        report.options.importance.top_k
    );
    if report.partial {
        let mut s = String::from("<div class=\"warn\"><b>Partial report.</b> Missing runs:<ul>");
        for e in &report.experiments {
            if !e.missing.is_empty() {
                let _ = write!(s, "<li>{}: {} of {} runs used; missing: {}</li>", esc(&e.name), e.runs_used, e.runs_planned, esc(&e.missing.iter().map(|m| format!("{} seed {} ({})", m.label, m.seed, m.reason)).collect::<Vec<_>>().join("; ")));
            }
        }
        s.push_str("</ul></div>");
        html_body.push_str(&s);
    }
    for n in notes {
        let _ = writeln!(html_body, "<p class=\"note\">{}</p>", esc(n));
    }

    if let Some(t1) = &report.table1 {
        put("table1.md", t1.to_markdown().as_bytes())?;
        put("table1.csv", t1.to_csv().as_bytes())?;
        html_body.push_str(&t1.to_html());
    } else {
        html_body.push_str("<p class=\"note\">Table I: no experiment holds the latitude groups (design `latitude`).</p>\n");
    }
    for (name, t) in [("table2", &report.table2), ("table2_additive", &report.table2_additive), ("best_configs", &report.table_best)] {
        put(&format!("{name}.md"), t.to_markdown().as_bytes())?;
        put(&format!("{name}.csv"), t.to_csv().as_bytes())?;
        html_body.push_str(&t.to_html());
    }

    for e in &report.experiments {
        let slug = slug(&e.name);
        let _ = writeln!(html_body, "<h2>{} (object: {})</h2><p>{} of {} runs used.</p>", esc(&e.name), esc(&e.object), e.runs_used, e.runs_planned);
        for n in &e.notes {
            let _ = writeln!(html_body, "<p class=\"note\">{}</p>", esc(n));
        }
        let mut conf = Table {
            caption: "Configurations".into(),
            header: ["configuration", "runs", "score", "95 % interval", "epochs to B1 final", "share", "speed-up"].map(String::from).to_vec(),
            rows: Vec::new(),
        };
        for c in &e.configs {
            conf.rows.push(vec![
                c.label.clone(),
                c.runs.to_string(),
                format!("{:.2}", c.score),
                c.score_ci.map_or("-".into(), |(a, b)| format!("[{a:.2}, {b:.2}]")),
                c.epochs_to_baseline.map_or("-".into(), |v| v.to_string()),
                c.share_to_baseline.map_or("-".into(), |v| format!("{:.0} %", v * 100.0)),
                c.speedup.map_or("-".into(), |v| format!("{v:.1}x")),
            ]);
        }
        html_body.push_str(&conf.to_html());
        let (lo, hi) = e.coverage.iter().filter(|c| **c > 0).fold((usize::MAX, 0), |(lo, hi), c| (lo.min(*c), hi.max(*c)));
        if hi > 0 {
            let _ = writeln!(
                html_body,
                "<p>Coverage of the finished configurations with touch: each region appears {lo} to {hi} times ({}); each pair of regions appears {} to {} times.</p>",
                esc(&regions::names().zip(&e.coverage).map(|(n, c)| format!("{n} {c}")).collect::<Vec<_>>().join(", ")),
                e.pair_range.0,
                e.pair_range.1
            );
        }
        if let Some(imp) = &e.importance {
            let _ = writeln!(
                html_body,
                "<p>Study's estimator: range {} % of the minimum; additive model: {} runs, {} configurations, R² {:.2}, residual sd {:.3}. Neighbours in the ranking not significantly different: {}.</p>",
                f2(imp.study.range_pct_of_min, 1),
                imp.additive.runs_used,
                imp.additive.configs_used,
                imp.additive.r_squared,
                imp.additive.residual_sd,
                esc(&imp.additive.not_significant_adjacent.iter().map(|(a, b)| format!("{a}~{b}")).collect::<Vec<_>>().join(", "))
            );
            let mut tk = Table { caption: format!("Additive model per region (P(top {}))", imp.additive.top_k), header: ["rank", "region", "effect", "95 % interval", "P(top k)"].map(String::from).to_vec(), rows: Vec::new() };
            let mut ranked: Vec<&importance::RegionEstimate> = imp.additive.regions.iter().filter(|r| r.rank.is_some()).collect();
            ranked.sort_by_key(|r| r.rank);
            for r in ranked {
                tk.rows.push(vec![
                    r.rank.map_or("-".into(), |v| v.to_string()),
                    r.region.clone(),
                    f2(r.effect, 3),
                    r.ci.map_or("-".into(), |(a, b)| format!("[{a:.3}, {b:.3}]")),
                    f2(r.p_top_k, 2),
                ]);
            }
            html_body.push_str("<div class=\"row\">");
            for (additive, tag, title) in [(false, "study", "study's estimator"), (true, "additive", "additive model")] {
                let fig = figures::heat_map(&format!("{}: {title}", e.name), &heat_regions(imp, additive));
                let svg = fig.to_svg();
                put(&format!("heatmap_{slug}_{tag}.svg"), svg.as_bytes())?;
                put(&format!("heatmap_{slug}_{tag}.png"), &fig.to_png())?;
                let _ = write!(html_body, "<figure>{svg}<figcaption>Heat map, {title}</figcaption></figure>");
            }
            html_body.push_str("</div>");
            html_body.push_str(&tk.to_html());
        }
        if !e.curves.is_empty() {
            let lines: Vec<CurveLine> = e.curves.iter().map(|c| CurveLine { label: format!("{} ({} seeds)", c.label, c.seeds), mean: c.mean.clone(), band: c.band.clone() }).collect();
            let fig = figures::curves(&format!("{}: learning curves, mean and 95 % band over seeds", e.name), &lines);
            let svg = fig.to_svg();
            put(&format!("curves_{slug}.svg"), svg.as_bytes())?;
            put(&format!("curves_{slug}.png"), &fig.to_png())?;
            let _ = write!(html_body, "<figure>{svg}<figcaption>Learning curves</figcaption></figure>");
        }
        for x in extra.iter().filter(|x| x.experiment == e.name) {
            match std::fs::read(&x.path) {
                Ok(bytes) => {
                    let _ = write!(html_body, "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>", esc(&x.caption), figures::base64(&bytes), esc(&x.caption));
                }
                Err(err) => {
                    let _ = write!(html_body, "<p class=\"note\">{}: {}</p>", esc(&x.caption), esc(&err.to_string()));
                }
            }
        }
    }
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    put("report.json", json.as_bytes())?;
    let html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Tactile sweep report</title><style>\nbody{{font-family:sans-serif;max-width:1400px;margin:2em auto;color:#222}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:2px 6px;font-size:13px}}h3{{font-size:15px;margin:1.2em 0 0.3em}}figure{{display:inline-block;margin:8px}}.warn{{background:#fff3cd;padding:8px;border:1px solid #e0c060}}.note{{color:#555;font-style:italic}}img{{max-width:560px}}\n</style></head><body>\n{html_body}\n</body></html>\n"
    );
    put("index.html", html.as_bytes())?;
    Ok(files)
}

/// Options as JSON (for the Python binding): `{"window": 50, "score": "mean", "bootstrap": 1000,
/// "top_k": 5, "seed": 0, "curves": ["B1", "B2"], "best": 10}`, every key optional.
pub fn options_from_json(text: &str) -> Result<ReportOptions, String> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Wire {
        window: Option<usize>,
        score: Option<String>,
        bootstrap: Option<usize>,
        top_k: Option<usize>,
        seed: Option<u64>,
        curves: Option<Vec<String>>,
        best: Option<usize>,
    }
    let w: Wire = serde_json::from_str(if text.trim().is_empty() { "{}" } else { text }).map_err(|e| format!("options: {e}"))?;
    let d = ReportOptions::default();
    let score = match w.score {
        None => d.score,
        Some(s) => ScoreKind::parse(&s).ok_or_else(|| format!("options: score must be `mean`, `final` or `auc`, found `{s}`"))?,
    };
    let top_k = w.top_k.unwrap_or(d.importance.top_k);
    if !(1..=REGION_COUNT).contains(&top_k) {
        return Err(format!("options: top_k must be between 1 and {REGION_COUNT}"));
    }
    Ok(ReportOptions {
        window: w.window.unwrap_or(d.window).max(1),
        score,
        importance: ImportanceOptions { bootstrap: w.bootstrap.unwrap_or(d.importance.bootstrap), top_k, seed: w.seed.unwrap_or(0) },
        curves: w.curves.unwrap_or(d.curves),
        best: w.best.unwrap_or(d.best),
    })
}
