//! The report's figures: each is written once as an SVG document with all its text (axes with
//! units, legends, region names, values and intervals), and the PNG is that same SVG rendered
//! by `resvg` with the system's fonts, so the two files show the same picture and words.
//!
//! Figures: learning curves (mean over seeds with a 95 % band), region importance on a drawing
//! of the hand (names, values, intervals, a labelled colour bar), a ranking plot (effect with
//! its interval and the plausible ranks per region), and the MuJoCo-rendered hand with its
//! labels and colour bar. Colours: viridis for values (perceptually uniform, readable with the
//! common colour-vision deficiencies and in grey), Okabe–Ito for lines.

use resvg::tiny_skia;
use resvg::usvg::{self, fontdb};
use std::fmt::Write as _;
use std::sync::{Arc, OnceLock};

/// An RGB colour.
pub type Rgb = [u8; 3];

/// The font stack of every figure; the PNG renderer uses the first family it finds installed.
pub const FONT_FAMILY: &str = "'DejaVu Sans', 'Liberation Sans', Arial, Helvetica, sans-serif";

/// The Debian/Ubuntu package that provides the figures' preferred font.
pub const FONT_PACKAGE: &str = "fonts-dejavu-core";

/// Pixels per SVG unit in the PNGs (2: sharp on high-density screens and in print).
pub const PNG_SCALE: f32 = 2.0;

/// Why a PNG could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No font is installed: the PNG's text could not be drawn.
    #[error(
        "no font found for the PNG figures (the SVGs are written): install one, e.g. `apt-get install {FONT_PACKAGE}`"
    )]
    NoFonts,
    /// The SVG did not parse (a bug).
    #[error("figure SVG: {0}")]
    Svg(String),
    /// Encoding or decoding a PNG failed.
    #[error("PNG: {0}")]
    Png(String),
}

const INK: Rgb = [33, 33, 33];
const MUTED: Rgb = [105, 105, 105];
const GRID: Rgb = [228, 228, 228];
const SKIN: Rgb = [243, 226, 208];
const OUTLINE: Rgb = [150, 125, 105];
const MISSING: Rgb = [214, 214, 214];

/// The Okabe–Ito palette (black left out; it is the axes' colour), in the order curves get it.
pub const OKABE_ITO: [Rgb; 7] =
    [[0, 114, 178], [213, 94, 0], [0, 158, 115], [204, 121, 167], [230, 159, 0], [86, 180, 233], [240, 228, 66]];

/// Viridis at ten evenly spaced points (matplotlib's table), interpolated linearly between.
const VIRIDIS: [Rgb; 10] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x28, 0x78],
    [0x3e, 0x49, 0x89],
    [0x31, 0x68, 0x8e],
    [0x26, 0x82, 0x8e],
    [0x1f, 0x9e, 0x89],
    [0x35, 0xb7, 0x79],
    [0x6e, 0xce, 0x58],
    [0xb5, 0xde, 0x2b],
    [0xfd, 0xe7, 0x25],
];

/// The value colour for `t` in 0..1 (viridis; clamped).
pub fn colour(t: f64) -> Rgb {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * (VIRIDIS.len() - 1) as f64;
    let i = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let f = t - i as f64;
    std::array::from_fn(|c| (VIRIDIS[i][c] as f64 * (1.0 - f) + VIRIDIS[i + 1][c] as f64 * f).round() as u8)
}

/// Black or white, whichever reads better on `bg` (relative luminance).
fn text_on(bg: Rgb) -> Rgb {
    let lin = |c: u8| {
        let c = c as f64 / 255.0;
        if c <= 0.03928 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
    };
    let l = 0.2126 * lin(bg[0]) + 0.7152 * lin(bg[1]) + 0.0722 * lin(bg[2]);
    if l > 0.22 { [0, 0, 0] } else { [255, 255, 255] }
}

fn hex(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Escape text for SVG and HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Standard base64 (for images inlined in SVG and HTML).
pub fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for ch in data.chunks(3) {
        let v = (ch[0] as u32) << 16 | (*ch.get(1).unwrap_or(&0) as u32) << 8 | *ch.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            s.push(if i <= ch.len() { A[(v >> (18 - 6 * i) & 63) as usize] as char } else { '=' });
        }
    }
    s
}

/// Text anchor.
#[derive(Clone, Copy)]
enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// An SVG document under construction (coordinates in SVG units, y down).
struct Svg {
    width: f64,
    height: f64,
    defs: String,
    body: String,
}

impl Svg {
    fn new(width: f64, height: f64) -> Svg {
        Svg { width, height, defs: String::new(), body: String::new() }
    }

    fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, extra: &str) {
        let _ = writeln!(
            self.body,
            "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{fill}\"{extra}/>",
            w.max(0.0),
            h.max(0.0)
        );
    }

    fn line(&mut self, a: (f64, f64), b: (f64, f64), stroke: Rgb, width: f64, extra: &str) {
        let _ = writeln!(
            self.body,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" stroke-width=\"{width}\"{extra}/>",
            a.0,
            a.1,
            b.0,
            b.1,
            hex(stroke)
        );
    }

    fn polyline(&mut self, pts: &[(f64, f64)], stroke: Rgb, width: f64) {
        let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = writeln!(
            self.body,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\" stroke-linejoin=\"round\" stroke-linecap=\"round\"/>",
            p.join(" "),
            hex(stroke)
        );
    }

    fn polygon(&mut self, pts: &[(f64, f64)], fill: Rgb, opacity: f64) {
        let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = writeln!(
            self.body,
            "<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"{opacity:.2}\" stroke=\"none\"/>",
            p.join(" "),
            hex(fill)
        );
    }

    #[allow(clippy::too_many_arguments)]
    fn text_full(&mut self, x: f64, y: f64, size: f64, anchor: Anchor, fill: Rgb, bold: bool, rotate: bool, s: &str) {
        let weight = if bold { " font-weight=\"bold\"" } else { "" };
        let rot = if rotate { format!(" transform=\"rotate(-90 {x:.1} {y:.1})\"") } else { String::new() };
        let _ = writeln!(
            self.body,
            "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{size}\" text-anchor=\"{}\" fill=\"{}\"{weight}{rot}>{}</text>",
            anchor.as_str(),
            hex(fill),
            esc(s)
        );
    }

    fn text(&mut self, x: f64, y: f64, size: f64, anchor: Anchor, s: &str) {
        self.text_full(x, y, size, anchor, INK, false, false, s);
    }

    /// Text with a white halo, legible over an image.
    fn halo_text(&mut self, x: f64, y: f64, size: f64, anchor: Anchor, bold: bool, s: &str) {
        let weight = if bold { " font-weight=\"bold\"" } else { "" };
        for (paint, attrs) in
            [("#ffffff", " stroke=\"#ffffff\" stroke-width=\"3\" stroke-linejoin=\"round\""), ("#212121", "")]
        {
            let _ = writeln!(
                self.body,
                "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{size}\" text-anchor=\"{}\" fill=\"{paint}\"{attrs}{weight}>{}</text>",
                anchor.as_str(),
                esc(s)
            );
        }
    }

    fn finish(self, title: &str) -> String {
        let (w, h) = (self.width, self.height);
        let defs = if self.defs.is_empty() { String::new() } else { format!("<defs>{}</defs>\n", self.defs) };
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} \
                {h:.0}\" font-family=\"{}\" role=\"img\">\n<title>{}</title>\n{defs}<rect width=\"{w:.0}\" \
                height=\"{h:.0}\" fill=\"#ffffff\"/>\n{}</svg>\n",
            esc(FONT_FAMILY),
            esc(title),
            self.body
        )
    }
}

/// `text` in lines of at most about `width` characters, broken at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split(' ') {
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// Up to about `n` round tick values covering `lo..hi` (steps of 1, 2 or 5 times a power of ten).
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].into_iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// A tick label with as many decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize + usize::from((step / 10f64.powf(step.log10().floor()) - 2.5).abs() < 1e-9)
    };
    let s = format!("{v:.digits$}");
    if s.starts_with('-') && s.trim_start_matches(['-', '0', '.']).is_empty() { s[1..].to_string() } else { s }
}

// ---------------------------------------------------------------------------------------------
// Learning curves.

/// One configuration's curve: the mean over seeds per epoch and its band.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveLine {
    /// Legend text (configuration label).
    pub label: String,
    /// Seeds averaged.
    pub seeds: usize,
    /// Mean smoothed value per epoch (epoch 1 first).
    pub mean: Vec<f64>,
    /// Lower and upper band per epoch (same length as `mean`), with two or more seeds.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// What a curve figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePlot {
    /// Title.
    pub title: String,
    /// The y axis with its unit.
    pub y_label: String,
    /// What the bands are (shown under the legend).
    pub band_meaning: String,
    /// The lines.
    pub lines: Vec<CurveLine>,
}

/// Learning curves: epoch on x, the smoothed score on y, each configuration's mean over seeds
/// as a line with its band, a legend with the seeds of each.
pub fn curves(p: &CurvePlot) -> String {
    let (w, left, right, top) = (760.0, 78.0, 740.0, 52.0);
    let plot_h = 300.0;
    let bottom = top + plot_h;
    let legend_rows = p.lines.len().max(1) as f64;
    let note = wrap(&p.band_meaning, 120);
    let h = bottom + 58.0 + 18.0 * legend_rows + 8.0 + 14.0 * note.len() as f64;
    let mut s = Svg::new(w, h);
    let n = p.lines.iter().map(|l| l.mean.len()).max().unwrap_or(0).max(2);
    let values = p
        .lines
        .iter()
        .flat_map(|l| l.mean.iter().chain(l.band.iter().flat_map(|b| b.0.iter().chain(b.1.iter()))))
        .copied()
        .filter(|v| v.is_finite());
    let (ymin, ymax) = values.fold((0.0f64, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let ymax = if ymax.is_finite() && ymax > ymin { ymax + 0.05 * (ymax - ymin) } else { ymin + 1.0 };
    let yt = ticks(ymin, ymax, 6);
    let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
    let ymin = ymin.min(yt.first().copied().unwrap_or(ymin));
    let xt = ticks(1.0, n as f64, 8);
    let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
    let px = |epoch: f64| left + (right - left) * (epoch - 1.0) / (n as f64 - 1.0);
    let py = |v: f64| bottom - plot_h * ((v - ymin) / (ymax - ymin)).clamp(0.0, 1.0);
    s.text_full(w / 2.0, 24.0, 15.0, Anchor::Middle, INK, true, false, &p.title);
    for &t in &yt {
        s.line((left, py(t)), (right, py(t)), GRID, 1.0, "");
        s.text(left - 8.0, py(t) + 4.0, 11.0, Anchor::End, &tick_label(t, ystep));
    }
    for &t in xt.iter().filter(|t| **t >= 1.0) {
        s.line((px(t), bottom), (px(t), bottom + 5.0), INK, 1.0, "");
        s.text(px(t), bottom + 18.0, 11.0, Anchor::Middle, &tick_label(t, xstep));
    }
    s.line((left, bottom), (right, bottom), INK, 1.2, "");
    s.line((left, top), (left, bottom), INK, 1.2, "");
    s.text(w / 2.0 + (left - 20.0) / 2.0, bottom + 38.0, 12.0, Anchor::Middle, "training epoch");
    s.text_full(20.0, top + plot_h / 2.0, 12.0, Anchor::Middle, INK, false, true, &p.y_label);
    // Thin the lines to at most about 600 points.
    let step = (n / 600).max(1);
    let pick =
        |len: usize| (0..len).step_by(step).chain(std::iter::once(len.saturating_sub(1))).filter(move |i| *i < len);
    for (k, l) in p.lines.iter().enumerate() {
        let c = OKABE_ITO[k % OKABE_ITO.len()];
        if let Some((lo, hi)) = &l.band {
            let len = lo.len().min(hi.len()).min(l.mean.len());
            let mut pts: Vec<(f64, f64)> = pick(len).map(|i| (px(i as f64 + 1.0), py(hi[i]))).collect();
            let back: Vec<(f64, f64)> = pick(len).map(|i| (px(i as f64 + 1.0), py(lo[i]))).collect();
            pts.extend(back.into_iter().rev());
            s.polygon(&pts, c, 0.22);
        }
        let pts: Vec<(f64, f64)> = pick(l.mean.len())
            .filter(|i| l.mean[*i].is_finite())
            .map(|i| (px(i as f64 + 1.0), py(l.mean[i])))
            .collect();
        s.polyline(&pts, c, 2.2);
        let ly = bottom + 62.0 + 18.0 * k as f64;
        if l.band.is_some() {
            s.rect(left, ly - 9.0, 26.0, 12.0, &hex(c), " fill-opacity=\"0.22\"");
        }
        s.line((left, ly - 3.0), (left + 26.0, ly - 3.0), c, 2.5, "");
        let seeds = match (l.seeds, l.band.is_some()) {
            (1, _) => "1 seed, no band".to_string(),
            (n, true) => format!("mean of {n} seeds with band"),
            (n, false) => format!("mean of {n} seeds"),
        };
        s.text(left + 34.0, ly + 1.0, 12.0, Anchor::Start, &format!("{} ({seeds})", l.label));
    }
    for (i, line) in note.iter().enumerate() {
        s.text_full(
            left,
            bottom + 62.0 + 18.0 * legend_rows + 14.0 * i as f64,
            10.5,
            Anchor::Start,
            MUTED,
            false,
            false,
            line,
        );
    }
    s.finish(&p.title)
}

// ---------------------------------------------------------------------------------------------
// The hand drawing.

/// One region on the hand drawing.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatRegion {
    /// Name.
    pub name: String,
    /// Centre on the 0-100 drawing (`draw` in mjcf/regions.toml), y up.
    pub draw: [f64; 2],
    /// Value 0..1; `None`: no value (fixed, absent or not estimable), drawn hatched grey.
    pub value: Option<f64>,
    /// Its interval, 0..1.
    pub ci: Option<(f64, f64)>,
    /// Finger (`FF`, `MF`, `RF`, `LF`, `TH`), for the outline.
    pub finger: String,
}

/// What a heat map shows.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// The colour bar's caption (what 0 and 1 mean).
    pub scale: String,
    /// What the intervals are.
    pub interval: String,
    /// The 19 regions.
    pub regions: Vec<HeatRegion>,
}

const HAND_X0: f64 = 30.0;
const HAND_Y0: f64 = 92.0;
const HAND_K: f64 = 5.6;

fn hand_point(p: [f64; 2]) -> (f64, f64) {
    (HAND_X0 + p[0] * HAND_K, HAND_Y0 + (100.0 - p[1]) * HAND_K)
}

/// The outline of a right hand seen from the palm side through the regions' centres: the palm,
/// each finger as a rounded bar from the palm to just past its distal region, the thumb's chain.
fn hand_outline(s: &mut Svg, regions: &[HeatRegion]) {
    let mut parts: Vec<(Vec<(f64, f64)>, f64)> = Vec::new();
    for f in ["FF", "MF", "RF", "LF", "TH"] {
        let mut pts: Vec<[f64; 2]> = regions.iter().filter(|r| r.finger == f).map(|r| r.draw).collect();
        if pts.is_empty() {
            continue;
        }
        pts.sort_by(|a, b| a[1].total_cmp(&b[1]));
        // Extend past the tip along the last segment.
        let n = pts.len();
        if n >= 2 {
            let (a, b) = (pts[n - 2], pts[n - 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = (dx * dx + dy * dy).sqrt().max(1e-9);
            pts.push([b[0] + dx / len * 5.0, b[1] + dy / len * 5.0]);
        }
        let width = if f == "TH" { 12.5 } else { 11.5 };
        parts.push((pts.iter().map(|p| hand_point(*p)).collect(), width * HAND_K));
    }
    let palm: Vec<(f64, f64)> =
        [[14.0, 4.0], [66.0, 4.0], [74.0, 14.0], [76.0, 30.0], [70.0, 48.0], [56.0, 52.0], [14.0, 50.0], [11.0, 30.0]]
            .iter()
            .map(|p| hand_point(*p))
            .collect();
    let palm_d = |pts: &[(f64, f64)]| {
        pts.iter()
            .enumerate()
            .map(|(i, (x, y))| format!("{}{x:.1},{y:.1}", if i == 0 { "M" } else { "L" }))
            .collect::<String>()
            + "Z"
    };
    // Outline first (wider strokes), then the skin over it: one silhouette with one outline.
    for (colour, grow) in [(OUTLINE, 3.0), (SKIN, 0.0)] {
        let c = hex(colour);
        let _ = writeln!(
            s.body,
            "<path d=\"{}\" fill=\"{c}\" stroke=\"{c}\" stroke-width=\"{:.1}\" stroke-linejoin=\"round\"/>",
            palm_d(&palm),
            16.0 + grow
        );
        for (pts, width) in &parts {
            let d = pts
                .iter()
                .enumerate()
                .map(|(i, (x, y))| format!("{}{x:.1},{y:.1}", if i == 0 { "M" } else { "L" }))
                .collect::<String>();
            let _ = writeln!(
                s.body,
                "<path d=\"{d}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"{:.1}\" stroke-linecap=\"round\" stroke-linejoin=\"round\"/>",
                width + grow
            );
        }
    }
    let (lx, ly) = hand_point([2.0, 2.0]);
    s.text_full(lx, ly, 10.5, Anchor::Start, MUTED, false, false, "right hand, palm side");
}

/// A horizontal colour bar from `range.0` to `range.1` with ticks and a caption, its left edge
/// at `x`.
fn colour_bar(s: &mut Svg, x: f64, y: f64, width: f64, caption: &str, range: (f64, f64)) {
    let id = "viridis";
    if !s.defs.contains(id) {
        let stops: String = (0..VIRIDIS.len())
            .map(|i| {
                let t = i as f64 / (VIRIDIS.len() - 1) as f64;
                format!("<stop offset=\"{t:.3}\" stop-color=\"{}\"/>", hex(colour(t)))
            })
            .collect();
        let _ =
            write!(s.defs, "<linearGradient id=\"{id}\" x1=\"0\" y1=\"0\" x2=\"1\" y2=\"0\">{stops}</linearGradient>");
    }
    s.rect(x, y, width, 14.0, &format!("url(#{id})"), " stroke=\"#555555\" stroke-width=\"0.6\"");
    let span = range.1 - range.0;
    let tick_values = if span > 0.0 { ticks(range.0, range.1, 5) } else { vec![range.0] };
    let step = if tick_values.len() > 1 { tick_values[1] - tick_values[0] } else { 1.0 };
    for t in tick_values {
        let tx = x + if span > 0.0 { width * (t - range.0) / span } else { 0.0 };
        s.line((tx, y + 14.0), (tx, y + 19.0), INK, 1.0, "");
        s.text(tx, y + 31.0, 11.0, Anchor::Middle, &tick_label(t, step));
    }
    // Its caption may run a quarter wider than the bar, on two lines at most (the figures leave
    // room for two).
    let lines = wrap(caption, (width * 1.25 / 6.4) as usize);
    for (i, line) in lines.iter().take(2).enumerate() {
        s.text(x + width / 2.0, y + 48.0 + 14.0 * i as f64, 11.5, Anchor::Middle, line);
    }
}

fn hatch(s: &mut Svg) -> &'static str {
    let id = "nodata";
    if !s.defs.contains("id=\"nodata\"") {
        let _ = write!(
            s.defs,
            "<pattern id=\"{id}\" width=\"6\" height=\"6\" patternUnits=\"userSpaceOnUse\" \
                patternTransform=\"rotate(45)\"><rect width=\"6\" height=\"6\" fill=\"{}\"/><line x1=\"0\" y1=\"0\" \
                x2=\"0\" y2=\"6\" stroke=\"#a8a8a8\" stroke-width=\"2\"/></pattern>",
            hex(MISSING)
        );
    }
    "url(#nodata)"
}

/// Region importance on the hand drawing: each region a patch coloured by its value with its
/// name and value inside, under it a bar with its interval (track 0 to 1, the interval dark,
/// a tick at the estimate) and the interval's numbers; a colour bar with its caption.
pub fn heat_map(m: &HeatMap) -> String {
    let (w, h) = (640.0, 760.0);
    let mut s = Svg::new(w, h);
    s.text_full(w / 2.0, 24.0, 15.0, Anchor::Middle, INK, true, false, &m.title);
    s.text_full(w / 2.0, 44.0, 11.0, Anchor::Middle, MUTED, false, false, &m.interval);
    hand_outline(&mut s, &m.regions);
    let (pw, ph) = (50.0, 30.0);
    for r in &m.regions {
        let (x, y) = hand_point(r.draw);
        let (fill, fg) = match r.value {
            Some(v) => (hex(colour(v)), text_on(colour(v))),
            None => (hatch(&mut s).to_string(), INK),
        };
        s.rect(x - pw / 2.0, y - ph / 2.0, pw, ph, &fill, " rx=\"5\" stroke=\"#3a3a3a\" stroke-width=\"0.8\"");
        s.text_full(x, y - 3.0, 10.0, Anchor::Middle, fg, true, false, &r.name);
        s.text_full(
            x,
            y + 10.0,
            10.0,
            Anchor::Middle,
            fg,
            false,
            false,
            &r.value.map_or_else(|| "n/a".to_string(), |v| format!("{v:.2}")),
        );
        let (bx, by, bw) = (x - pw / 2.0, y + ph / 2.0 + 3.0, pw);
        if let Some((lo, hi)) = r.ci {
            let (lo, hi) = (lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0));
            s.rect(bx, by, bw, 4.0, "#d0d0d0", "");
            s.rect(bx + bw * lo, by, (bw * (hi - lo)).max(1.0), 4.0, "#404040", "");
            if let Some(v) = r.value {
                s.rect(
                    bx + bw * v.clamp(0.0, 1.0) - 1.0,
                    by - 2.0,
                    2.0,
                    8.0,
                    &hex(colour(v)),
                    " stroke=\"#000000\" stroke-width=\"0.5\"",
                );
            }
            s.text(x, by + 14.0, 8.5, Anchor::Middle, &format!("[{lo:.2}, {hi:.2}]"));
        }
    }
    colour_bar(&mut s, 120.0, h - 86.0, 400.0, &m.scale, (0.0, 1.0));
    let nodata = hatch(&mut s);
    s.rect(120.0, h - 26.0, 22.0, 12.0, nodata, " stroke=\"#3a3a3a\" stroke-width=\"0.6\"");
    s.text_full(
        148.0,
        h - 16.0,
        10.5,
        Anchor::Start,
        MUTED,
        false,
        false,
        "no value: fixed in every configuration, absent, or not estimable",
    );
    s.finish(&m.title)
}

// ---------------------------------------------------------------------------------------------
// The ranking plot.

/// One region of the ranking plot.
#[derive(Debug, Clone, PartialEq)]
pub struct RankRow {
    /// Region name.
    pub name: String,
    /// Its effect (`None`: not estimable).
    pub effect: Option<f64>,
    /// Its interval.
    pub ci: Option<(f64, f64)>,
    /// Plausible ranks, best and worst.
    pub rank_set: Option<(usize, usize)>,
    /// Top-k frequency.
    pub p_top_k: Option<f64>,
    /// Why it has no effect.
    pub note: Option<String>,
}

/// What a ranking plot shows.
#[derive(Debug, Clone, PartialEq)]
pub struct RankPlot {
    /// Title.
    pub title: String,
    /// The x axis with its unit.
    pub x_label: String,
    /// What the intervals and the rank sets are.
    pub footnote: String,
    /// `k` of the top-k frequency.
    pub top_k: usize,
    /// Regions (any order: sorted here, best first, the not estimable last).
    pub rows: Vec<RankRow>,
}

/// Each region's effect as a point with its interval, best first, a zero line, and on the right
/// its plausible ranks and top-k frequency.
pub fn ranking(p: &RankPlot) -> String {
    let mut rows: Vec<&RankRow> = p.rows.iter().filter(|r| r.effect.is_some()).collect();
    rows.sort_by(|a, b| b.effect.unwrap_or(f64::NAN).total_cmp(&a.effect.unwrap_or(f64::NAN)));
    let missing: Vec<&RankRow> = p.rows.iter().filter(|r| r.effect.is_none()).collect();
    let (w, left, right, top, row_h) = (760.0, 84.0, 560.0, 70.0, 22.0);
    let bottom = top + row_h * rows.len().max(1) as f64;
    let note = wrap(&p.footnote, 115);
    let h = bottom + 66.0 + if missing.is_empty() { 0.0 } else { 20.0 } + 14.0 * note.len() as f64;
    let mut s = Svg::new(w, h);
    s.text_full(w / 2.0, 24.0, 15.0, Anchor::Middle, INK, true, false, &p.title);
    let vals =
        rows.iter().flat_map(|r| [r.effect, r.ci.map(|c| c.0), r.ci.map(|c| c.1)]).flatten().filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let pad = ((hi - lo) * 0.06).max(1e-6);
    let xt = ticks(lo - pad, hi + pad, 6);
    let step = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
    let (lo, hi) =
        ((lo - pad).min(xt.first().copied().unwrap_or(lo)), (hi + pad).max(xt.last().copied().unwrap_or(hi)));
    let px = |v: f64| left + (right - left) * (v - lo) / (hi - lo).max(1e-12);
    for i in (0..rows.len()).step_by(2) {
        s.rect(8.0, top + row_h * i as f64, w - 16.0, row_h, "#f4f4f4", "");
    }
    // The rank columns only where there are ranks (a forest of gains has none).
    let ranked = p.top_k > 0 || rows.iter().any(|r| r.rank_set.is_some() || r.p_top_k.is_some());
    if ranked {
        s.text_full(right + 20.0, top - 10.0, 11.0, Anchor::Start, INK, true, false, "plausible ranks");
        s.text_full(right + 124.0, top - 10.0, 11.0, Anchor::Start, INK, true, false, &format!("top-{}", p.top_k));
    }
    for &t in &xt {
        s.line((px(t), top), (px(t), bottom), GRID, 1.0, "");
        s.line((px(t), bottom), (px(t), bottom + 5.0), INK, 1.0, "");
        s.text(px(t), bottom + 18.0, 11.0, Anchor::Middle, &tick_label(t, step));
    }
    s.line((px(0.0), top - 4.0), (px(0.0), bottom), MUTED, 1.2, " stroke-dasharray=\"4 3\"");
    s.line((left, bottom), (right, bottom), INK, 1.2, "");
    s.text((left + right) / 2.0, bottom + 38.0, 12.0, Anchor::Middle, &p.x_label);
    for (i, r) in rows.iter().enumerate() {
        let y = top + row_h * (i as f64 + 0.5);
        s.text(left - 10.0, y + 4.0, 11.5, Anchor::End, &r.name);
        let c = OKABE_ITO[0];
        if let Some((a, b)) = r.ci {
            s.line((px(a), y), (px(b), y), c, 2.0, "");
            s.line((px(a), y - 5.0), (px(a), y + 5.0), c, 1.5, "");
            s.line((px(b), y - 5.0), (px(b), y + 5.0), c, 1.5, "");
        }
        if let Some(e) = r.effect {
            let _ = writeln!(
                s.body,
                "<circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"4.5\" fill=\"{}\" stroke=\"#ffffff\" stroke-width=\"1\"/>",
                px(e),
                hex(c)
            );
        }
        if ranked {
            let ranks =
                r.rank_set.map_or("-".to_string(), |(a, b)| if a == b { a.to_string() } else { format!("{a} to {b}") });
            s.text(right + 20.0, y + 4.0, 11.5, Anchor::Start, &ranks);
            let top = r.p_top_k.map_or("-".to_string(), |v| format!("{v:.2}"));
            s.text(right + 124.0, y + 4.0, 11.5, Anchor::Start, &top);
        }
    }
    let mut y = bottom + 58.0;
    if !missing.is_empty() {
        let names: Vec<String> = missing.iter().map(|r| r.name.clone()).collect();
        s.text_full(left, y, 10.5, Anchor::Start, MUTED, false, false, &format!("not estimable: {}", names.join(", ")));
        y += 20.0;
    }
    for (i, line) in note.iter().enumerate() {
        s.text_full(left, y + 14.0 * i as f64, 10.5, Anchor::Start, MUTED, false, false, line);
    }
    s.finish(&p.title)
}

// ---------------------------------------------------------------------------------------------
// Cost against score.

/// One point of the cost-score plane.
#[derive(Debug, Clone, PartialEq)]
pub struct CostPoint {
    /// Label drawn beside it.
    pub name: String,
    /// Cost.
    pub cost: f64,
    /// Mean score.
    pub score: f64,
    /// Its interval.
    pub ci: Option<(f64, f64)>,
    /// On the Pareto front.
    pub on_front: bool,
}

/// What a cost-score plot shows.
#[derive(Debug, Clone, PartialEq)]
pub struct CostPlot {
    /// Title.
    pub title: String,
    /// The x axis with its unit.
    pub x_label: String,
    /// The y axis with its unit.
    pub y_label: String,
    /// What the bars are.
    pub footnote: String,
    /// Points.
    pub points: Vec<CostPoint>,
}

/// Each point at its cost and mean score with its interval; the Pareto front joined as a step line
/// and its points filled, the others hollow. Front points are always labelled; another point is
/// labelled where its label overlaps none drawn before (the tables hold every point).
pub fn cost_score(p: &CostPlot) -> String {
    let (w, left, right, top, bottom) = (760.0, 70.0, 620.0, 56.0, 420.0);
    let note = wrap(&p.footnote, 115);
    let h = bottom + 60.0 + 14.0 * note.len() as f64;
    let mut s = Svg::new(w, h);
    s.text_full(w / 2.0, 26.0, 15.0, Anchor::Middle, INK, true, false, &p.title);
    let finite = |v: &f64| v.is_finite();
    let xs: Vec<f64> = p.points.iter().map(|q| q.cost).filter(finite).collect();
    let ys: Vec<f64> = p
        .points
        .iter()
        .flat_map(|q| [Some(q.score), q.ci.map(|c| c.0), q.ci.map(|c| c.1)])
        .flatten()
        .filter(finite)
        .collect();
    let span = |v: &[f64]| v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
    let (x0, x1) = span(&xs);
    let (y0, y1) = span(&ys);
    let (x0, x1) = if x0.is_finite() { (x0.min(0.0), x1.max(x0 + 1.0)) } else { (0.0, 1.0) };
    let (y0, y1) = if y0.is_finite() { (y0, y1.max(y0 + 1e-6)) } else { (0.0, 1.0) };
    let (xpad, ypad) = ((x1 - x0) * 0.05, (y1 - y0) * 0.08);
    let (x0, x1, y0, y1) = (x0 - xpad, x1 + xpad, y0 - ypad, y1 + ypad);
    let px = |v: f64| left + (right - left) * (v - x0) / (x1 - x0);
    let py = |v: f64| bottom - (bottom - top) * (v - y0) / (y1 - y0);
    let xt = ticks(x0, x1, 8);
    let yt = ticks(y0, y1, 6);
    let step = |t: &[f64]| if t.len() > 1 { t[1] - t[0] } else { 1.0 };
    for &t in &xt {
        s.line((px(t), top), (px(t), bottom), GRID, 1.0, "");
        s.text(px(t), bottom + 18.0, 11.0, Anchor::Middle, &tick_label(t, step(&xt)));
    }
    for &t in &yt {
        s.line((left, py(t)), (right, py(t)), GRID, 1.0, "");
        s.text(left - 8.0, py(t) + 4.0, 11.0, Anchor::End, &tick_label(t, step(&yt)));
    }
    s.line((left, bottom), (right, bottom), INK, 1.2, "");
    s.line((left, top), (left, bottom), INK, 1.2, "");
    s.text((left + right) / 2.0, bottom + 40.0, 12.0, Anchor::Middle, &p.x_label);
    s.text_full(22.0, (top + bottom) / 2.0, 12.0, Anchor::Middle, INK, false, true, &p.y_label);
    let mut front: Vec<&CostPoint> = p.points.iter().filter(|q| q.on_front).collect();
    front.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let mut steps = Vec::new();
    for (i, q) in front.iter().enumerate() {
        if i > 0 {
            steps.push((px(q.cost), py(front[i - 1].score)));
        }
        steps.push((px(q.cost), py(q.score)));
    }
    if steps.len() > 1 {
        s.polyline(&steps, OKABE_ITO[1], 1.5);
    }
    // Front points first, so theirs are the labels that are always placed.
    let mut order: Vec<&CostPoint> = p.points.iter().collect();
    order.sort_by_key(|q| !q.on_front);
    // Labels avoid every point and every label placed before them.
    let mut boxes: Vec<(f64, f64, f64, f64)> =
        p.points.iter().map(|q| (px(q.cost) - 5.0, py(q.score) - 5.0, px(q.cost) + 5.0, py(q.score) + 5.0)).collect();
    let overlaps = |b: (f64, f64, f64, f64), boxes: &[(f64, f64, f64, f64)]| {
        boxes.iter().any(|o| b.0 < o.2 && o.0 < b.2 && b.1 < o.3 && o.1 < b.3)
    };
    for q in &order {
        let (x, y) = (px(q.cost), py(q.score));
        let c = if q.on_front { OKABE_ITO[1] } else { OKABE_ITO[0] };
        if let Some((a, b)) = q.ci {
            s.line((x, py(a)), (x, py(b)), c, 1.5, "");
        }
        let fill = if q.on_front { hex(c) } else { "#ffffff".to_string() };
        let _ = writeln!(
            s.body,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4.5\" fill=\"{fill}\" stroke=\"{}\" stroke-width=\"1.5\"/>",
            hex(c)
        );
        let width = 6.3 * q.name.chars().count() as f64;
        let places = [
            (x + 7.0, y - 6.0, Anchor::Start),
            (x + 7.0, y + 14.0, Anchor::Start),
            (x - 7.0, y - 6.0, Anchor::End),
            (x - 7.0, y + 14.0, Anchor::End),
        ];
        let fits = |(tx, _, anchor): &(f64, f64, Anchor)| {
            let x_from = if matches!(anchor, Anchor::End) { tx - width } else { *tx };
            x_from >= left + 2.0 && x_from + width <= w - 4.0
        };
        let boxed = |(tx, ty, anchor): &(f64, f64, Anchor)| {
            let x_from = if matches!(anchor, Anchor::End) { tx - width } else { *tx };
            (x_from, ty - 10.0, x_from + width, ty + 2.0)
        };
        let free = places.iter().filter(|pl| fits(pl)).find(|pl| !overlaps(boxed(pl), &boxes));
        // A front point's label goes where it fits best; another's only where it overlaps none.
        let chosen = free.or_else(|| if q.on_front { places.iter().find(|pl| fits(pl)) } else { None });
        if let Some(pl) = chosen {
            boxes.push(boxed(pl));
            s.halo_text(pl.0, pl.1, 10.5, pl.2, q.on_front, &q.name);
        }
    }
    for (i, line) in note.iter().enumerate() {
        s.text_full(left, bottom + 62.0 + 14.0 * i as f64, 10.5, Anchor::Start, MUTED, false, false, line);
    }
    s.finish(&p.title)
}

// ---------------------------------------------------------------------------------------------
// The MuJoCo-rendered hand.

/// A region's label on the rendered hand.
#[derive(Debug, Clone, PartialEq)]
pub struct HandLabel {
    /// Region name.
    pub name: String,
    /// Its centre in the render, pixels from the top left.
    pub at: (f64, f64),
    /// The number shown under its name (`None`: the name only).
    pub value: Option<f64>,
    /// Its interval, shown under the number.
    pub ci: Option<(f64, f64)>,
}

/// Where the rendered hand sits in its figure, in figure units (CSS pixels): the figure is
/// [`HAND_FIGURE_WIDTH`] wide, the width of the picture column of the report's answer card, so
/// the card shows it at its own size and its labels at theirs.
pub const HAND_VIEW: (f64, f64) = (480.0, 600.0);

/// The rendered hand's figure width in units (the render and a margin each side).
pub const HAND_FIGURE_WIDTH: f64 = 520.0;

/// The size to render the hand at, in pixels: [`HAND_VIEW`] at [`PNG_SCALE`], so the figure's
/// PNG draws the render pixel for pixel (no resampling).
pub fn hand_render_size() -> (u32, u32) {
    let scale = f64::from(PNG_SCALE);
    ((HAND_VIEW.0 * scale).round() as u32, (HAND_VIEW.1 * scale).round() as u32)
}

/// What the rendered-hand figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct HandImage {
    /// Title.
    pub title: String,
    /// The colour bar's caption.
    pub scale: String,
    /// Whether to draw the colour bar.
    pub with_bar: bool,
    /// The values the bar's ends stand for (0 and 1 for importance; 0 N and the largest mean
    /// force for forces).
    pub range: (f64, f64),
    /// The rendered PNG.
    pub png: Vec<u8>,
    /// Its size in pixels; it is shown at this over [`PNG_SCALE`] figure units.
    pub size: (u32, u32),
    /// Labels at the regions.
    pub labels: Vec<HandLabel>,
}

/// The rendered hand as an SVG (the image inline, the labels and the colour bar as text) and the
/// same figure as PNG (the image drawn first, then the rest of the SVG over it). The render is
/// shown at its size over [`PNG_SCALE`], so a render of [`hand_render_size`] fills [`HAND_VIEW`]
/// and the PNG holds it unscaled.
pub fn hand_image(m: &HandImage) -> Result<(String, Vec<u8>), PlotError> {
    let per_unit = f64::from(PNG_SCALE);
    let (iw, ih) = (f64::from(m.size.0) / per_unit, f64::from(m.size.1) / per_unit);
    let w = (iw + 40.0).max(HAND_FIGURE_WIDTH);
    let title = wrap(&m.title, ((w / 8.5) as usize).max(20));
    let (x0, y0) = ((w - iw) / 2.0, 24.0 + 18.0 * title.len() as f64);
    let h = y0 + ih + if m.with_bar { 80.0 } else { 16.0 };
    let overlay = |with_image: bool| {
        let mut s = Svg::new(w, h);
        for (i, line) in title.iter().enumerate() {
            s.text_full(w / 2.0, 22.0 + 18.0 * i as f64, 14.0, Anchor::Middle, INK, true, false, line);
        }
        if with_image {
            let _ = writeln!(
                s.body,
                "<image x=\"{x0}\" y=\"{y0}\" width=\"{iw}\" height=\"{ih}\" href=\"data:image/png;base64,{}\"/>",
                base64(&m.png)
            );
        }
        for l in &m.labels {
            let (u, v) = (l.at.0 / per_unit, l.at.1 / per_unit);
            if u < 0.0 || v < 0.0 || u > iw || v > ih {
                continue;
            }
            let (x, y) = (x0 + u, y0 + v);
            match l.value {
                Some(value) => {
                    let top = if l.ci.is_some() { y - 7.0 } else { y - 1.0 };
                    s.halo_text(x, top, 11.0, Anchor::Middle, true, &l.name);
                    s.halo_text(x, top + 11.5, 10.5, Anchor::Middle, false, &format!("{value:.2}"));
                    if let Some((lo, hi)) = l.ci {
                        s.halo_text(x, top + 22.5, 9.5, Anchor::Middle, false, &format!("[{lo:.2}, {hi:.2}]"));
                    }
                }
                None => s.halo_text(x, y + 4.0, 9.5, Anchor::Middle, false, &l.name),
            }
        }
        if m.with_bar {
            colour_bar(&mut s, w / 2.0 - 200.0, y0 + ih + 10.0, 400.0, &m.scale, m.range);
        }
        s.finish(&m.title)
    };
    let svg = overlay(true);
    let base = tiny_skia::Pixmap::decode_png(&m.png).map_err(|e| PlotError::Png(e.to_string()))?;
    let png = render_png_over(&overlay(false), Some((&base, x0, y0, iw / f64::from(m.size.0))))?;
    Ok((svg, png))
}

// ---------------------------------------------------------------------------------------------
// SVG to PNG.

/// The system's fonts, loaded once per process.
fn fonts() -> Result<Arc<fontdb::Database>, PlotError> {
    static FONTS: OnceLock<Option<Arc<fontdb::Database>>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = fontdb::Database::new();
            db.load_system_fonts();
            if db.is_empty() {
                return None;
            }
            for family in ["DejaVu Sans", "Liberation Sans", "Arial", "Helvetica"] {
                if db.faces().any(|f| f.families.iter().any(|(n, _)| n == family)) {
                    db.set_sans_serif_family(family);
                    break;
                }
            }
            Some(Arc::new(db))
        })
        .clone()
        .ok_or(PlotError::NoFonts)
}

/// Render an SVG document to PNG at [`PNG_SCALE`] pixels per unit.
pub fn png(svg: &str) -> Result<Vec<u8>, PlotError> {
    render_png_over(svg, None)
}

/// Render `svg` at [`PNG_SCALE`]; `under`: an image drawn first, its top left at `(x, y)` in SVG
/// units, at `units_per_pixel` SVG units per image pixel.
fn render_png_over(svg: &str, under: Option<(&tiny_skia::Pixmap, f64, f64, f64)>) -> Result<Vec<u8>, PlotError> {
    let opt = usvg::Options { fontdb: fonts()?, font_family: "DejaVu Sans".into(), ..usvg::Options::default() };
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| PlotError::Svg(e.to_string()))?;
    let size = tree.size();
    let (w, h) = ((size.width() * PNG_SCALE).ceil() as u32, (size.height() * PNG_SCALE).ceil() as u32);
    let mut pixmap =
        tiny_skia::Pixmap::new(w, h).ok_or_else(|| PlotError::Png(format!("cannot make a {w} x {h} image")))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    let scale = tiny_skia::Transform::from_scale(PNG_SCALE, PNG_SCALE);
    match under {
        None => resvg::render(&tree, scale, &mut pixmap.as_mut()),
        Some((img, x, y, units_per_pixel)) => {
            // The image first, then the figure without its white background over it.
            let k = units_per_pixel as f32 * PNG_SCALE;
            let t = tiny_skia::Transform::from_row(k, 0.0, 0.0, k, x as f32 * PNG_SCALE, y as f32 * PNG_SCALE);
            pixmap.draw_pixmap(
                0,
                0,
                img.as_ref(),
                &tiny_skia::PixmapPaint { quality: tiny_skia::FilterQuality::Bicubic, ..Default::default() },
                t,
                None,
            );
            let no_background = svg.replacen("fill=\"#ffffff\"/>", "fill=\"none\"/>", 1);
            let tree = usvg::Tree::from_str(&no_background, &opt).map_err(|e| PlotError::Svg(e.to_string()))?;
            resvg::render(&tree, scale, &mut pixmap.as_mut());
        }
    }
    pixmap.encode_png().map_err(|e| PlotError::Png(e.to_string()))
}

/// Whether the PNG figures can be made here (a font is installed); the reason if not.
pub fn png_available() -> Result<(), PlotError> {
    fonts().map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether a font is installed for the PNGs; without one the test is skipped, with a message,
    /// and under `CI` (set by `.ci/run`, which installs one) that is a failure.
    fn fonts_or_skip() -> bool {
        if png_available().is_ok() {
            return true;
        }
        let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0");
        assert!(!ci, "CI is set, so this may not be skipped: no system font ({FONT_PACKAGE})");
        eprintln!("SKIPPED: no system font ({FONT_PACKAGE})");
        false
    }

    /// The colours of a decoded PNG, as a count of pixels per distinct colour.
    fn pixels(png: &[u8]) -> tiny_skia::Pixmap {
        tiny_skia::Pixmap::decode_png(png).unwrap()
    }

    fn dark_pixels(p: &tiny_skia::Pixmap, x0: u32, y0: u32, x1: u32, y1: u32) -> usize {
        let mut n = 0;
        for y in y0..y1.min(p.height()) {
            for x in x0..x1.min(p.width()) {
                let c = p.pixel(x, y).unwrap();
                if (c.red() as u32 + c.green() as u32 + c.blue() as u32) < 300 {
                    n += 1;
                }
            }
        }
        n
    }

    #[test]
    fn long_notes_wrap_at_spaces() {
        assert_eq!(wrap("aa bb cc dd", 5), vec!["aa bb", "cc dd"]);
        assert_eq!(wrap("averyveryverylongword x", 5), vec!["averyveryverylongword", "x"]);
    }

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(ticks(1.0, 120.0, 8), vec![20.0, 40.0, 60.0, 80.0, 100.0, 120.0]);
        let t = ticks(-0.37, 0.52, 6);
        assert!(t.first().unwrap() >= &-0.37 && t.last().unwrap() <= &0.52 && t.len() >= 4, "{t:?}");
        assert_eq!(tick_label(0.25, 0.25), "0.25");
        assert_eq!(tick_label(-0.0, 0.2), "0.0");
        assert_eq!(tick_label(40.0, 20.0), "40");
    }

    #[test]
    fn viridis_runs_from_purple_to_yellow_and_text_contrasts() {
        assert_eq!(colour(0.0), [0x44, 0x01, 0x54]);
        assert_eq!(colour(1.0), [0xfd, 0xe7, 0x25]);
        assert_eq!(colour(f64::NAN), colour(0.0));
        assert_eq!(text_on(colour(0.0)), [255, 255, 255]);
        assert_eq!(text_on(colour(1.0)), [0, 0, 0]);
        // Lightness rises monotonically (readable in grey).
        let grey = |c: Rgb| 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64;
        assert!((0..20).all(|i| grey(colour(i as f64 / 20.0)) < grey(colour((i + 1) as f64 / 20.0))));
        assert_eq!(base64(b"Ma"), "TWE=");
        assert_eq!(base64(b"Man"), "TWFu");
    }

    fn curve_plot() -> CurvePlot {
        let mean: Vec<f64> = (0..120).map(|i| 10.0 * (1.0 - (-(i as f64) / 30.0).exp())).collect();
        CurvePlot {
            title: "synth: learning curves".into(),
            y_label: "consecutive successes (moving average of 50 epochs)".into(),
            band_meaning: "bands: 95 % t-interval of the mean over seeds".into(),
            lines: vec![
                CurveLine {
                    label: "B1".into(),
                    seeds: 3,
                    band: Some((mean.iter().map(|v| v - 1.0).collect(), mean.iter().map(|v| v + 1.0).collect())),
                    mean: mean.clone(),
                },
                CurveLine { label: "B2".into(), seeds: 1, mean: mean.iter().map(|v| v * 1.3).collect(), band: None },
            ],
        }
    }

    #[test]
    fn curves_have_axes_units_legend_and_a_band() {
        let svg = curves(&curve_plot());
        for text in [
            "training epoch",
            "consecutive successes (moving average of 50 epochs)",
            "B1 (mean of 3 seeds with band)",
            "B2 (1 seed, no band)",
            ">100<",
            ">12<",
            "95 % t-interval",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        assert_eq!(svg.matches("<polygon").count(), 1, "one band (B1 only)");
        assert_eq!(svg.matches("<polyline").count(), 2);
    }

    #[test]
    fn the_png_is_the_svg_with_its_text() {
        if !fonts_or_skip() {
            return;
        }
        let svg = curves(&curve_plot());
        let with_text = pixels(&png(&svg).unwrap());
        assert_eq!(
            (with_text.width(), with_text.height()),
            (1520, ((52.0 + 300.0 + 58.0 + 36.0 + 8.0 + 14.0) * 2.0) as u32)
        );
        // The x-axis label's area holds dark text pixels; without the text it is white.
        let (x0, y0) = (600, (52 + 300 + 24) * 2);
        assert!(dark_pixels(&with_text, x0, y0, x0 + 300, y0 + 36) > 200);
        let no_text = pixels(&png(&svg.replace(">training epoch<", "><")).unwrap());
        assert_eq!(dark_pixels(&no_text, x0, y0, x0 + 300, y0 + 36), 0);
    }

    fn regions() -> Vec<HeatRegion> {
        tactile_core::regions::regions()
            .iter()
            .enumerate()
            .map(|(i, r)| HeatRegion {
                name: r.name.clone(),
                draw: r.draw,
                value: (i != 3).then_some(i as f64 / 18.0),
                ci: (i != 3).then_some(((i as f64 / 18.0 - 0.1).max(0.0), (i as f64 / 18.0 + 0.1).min(1.0))),
                finger: r.finger.as_str().to_string(),
            })
            .collect()
    }

    #[test]
    fn heat_map_names_every_region_with_its_value_and_interval() {
        let m = HeatMap {
            title: "synth: additive model".into(),
            scale: "0 = least important, 1 = most".into(),
            interval: "bars: 95 % intervals".into(),
            regions: regions(),
        };
        let svg = heat_map(&m);
        for r in tactile_core::regions::regions() {
            assert!(svg.contains(&format!(">{}<", r.name)), "{}", r.name);
        }
        assert!(svg.contains(">1.00<") && svg.contains(">n/a<") && svg.contains("[0.90, 1.00]"));
        assert!(
            svg.contains("0 = least important, 1 = most")
                && svg.contains("url(#viridis)")
                && svg.contains("url(#nodata)")
        );
        if png_available().is_ok() {
            let p = pixels(&png(&svg).unwrap());
            assert_eq!((p.width(), p.height()), (1280, 1520));
            // THpalm (value 1) is painted yellow at its centre.
            let (x, y) = hand_point([72.0, 25.0]);
            let c = p.pixel((x * 2.0) as u32 + 30, (y * 2.0) as u32 - 20).unwrap();
            assert!(c.red() > 200 && c.green() > 200 && c.blue() < 100, "{c:?}");
        }
    }

    #[test]
    fn ranking_sorts_best_first_with_intervals_and_rank_sets() {
        let row = |n: &str, e: Option<f64>, rs: Option<(usize, usize)>| RankRow {
            name: n.into(),
            effect: e,
            ci: e.map(|e| (e - 0.5, e + 0.5)),
            rank_set: rs,
            p_top_k: e.map(|_| 0.5),
            note: None,
        };
        let p = RankPlot {
            title: "ranking".into(),
            x_label: "centred effect on the score (consecutive successes)".into(),
            footnote: "intervals: bootstrap-t 95 %".into(),
            top_k: 5,
            rows: vec![
                row("FFmid", Some(-2.0), Some((2, 3))),
                row("THpalm", Some(3.0), Some((1, 1))),
                row("MFdis", None, None),
                row("RFdis", Some(0.1), Some((2, 3))),
            ],
        };
        let svg = ranking(&p);
        let pos = |s: &str| svg.find(&format!(">{s}<")).unwrap();
        assert!(pos("THpalm") < pos("RFdis") && pos("RFdis") < pos("FFmid"));
        assert!(
            svg.contains(">2 to 3<")
                && svg.contains(">1<")
                && svg.contains("not estimable: MFdis")
                && svg.contains("top-5")
        );
        assert_eq!(svg.matches("<circle").count(), 3);
        if png_available().is_ok() {
            assert!(png(&svg).unwrap().len() > 1000);
        }
    }

    #[test]
    fn hand_image_puts_labels_over_the_rendered_picture() {
        if !fonts_or_skip() {
            return;
        }
        let mut img = tiny_skia::Pixmap::new(200, 100).unwrap();
        img.fill(tiny_skia::Color::from_rgba8(200, 40, 40, 255));
        let m = HandImage {
            title: "hand".into(),
            scale: "importance".into(),
            with_bar: true,
            range: (0.0, 2.5),
            png: img.encode_png().unwrap(),
            size: (200, 100),
            labels: vec![
                HandLabel { name: "THdis".into(), at: (100.0, 50.0), value: Some(0.5), ci: Some((0.25, 0.75)) },
                HandLabel { name: "out".into(), at: (-5.0, 10.0), value: None, ci: None },
            ],
        };
        let (svg, png) = hand_image(&m).unwrap();
        assert!(
            svg.contains("data:image/png;base64,")
                && svg.contains(">THdis<")
                && svg.contains(">0.50<")
                && svg.contains(">[0.25, 0.75]<")
                && !svg.contains(">out<")
        );
        assert!(svg.contains(">2.5<") && svg.contains(">0.0<"), "the bar's ticks span the range");
        // The render is shown at its pixels over PNG_SCALE (100 x 50 units), centred in the
        // figure, so the PNG holds it pixel for pixel.
        assert!(svg.contains("width=\"100\" height=\"50\""), "{svg}");
        let (x0, y0) = ((HAND_FIGURE_WIDTH - 100.0) / 2.0, 42.0);
        let p = pixels(&png);
        assert_eq!(f64::from(p.width()), HAND_FIGURE_WIDTH * 2.0);
        let at = |u: f64, v: f64| p.pixel(((x0 + u) * 2.0) as u32, ((y0 + v) * 2.0) as u32).unwrap();
        // The picture is there (red away from the label), nothing of it outside its place.
        let c = at(5.0, 5.0);
        assert!(c.red() > 180 && c.green() < 80, "{c:?}");
        let outside = at(-5.0, 5.0);
        assert!(outside.red() > 240 && outside.green() > 240, "{outside:?}");
        // The label's three lines are dark text over it around (50, 25).
        assert!(
            dark_pixels(
                &p,
                ((x0 + 30.0) * 2.0) as u32,
                ((y0 + 10.0) * 2.0) as u32,
                ((x0 + 70.0) * 2.0) as u32,
                ((y0 + 42.0) * 2.0) as u32
            ) > 40
        );
    }

    #[test]
    fn the_hand_is_rendered_at_the_size_it_is_shown() {
        let (w, h) = hand_render_size();
        assert_eq!((f64::from(w) / f64::from(PNG_SCALE), f64::from(h) / f64::from(PNG_SCALE)), HAND_VIEW);
        assert!(HAND_VIEW.0 + 40.0 <= HAND_FIGURE_WIDTH, "the render and its margins fit the figure");
        assert!(
            crate::report::page::CSS.contains(&format!("minmax(0,{HAND_FIGURE_WIDTH:.0}px)")),
            "the answer card's picture column is as wide as the figure"
        );
    }
}
