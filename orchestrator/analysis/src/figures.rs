//! Figures drawn as a list of shapes, written as SVG (with text) and rasterised to PNG (the
//! shapes only, anti-aliased by 3x3 supersampling) by our own small renderer, so the report
//! needs no plotting or imaging crate: the heat map of region importance on a 2-D drawing of
//! the hand, and learning curves with their interval bands.

use std::fmt::Write as _;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// One element of a figure (coordinates in pixels, y down; field names are the SVG attributes).
#[allow(missing_docs)]
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Filled axis-aligned rectangle.
    Rect { x: f64, y: f64, w: f64, h: f64, fill: Rgb },
    /// Filled circle with an optional outline.
    Circle { cx: f64, cy: f64, r: f64, fill: Rgb, stroke: Option<(Rgb, f64)> },
    /// A thick segment with round ends (fingers, curve lines).
    Capsule { a: (f64, f64), b: (f64, f64), r: f64, fill: Rgb },
    /// Filled polygon.
    Polygon { points: Vec<(f64, f64)>, fill: Rgb, opacity: f64 },
    /// Polyline of round-capped segments.
    Polyline { points: Vec<(f64, f64)>, width: f64, stroke: Rgb },
    /// Text (SVG only).
    Text { x: f64, y: f64, size: f64, anchor: &'static str, text: String, fill: Rgb },
}

/// A figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Shapes, painted in order.
    pub shapes: Vec<Shape>,
}

fn hex(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

impl Figure {
    /// The figure as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n",
            w = self.width,
            h = self.height
        );
        for sh in &self.shapes {
            let _ = match sh {
                Shape::Rect { x, y, w, h, fill } => writeln!(s, "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"{}\"/>", hex(*fill)),
                Shape::Circle { cx, cy, r, fill, stroke } => {
                    let st = stroke.map_or(String::new(), |(c, w)| format!(" stroke=\"{}\" stroke-width=\"{w:.1}\"", hex(c)));
                    writeln!(s, "<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{r:.1}\" fill=\"{}\"{st}/>", hex(*fill))
                }
                Shape::Capsule { a, b, r, fill } => writeln!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" stroke-width=\"{:.1}\" stroke-linecap=\"round\"/>",
                    a.0,
                    a.1,
                    b.0,
                    b.1,
                    hex(*fill),
                    2.0 * r
                ),
                Shape::Polygon { points, fill, opacity } => {
                    let p: Vec<String> = points.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                    writeln!(s, "<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"{opacity:.2}\"/>", p.join(" "), hex(*fill))
                }
                Shape::Polyline { points, width, stroke } => {
                    let p: Vec<String> = points.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                    writeln!(s, "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width:.1}\" stroke-linejoin=\"round\" stroke-linecap=\"round\"/>", p.join(" "), hex(*stroke))
                }
                Shape::Text { x, y, size, anchor, text, fill } => {
                    writeln!(s, "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{size:.1}\" text-anchor=\"{anchor}\" fill=\"{}\">{}</text>", hex(*fill), esc(text))
                }
            };
        }
        s.push_str("</svg>\n");
        s
    }

    /// The figure rasterised (text left out) as PNG bytes.
    pub fn to_png(&self) -> Vec<u8> {
        const SS: usize = 3;
        let (w, h) = (self.width as usize, self.height as usize);
        let (sw, sh) = (w * SS, h * SS);
        let mut px = vec![[255u8; 3]; sw * sh];
        let k = SS as f64;
        for shape in &self.shapes {
            match shape {
                Shape::Rect { x, y, w, h, fill } => {
                    fill_where(&mut px, sw, sh, (x * k, y * k, (x + w) * k, (y + h) * k), *fill, 1.0, |_, _| true);
                }
                Shape::Circle { cx, cy, r, fill, stroke } => {
                    let (cx, cy, r) = (cx * k, cy * k, r * k);
                    let sw_ = stroke.map_or(0.0, |(_, w)| w * k / 2.0);
                    let bb = (cx - r - sw_, cy - r - sw_, cx + r + sw_, cy + r + sw_);
                    if let Some((c, _)) = stroke {
                        fill_where(&mut px, sw, sh, bb, *c, 1.0, |x, y| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() <= r + sw_);
                    }
                    fill_where(&mut px, sw, sh, bb, *fill, 1.0, |x, y| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() <= r - sw_);
                }
                Shape::Capsule { a, b, r, fill } => capsule(&mut px, sw, sh, (a.0 * k, a.1 * k), (b.0 * k, b.1 * k), r * k, *fill),
                Shape::Polyline { points, width, stroke } => {
                    for seg in points.windows(2) {
                        capsule(&mut px, sw, sh, (seg[0].0 * k, seg[0].1 * k), (seg[1].0 * k, seg[1].1 * k), width * k / 2.0, *stroke);
                    }
                }
                Shape::Polygon { points, fill, opacity } => {
                    let pts: Vec<(f64, f64)> = points.iter().map(|(x, y)| (x * k, y * k)).collect();
                    fill_polygon(&mut px, sw, sh, &pts, *fill, *opacity);
                }
                Shape::Text { .. } => {}
            }
        }
        // Downsample.
        let mut out = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0u32; 3];
                for dy in 0..SS {
                    for dx in 0..SS {
                        let p = px[(y * SS + dy) * sw + x * SS + dx];
                        for c in 0..3 {
                            acc[c] += p[c] as u32;
                        }
                    }
                }
                for c in 0..3 {
                    out[(y * w + x) * 3 + c] = (acc[c] / (SS * SS) as u32) as u8;
                }
            }
        }
        encode_png(w as u32, h as u32, &out)
    }
}

fn fill_where(px: &mut [Rgb], w: usize, h: usize, bb: (f64, f64, f64, f64), c: Rgb, opacity: f64, test: impl Fn(f64, f64) -> bool) {
    let x0 = bb.0.floor().max(0.0) as usize;
    let y0 = bb.1.floor().max(0.0) as usize;
    let x1 = (bb.2.ceil().max(0.0) as usize).min(w);
    let y1 = (bb.3.ceil().max(0.0) as usize).min(h);
    for y in y0..y1 {
        for x in x0..x1 {
            if test(x as f64 + 0.5, y as f64 + 0.5) {
                let p = &mut px[y * w + x];
                for i in 0..3 {
                    p[i] = (p[i] as f64 * (1.0 - opacity) + c[i] as f64 * opacity).round() as u8;
                }
            }
        }
    }
}

fn capsule(px: &mut [Rgb], w: usize, h: usize, a: (f64, f64), b: (f64, f64), r: f64, c: Rgb) {
    let bb = (a.0.min(b.0) - r, a.1.min(b.1) - r, a.0.max(b.0) + r, a.1.max(b.1) + r);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    fill_where(px, w, h, bb, c, 1.0, |x, y| {
        let t = if len2 > 0.0 { (((x - a.0) * dx + (y - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let (qx, qy) = (a.0 + t * dx, a.1 + t * dy);
        (x - qx).powi(2) + (y - qy).powi(2) <= r * r
    });
}

/// Even-odd scanline fill: per pixel row, the crossings of the polygon's edges, filled in pairs.
fn fill_polygon(px: &mut [Rgb], w: usize, h: usize, pts: &[(f64, f64)], c: Rgb, opacity: f64) {
    let n = pts.len();
    if n < 3 {
        return;
    }
    let y0 = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min).floor().max(0.0) as usize;
    let y1 = (pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max).ceil().max(0.0) as usize).min(h);
    let mut xs: Vec<f64> = Vec::new();
    for y in y0..y1 {
        let yc = y as f64 + 0.5;
        xs.clear();
        for i in 0..n {
            let (a, b) = (pts[i], pts[(i + n - 1) % n]);
            if (a.1 > yc) != (b.1 > yc) {
                xs.push(a.0 + (b.0 - a.0) * (yc - a.1) / (b.1 - a.1));
            }
        }
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks(2) {
            if let [xa, xb] = pair {
                let from = (xa - 0.5).ceil().max(0.0) as usize;
                let to = ((xb - 0.5).floor() + 1.0).max(0.0) as usize;
                for x in from..to.min(w) {
                    let p = &mut px[y * w + x];
                    for k in 0..3 {
                        p[k] = (p[k] as f64 * (1.0 - opacity) + c[k] as f64 * opacity).round() as u8;
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// PNG: filter "Up" per row, then zlib with fixed-Huffman deflate and run-length matches.

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

struct Bits {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl Bits {
    fn put(&mut self, value: u32, bits: u32) {
        self.acc |= (value as u64) << self.n;
        self.n += bits;
        while self.n >= 8 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n -= 8;
        }
    }
    /// Huffman codes are written most significant bit first.
    fn code(&mut self, code: u32, len: u32) {
        let mut rev = 0;
        for i in 0..len {
            rev |= ((code >> i) & 1) << (len - 1 - i);
        }
        self.put(rev, len);
    }
    fn literal(&mut self, v: u32) {
        match v {
            0..=143 => self.code(0x30 + v, 8),
            144..=255 => self.code(0x190 + v - 144, 9),
            256..=279 => self.code(v - 256, 7),
            _ => self.code(0xc0 + v - 280, 8),
        }
    }
}

const LEN_BASE: [u32; 29] = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
const LEN_EXTRA: [u32; 29] = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];

fn deflate(data: &[u8]) -> Vec<u8> {
    let mut b = Bits { out: Vec::new(), acc: 0, n: 0 };
    b.put(1, 1); // final block
    b.put(1, 2); // fixed Huffman
    let mut i = 0;
    while i < data.len() {
        // A run of the previous byte (distance 1).
        let mut run = 0;
        if i > 0 {
            while i + run < data.len() && run < 258 && data[i + run] == data[i - 1] {
                run += 1;
            }
        }
        if run >= 3 {
            let li = LEN_BASE.iter().rposition(|l| *l as usize <= run).unwrap_or(0);
            let len = if li == 28 { 258 } else { run.min(LEN_BASE[li] as usize + (1 << LEN_EXTRA[li]) - 1) };
            b.literal(257 + li as u32);
            if LEN_EXTRA[li] > 0 {
                b.put(len as u32 - LEN_BASE[li], LEN_EXTRA[li]);
            }
            b.code(0, 5); // distance code 0 = distance 1
            i += len;
        } else {
            b.literal(data[i] as u32);
            i += 1;
        }
    }
    b.literal(256);
    if b.n > 0 {
        b.out.push(b.acc as u8);
    }
    b.out
}

fn adler32(data: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in data {
        a = (a + x as u32) % 65521;
        b = (b + a) % 65521;
    }
    (b << 16) | a
}

/// Encode 8-bit RGB pixels (`w * h * 3` bytes) as PNG.
pub fn encode_png(w: u32, h: u32, rgb: &[u8]) -> Vec<u8> {
    let stride = w as usize * 3;
    let mut raw = Vec::with_capacity((stride + 1) * h as usize);
    for y in 0..h as usize {
        raw.push(2); // Up
        for x in 0..stride {
            let up = if y == 0 { 0 } else { rgb[(y - 1) * stride + x] };
            raw.push(rgb[y * stride + x].wrapping_sub(up));
        }
    }
    let mut z = vec![0x78, 0x01];
    z.extend(deflate(&raw));
    z.extend(adler32(&raw).to_be_bytes());
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |tag: &[u8], data: &[u8]| {
        png.extend((data.len() as u32).to_be_bytes());
        let mut body = tag.to_vec();
        body.extend(data);
        png.extend(&body);
        png.extend(crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &z);
    chunk(b"IEND", &[]);
    png
}

/// Standard base64 (for inlining PNGs in HTML).
pub fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for ch in data.chunks(3) {
        let v = (ch[0] as u32) << 16 | (*ch.get(1).unwrap_or(&0) as u32) << 8 | *ch.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= ch.len() {
                s.push(A[(v >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Colours and the two figures.

/// A viridis-like colour for `t` in 0..1.
pub fn colour(t: f64) -> Rgb {
    const STOPS: [Rgb; 5] = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    std::array::from_fn(|c| (STOPS[i][c] as f64 * (1.0 - f) + STOPS[i + 1][c] as f64 * f).round() as u8)
}

const INK: Rgb = [40, 40, 40];
const SKIN: Rgb = [236, 226, 214];
const GREY: Rgb = [190, 190, 190];

/// One region on the heat map.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatRegion {
    /// Name.
    pub name: String,
    /// Centre on the 0-100 hand drawing (`draw` in mjcf/regions.toml), y up.
    pub draw: [f64; 2],
    /// Value 0..1, `None` if not estimable (drawn grey).
    pub value: Option<f64>,
    /// Interval 0..1.
    pub ci: Option<(f64, f64)>,
    /// Finger (`TH`, ...), for the silhouette.
    pub finger: String,
}

/// The hand drawing with each region's value as colour and its interval as a bar beneath.
pub fn heat_map(title: &str, regions: &[HeatRegion]) -> Figure {
    let (w, h) = (640u32, 630u32);
    let map = |p: [f64; 2]| (40.0 + p[0] * 5.6, 612.0 - p[1] * 5.6);
    let mut s = Vec::new();
    // Silhouette: palm polygon, a capsule per finger from the palm row to the tip, the thumb chain.
    let palm = [[12.0, 8.0], [70.0, 8.0], [80.0, 30.0], [70.0, 52.0], [12.0, 52.0], [10.0, 30.0]];
    s.push(Shape::Polygon { points: palm.iter().map(|p| map(*p)).collect(), fill: SKIN, opacity: 1.0 });
    for f in ["FF", "MF", "RF", "LF", "TH"] {
        let mut pts: Vec<(f64, f64)> = regions.iter().filter(|r| r.finger == f).map(|r| map(r.draw)).collect();
        pts.sort_by(|a, b| b.1.total_cmp(&a.1));
        for seg in pts.windows(2) {
            s.push(Shape::Capsule { a: seg[0], b: seg[1], r: 30.0, fill: SKIN });
        }
    }
    for r in regions {
        let (x, y) = map(r.draw);
        let fill = r.value.map_or(GREY, colour);
        s.push(Shape::Circle { cx: x, cy: y, r: 14.0, fill, stroke: Some((INK, 1.5)) });
        // Interval bar: a 0..1 track, the interval darker, the estimate as a tick.
        let (bx, by, bw) = (x - 22.0, y + 18.0, 44.0);
        s.push(Shape::Rect { x: bx, y: by, w: bw, h: 5.0, fill: [200, 200, 200] });
        if let Some((lo, hi)) = r.ci {
            s.push(Shape::Rect { x: bx + bw * lo.clamp(0.0, 1.0), y: by, w: (bw * (hi - lo)).max(1.0), h: 5.0, fill: [120, 120, 120] });
        }
        if let Some(v) = r.value {
            s.push(Shape::Rect { x: bx + bw * v - 1.0, y: by - 2.0, w: 2.0, h: 9.0, fill: INK });
        }
        s.push(Shape::Text { x, y: y - 18.0, size: 10.0, anchor: "middle", text: r.name.clone(), fill: INK });
        let label = match (r.value, r.ci) {
            (Some(v), Some((lo, hi))) => format!("{v:.2} [{lo:.2}, {hi:.2}]"),
            (Some(v), None) => format!("{v:.2}"),
            (None, _) => "n/a".to_string(),
        };
        s.push(Shape::Text { x, y: y + 33.0, size: 8.0, anchor: "middle", text: label, fill: INK });
    }
    // Colour bar.
    for i in 0..100 {
        s.push(Shape::Rect { x: 120.0 + i as f64 * 4.0, y: 598.0, w: 4.2, h: 10.0, fill: colour(i as f64 / 99.0) });
    }
    s.push(Shape::Text { x: 114.0, y: 607.0, size: 10.0, anchor: "end", text: "0 (least)".into(), fill: INK });
    s.push(Shape::Text { x: 526.0, y: 607.0, size: 10.0, anchor: "start", text: "1 (most)".into(), fill: INK });
    s.push(Shape::Text { x: 320.0, y: 20.0, size: 15.0, anchor: "middle", text: title.to_string(), fill: INK });
    s.push(Shape::Text { x: 320.0, y: 36.0, size: 10.0, anchor: "middle", text: "palm side, right hand; bars: 95 % interval".into(), fill: INK });
    Figure { width: w, height: h, shapes: s }
}

/// One line of a learning-curve figure.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveLine {
    /// Legend.
    pub label: String,
    /// Mean per epoch.
    pub mean: Vec<f64>,
    /// Lower and upper band per epoch (same length as `mean`), if there are several seeds.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

const PALETTE: [Rgb; 6] = [[31, 119, 180], [214, 39, 40], [44, 160, 44], [148, 103, 189], [255, 127, 14], [23, 190, 207]];

/// Learning curves (x: epoch, y: smoothed consecutive successes) with interval bands.
pub fn curves(title: &str, lines: &[CurveLine]) -> Figure {
    let (w, h) = (640u32, 400u32);
    let (x0, x1, y0, y1) = (60.0, 620.0, 350.0, 40.0);
    let n = lines.iter().map(|l| l.mean.len()).max().unwrap_or(1).max(2);
    let ymax = lines
        .iter()
        .flat_map(|l| l.band.as_ref().map_or(l.mean.clone(), |b| b.1.clone()))
        .fold(0.0f64, f64::max)
        .max(1e-9)
        * 1.05;
    let px = |i: usize, v: f64| (x0 + (x1 - x0) * i as f64 / (n - 1) as f64, y0 - (y0 - y1) * (v / ymax).clamp(0.0, 1.0));
    let mut s = vec![
        Shape::Rect { x: x0, y: y0, w: x1 - x0, h: 1.5, fill: INK },
        Shape::Rect { x: x0 - 1.5, y: y1, w: 1.5, h: y0 - y1, fill: INK },
        Shape::Text { x: (x0 + x1) / 2.0, y: 24.0, size: 14.0, anchor: "middle", text: title.to_string(), fill: INK },
        Shape::Text { x: (x0 + x1) / 2.0, y: 385.0, size: 11.0, anchor: "middle", text: format!("epoch (1 to {n})"), fill: INK },
        Shape::Text { x: x0 - 6.0, y: y1 + 4.0, size: 10.0, anchor: "end", text: format!("{ymax:.1}"), fill: INK },
        Shape::Text { x: x0 - 6.0, y: y0 + 4.0, size: 10.0, anchor: "end", text: "0".into(), fill: INK },
        Shape::Text { x: 14.0, y: y1 - 8.0, size: 10.0, anchor: "start", text: "consecutive successes (smoothed)".into(), fill: INK },
    ];
    let step = (n / 300).max(1);
    for (k, l) in lines.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        if let Some((lo, hi)) = &l.band {
            let mut pts: Vec<(f64, f64)> = (0..lo.len()).step_by(step).map(|i| px(i, hi[i])).collect();
            pts.extend((0..lo.len()).step_by(step).rev().map(|i| px(i, lo[i])));
            s.push(Shape::Polygon { points: pts, fill: c, opacity: 0.2 });
        }
        let pts: Vec<(f64, f64)> = (0..l.mean.len()).step_by(step).map(|i| px(i, l.mean[i])).collect();
        s.push(Shape::Polyline { points: pts, width: 2.0, stroke: c });
        s.push(Shape::Rect { x: x0 + 20.0, y: y1 + 10.0 + 18.0 * k as f64, w: 18.0, h: 4.0, fill: c });
        s.push(Shape::Text { x: x0 + 44.0, y: y1 + 16.0 + 18.0 * k as f64, size: 11.0, anchor: "start", text: l.label.clone(), fill: INK });
    }
    Figure { width: w, height: h, shapes: s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_base64_are_well_formed() {
        let png = encode_png(2, 1, &[255, 0, 0, 255, 0, 0]);
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(crc32(b"IEND"), 0xae42_6082);
        assert_eq!(base64(b"Ma"), "TWE=");
        assert_eq!(base64(b"Man"), "TWFu");
        let f = curves("t", &[CurveLine { label: "a".into(), mean: vec![0.0, 1.0, 2.0], band: None }]);
        assert!(f.to_svg().contains("<polyline"));
        assert!(f.to_png().len() > 100);
    }
}
