//! The report's HTML page: one self-contained file (inline CSS, inline SVG figures, images as
//! data URLs, a few lines of inline script, nothing fetched), laid out for a reader: the answer
//! first (per experiment: B2 against B1, the speed-up, the best regions, each with its interval
//! and "not significant at this budget" where that is the truth), then the study's tables and
//! figures, then the details (coverage, diagnostics, every run with its `tactile view` command).
//! Tables sort by a click on their header; a print style lays the page out for paper.

use super::findings::{ExperimentReport, Progress, Report};
use super::table::html_table;
use crate::plots::esc;
use crate::sweep::Experiment;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A run of the sweep, for the details' list of runs.
#[derive(Debug, Clone, PartialEq)]
pub struct RunLink {
    /// Experiment name.
    pub experiment: String,
    /// Configuration label.
    pub label: String,
    /// Configuration id.
    pub config: String,
    /// Seed.
    pub seed: u64,
    /// Its state.
    pub status: String,
    /// Its folder (what `tactile view` opens).
    pub dir: PathBuf,
}

/// What the page needs beyond the report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PageOptions {
    /// Every run with its folder.
    pub runs: Vec<RunLink>,
    /// Reload the page every this many seconds (while a sweep is still running).
    pub refresh_s: Option<u64>,
    /// What the report was made from (the store or folder given to `tactile report`).
    pub source: String,
}

/// The runs of `experiments` with their folders in `stores` (`STORE/runs/<run id>`; the first
/// store holding the run's folder, else the first store).
pub fn run_links(experiments: &[Experiment], stores: &[PathBuf]) -> Vec<RunLink> {
    let mut out = Vec::new();
    for e in experiments {
        for r in &e.runs {
            let dir = stores
                .iter()
                .map(|s| s.join("runs").join(&r.run_id))
                .find(|d| d.is_dir())
                .unwrap_or_else(|| stores.first().map_or_else(PathBuf::new, |s| s.join("runs")).join(&r.run_id));
            out.push(RunLink {
                experiment: e.name.clone(),
                label: r.label.clone(),
                config: r.config.id(),
                seed: r.seed,
                status: r.status.clone(),
                dir,
            });
        }
    }
    out
}

/// A figure (inline SVG or an image's HTML) with its caption.
pub fn figure(content: &str, caption: &str) -> String {
    format!("<figure>{content}<figcaption>{}</figcaption></figure>\n", esc(caption))
}

/// An SVG document as inline SVG for the page (the XML namespace left out: HTML implies it, and
/// the page then names no URL at all).
pub fn inline_svg(svg: &str) -> String {
    svg.replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
}

/// A PNG made at [`crate::plots::PNG_SCALE`] pixels per unit as an `<img>` shown `width` CSS
/// pixels wide (its figure's size in units), so it is drawn at its own scale.
pub fn png_img_at(png: &[u8], alt: &str, width: f64) -> String {
    format!(
        "<img alt=\"{}\" width=\"{width:.0}\" src=\"data:image/png;base64,{}\">",
        esc(alt),
        crate::plots::base64(png)
    )
}

/// A PNG as an `<img>` with a data URL.
pub fn png_img(png: &[u8], alt: &str) -> String {
    format!("<img alt=\"{}\" src=\"data:image/png;base64,{}\">", esc(alt), crate::plots::base64(png))
}

/// An anchor id from a name.
pub fn anchor(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' }).collect()
}

/// Mark the verdicts in a sentence (already escaped).
fn verdicts(html: &str) -> String {
    let mut s = html.to_string();
    for (phrase, class) in [
        ("not significant at this budget", "no"),
        ("touch helps at this budget", "yes"),
        ("touch hurts at this budget", "yes"),
        ("faster at this budget", "yes"),
        ("slower at this budget", "yes"),
    ] {
        s = s.replace(phrase, &format!("<span class=\"verdict {class}\">{phrase}</span>"));
    }
    s
}

/// The status line: how many runs are done, and whether the sweep is still running.
pub fn status_line(report: &Report, opts: &PageOptions) -> String {
    let p = Progress::total(&report.experiments);
    let live = if p.in_progress() {
        format!(
            " The sweep is still running: this page is a snapshot{}.",
            opts.refresh_s.map_or_else(
                || "; run `tactile report --watch` to refresh it as runs finish".to_string(),
                |s| format!(" that reloads every {s} s (tactile report --watch)")
            )
        )
    } else {
        String::new()
    };
    let class = if p.in_progress() {
        "status live"
    } else if p.failed > 0 {
        "status warn"
    } else {
        "status"
    };
    format!("<p class=\"{class}\"><b>{}.</b>{}</p>\n", esc(&p.sentence()), esc(&live))
}

/// The headline section: one card per experiment with its answer, and a figure beside it.
pub fn headline_section(report: &Report, figure_of: &dyn Fn(&ExperimentReport) -> Option<String>) -> String {
    let meaning = report.options.score.meaning(report.options.window);
    let mut html = String::from("<section id=\"answer\"><h2>The answer</h2>\n");
    let _ = writeln!(
        html,
        "<p class=\"note\">Score: {}. Intervals are 95 %; each line says what it resamples. Details of every number: docs/analysis.md.</p>",
        esc(&meaning)
    );
    for (e, h) in report.experiments.iter().zip(&report.headlines) {
        // Without a figure the answer takes the card's whole width.
        let figure = figure_of(e);
        let _ = write!(
            html,
            "<article class=\"card{}\" id=\"answer-{}\"><div><h3>{} <span class=\"sub\">object: {}</span></h3><p class=\"sub\">{}</p><ul>",
            if figure.is_some() { "" } else { " solo" },
            anchor(&e.name),
            esc(&e.name),
            esc(&e.object),
            esc(&h.progress.sentence())
        );
        let touch = h
            .touch
            .as_ref()
            .map_or_else(|| "no finished B1 and B2 runs to compare".to_string(), |t| t.sentence.clone());
        for (q, a) in [
            ("Does touch help?", touch.as_str()),
            ("Does it learn faster?", h.speedup.as_str()),
            ("Where does touch matter?", h.regions.as_str()),
        ] {
            let _ = write!(html, "<li><b>{q}</b> {}</li>", verdicts(&esc(a)));
        }
        html.push_str("</ul></div>");
        if let Some(fig) = figure {
            html.push_str(&fig);
        }
        html.push_str("</article>\n");
    }
    html.push_str("</section>\n");
    html
}

/// The details section: notes, missing runs, coverage, short curves, and every run.
pub fn details_section(report: &Report, notes: &[String], opts: &PageOptions) -> String {
    let mut html = String::from("<section id=\"details\"><h2>Details</h2>\n");
    for n in notes {
        let _ = writeln!(html, "<p class=\"note\">{}</p>", esc(n));
    }
    for e in &report.experiments {
        let _ = writeln!(html, "<h3 id=\"details-{}\">{}</h3>", anchor(&e.name), esc(&e.name));
        for n in &e.notes {
            let _ = writeln!(html, "<p class=\"note\">{}</p>", esc(n));
        }
        if !e.missing.is_empty() {
            let rows: Vec<Vec<String>> = e
                .missing
                .iter()
                .map(|m| {
                    vec![m.label.clone(), m.seed.to_string(), m.status.clone(), m.reason.clone(), m.run_id.clone()]
                })
                .collect();
            html.push_str(&html_table(
                &format!("Runs not used ({} of {})", e.missing.len(), e.runs_planned),
                &["configuration", "seed", "state", "why", "run id"].map(String::from),
                &rows,
            ));
        }
        if e.coverage.iter().any(|c| *c > 0) {
            let rows: Vec<Vec<String>> = tactile_core::regions::names()
                .zip(&e.coverage)
                .map(|(n, c)| vec![n.to_string(), c.to_string()])
                .collect();
            html.push_str(&format!(
                "<details><summary>Coverage: each region in {} to {} finished configurations with touch, each pair in \
                    {} to {}</summary>{}</details>\n",
                e.coverage.iter().filter(|c| **c > 0).min().unwrap_or(&0),
                e.coverage.iter().max().unwrap_or(&0),
                e.pair_range.0,
                e.pair_range.1,
                html_table(
                    "Configurations containing each region",
                    &["region", "configurations"].map(String::from),
                    &rows
                )
            ));
        }
        let runs: Vec<&RunLink> = opts.runs.iter().filter(|r| r.experiment == e.name).collect();
        if !runs.is_empty() {
            let mut t = String::from(
                "<p class=\"cap\">Runs: open a run's recorded episode with its command</p><div \
                    class=\"scroll\"><table class=\"sortable\"><thead><tr><th>configuration</th><th>seed</th><th>state</th><th>command</th></tr></thead><tbody>",
            );
            for r in runs {
                let _ = write!(
                    t,
                    "<tr><td>{}</td><td class=\"num\">{}</td><td>{}</td><td><code>tactile view {}</code></td></tr>",
                    esc(&r.label),
                    r.seed,
                    esc(&r.status),
                    esc(&shell_path(&r.dir))
                );
            }
            t.push_str("</tbody></table></div>");
            let _ = writeln!(html, "<details><summary>Runs ({})</summary>{t}</details>", e.runs_planned);
        }
    }
    html.push_str("</section>\n");
    html
}

/// A path as a shell word (quoted when it needs it).
fn shell_path(p: &Path) -> String {
    let s = p.display().to_string();
    if s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+:@%".contains(c)) {
        s
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The page around its sections: head with the style and the script, the title, the status
/// line, a table of contents, then the sections in order.
pub fn document(title: &str, status: &str, sections: &[(&str, &str, String)], refresh_s: Option<u64>) -> String {
    let refresh = refresh_s.map_or(String::new(), |s| format!("<meta http-equiv=\"refresh\" content=\"{s}\">"));
    let toc: String = sections
        .iter()
        .map(|(id, name, _)| format!("<a href=\"#{id}\">{}</a>", esc(name)))
        .collect::<Vec<_>>()
        .join(" · ");
    let body: String = sections.iter().map(|(_, _, html)| html.as_str()).collect();
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" \
            content=\"width=device-width, \
            initial-scale=1\">{refresh}<title>{t}</title>\n<style>{CSS}</style></head>\n<body><main>\n<header><h1>{t}</h1>{status}<nav class=\"toc\">{toc}</nav></header>\n{body}</main>\n<script>{SCRIPT}</script>\n</body></html>\n",
        t = esc(title)
    )
}

pub(crate) const CSS: &str = r#"
:root{--ink:#1f2328;--muted:#59616b;--line:#d9dde3;--soft:#f5f7f9;--accent:#0072b2}
*{box-sizing:border-box}
body{margin:0;color:var(--ink);background:#fff;font:15px/1.55 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans","Liberation Sans",Arial,sans-serif}
main{max-width:1180px;margin:0 auto;padding:24px 28px 72px}
h1{font-size:27px;line-height:1.25;margin:8px 0 6px}
h2{font-size:21px;margin:44px 0 12px;padding-bottom:4px;border-bottom:1px solid var(--line)}
h3{font-size:17px;margin:28px 0 8px}
a{color:var(--accent)}
.sub{color:var(--muted);font-weight:normal;font-size:14px;margin:0 0 6px}
.status{margin:6px 0 10px;padding:8px 12px;border-radius:6px;background:var(--soft);border:1px solid var(--line)}
.status.live{background:#fff7e0;border-color:#e3b341}
.status.warn{background:#fdecea;border-color:#e0a39a}
nav.toc{font-size:14px;color:var(--muted);margin-bottom:8px}
nav.toc a{text-decoration:none}
.card{display:grid;grid-template-columns:minmax(0,1fr) minmax(0,520px);gap:22px;align-items:start;border:1px solid var(--line);border-radius:10px;padding:14px 20px;margin:16px 0;background:#fff;box-shadow:0 1px 2px rgba(0,0,0,.04)}
.card.solo{grid-template-columns:minmax(0,1fr)}
.card.solo ul{max-width:900px}
.card h3{margin-top:6px}
.card ul{padding-left:20px;margin:6px 0}
.card li{margin:6px 0}
.verdict{font-weight:600;padding:0 4px;border-radius:4px;white-space:nowrap}
.verdict.no{background:#fff1c2}
.verdict.yes{background:#d8f0e3}
.note{color:var(--muted);font-size:14px}
.warn{background:#fff7e0;border-left:4px solid #e3b341;padding:8px 12px;margin:12px 0}
.scroll{overflow-x:auto;margin:6px 0 22px}
table{border-collapse:collapse;font-size:13px;font-variant-numeric:tabular-nums}
.cap{font-weight:600;font-size:14px;margin:18px 0 6px;max-width:1000px}
th,td{padding:4px 10px;border-bottom:1px solid var(--line);text-align:left;vertical-align:top}
thead th{background:var(--soft);border-bottom:2px solid var(--line);white-space:nowrap;cursor:pointer;user-select:none}
thead th:hover{background:#e9edf1}
th[aria-sort=ascending]::after{content:" \25B2";font-size:10px}
th[aria-sort=descending]::after{content:" \25BC";font-size:10px}
td.num{text-align:right;white-space:nowrap}
tbody tr:nth-child(even){background:#fafbfc}
figure{margin:10px 0 20px}
figure svg,figure img{display:block;max-width:100%;height:auto}
figure img{max-width:min(100%,640px)}
figcaption{font-size:13px;color:var(--muted);margin-top:4px;max-width:760px}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(440px,1fr));gap:8px 24px;align-items:start}
code{font:12.5px/1.4 "DejaVu Sans Mono",Menlo,Consolas,monospace;background:var(--soft);padding:1px 5px;border-radius:4px}
details{margin:8px 0}
summary{cursor:pointer;font-weight:600}
@media (max-width:800px){.card{grid-template-columns:1fr}}
@media print{
 body{font-size:10.5pt}
 main{max-width:none;padding:0}
 nav.toc{display:none}
 a{color:inherit;text-decoration:none}
 h2{break-after:avoid}
 .card,figure,tr,.tbl{break-inside:avoid}
 .card{box-shadow:none}
 .scroll{overflow:visible}
 thead th{cursor:auto}
 th[aria-sort]::after{content:""}
}
"#;

/// Sortable tables (click or Enter on a header; numbers by value, `-` last) and, for printing,
/// every collapsed section opened.
const SCRIPT: &str = r#"
(function(){
 function key(td){var v=td.textContent.trim().replace(/\u2212/g,'-');var m=v.match(/^[<>]?\s*([-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?)/i);return m?parseFloat(m[1]):null;}
 function sortBy(t,i,th){
  var dir=th.getAttribute('aria-sort')==='ascending'?'descending':'ascending';
  Array.prototype.forEach.call(th.parentNode.cells,function(c){c.removeAttribute('aria-sort');});
  th.setAttribute('aria-sort',dir);
  var b=t.tBodies[0],rows=Array.prototype.slice.call(b.rows),s=dir==='ascending'?1:-1;
  rows.sort(function(x,y){
   var a=key(x.cells[i]),c=key(y.cells[i]);
   if(a!==null&&c!==null)return s*(a-c);
   if(a!==null)return -1; if(c!==null)return 1;
   return s*x.cells[i].textContent.localeCompare(y.cells[i].textContent);
  });
  rows.forEach(function(r){b.appendChild(r);});
 }
 Array.prototype.forEach.call(document.querySelectorAll('table.sortable'),function(t){
  if(!t.tHead||!t.tBodies.length)return;
  Array.prototype.forEach.call(t.tHead.rows[0].cells,function(th,i){
   th.tabIndex=0;th.title='sort';
   th.addEventListener('click',function(){sortBy(t,i,th);});
   th.addEventListener('keydown',function(e){if(e.key==='Enter')sortBy(t,i,th);});
  });
 });
 window.addEventListener('beforeprint',function(){Array.prototype.forEach.call(document.querySelectorAll('details'),function(d){d.open=true;});});
})();
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_document_is_self_contained_with_print_style_and_refresh() {
        let d = document(
            "T",
            "<p>s</p>",
            &[("answer", "The answer", "<section id=\"answer\">x</section>".into())],
            Some(30),
        );
        assert!(
            d.contains("http-equiv=\"refresh\" content=\"30\"")
                && d.contains("@media print")
                && d.contains("href=\"#answer\"")
        );
        assert!(
            !d.contains("http://") && !d.contains("https://") && !d.contains(" src=\"http"),
            "nothing fetched from outside"
        );
        assert!(!document("T", "", &[], None).contains("refresh"));
        assert_eq!(
            verdicts("x: not significant at this budget"),
            "x: <span class=\"verdict no\">not significant at this budget</span>"
        );
        assert_eq!(shell_path(Path::new("/a b/c")), "'/a b/c'");
        assert_eq!(anchor("quick/tennis 1"), "quick-tennis-1");
    }
}
