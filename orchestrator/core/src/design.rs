//! Experimental designs: generators of tactile configurations, used in plans as
//! `[[design]] kind = "..."` with parameters, and a coverage summary of any list of configurations.
//!
//! This is the extension point for new designs: add a variant to [`DesignConfig`], parse its
//! parameters in [`DesignConfig::from_table`] and generate its configurations in [`generate`].
//! Every design is deterministic: the same parameters (and `seed`) give the same configurations
//! in the same order.

use crate::config::{PlannedConfig, TactileConfig};
use crate::regions::resolve_name;
use crate::regions::{self, Finger, Group, Latitude, REGION_COUNT};
use crate::rng::SplitMix64;
use crate::suggest;

/// Designs this build knows.
pub const DESIGNS: [&str; 6] = ["baselines", "latitude", "subsets", "fixed-plus", "explicit", "adaptive"];

/// The parameters a design of `kind` takes (besides `kind`).
pub fn parameters(kind: &str) -> &'static [&'static str] {
    match kind {
        "latitude" => &["thumb_middle", "move_positions"],
        "subsets" => &["k", "count", "seed", "families", "pool", "balance"],
        "fixed-plus" => &["fixed", "k", "count", "seed", "families", "pool", "balance"],
        "explicit" => &["configs"],
        "adaptive" => &["k", "top", "initial", "batch", "budget", "confidence", "tolerance", "seed", "pool", "fixed"],
        _ => &[],
    }
}

/// What is wrong with a `[[design]]` table, and the key it is about (`None`: the table as a
/// whole, e.g. a missing key), so that a plan error can point at the key's value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DesignError {
    /// The key the error is about.
    pub key: Option<String>,
    /// The key is not a parameter of the design (the error is about the key, not its value).
    pub unknown_key: bool,
    /// What is wrong and what was expected.
    pub message: String,
}

impl std::fmt::Display for DesignError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for DesignError {}

impl From<String> for DesignError {
    fn from(message: String) -> DesignError {
        DesignError { key: None, unknown_key: false, message }
    }
}

impl From<&str> for DesignError {
    fn from(message: &str) -> DesignError {
        DesignError { key: None, unknown_key: false, message: message.into() }
    }
}

/// An error about `key`'s value.
fn at(key: &str, message: String) -> DesignError {
    DesignError { key: Some(key.into()), unknown_key: false, message }
}

/// A design with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignConfig {
    /// B1 (no touch) and B2 (the five fingertips).
    Baselines,
    /// The study's first experiment: four groups of five regions, one per latitude.
    Latitude {
        /// The thumb region that stands in the middle row (the thumb has no middle phalanx).
        thumb_middle: Option<usize>,
        /// Move the observed positions with the touch sensors (`task.position_points` set to the
        /// row), as the study did ("we moved the (position and touch) sensors").
        move_positions: bool,
    },
    /// `count` configurations of `k` regions from `pool`, balanced, optionally seeded by the
    /// study's families.
    Subsets(SubsetsParams),
    /// `fixed` regions plus `k` of the others, `count` configurations.
    FixedPlus {
        /// Regions present in every configuration.
        fixed: TactileConfig,
        /// How the added regions are drawn.
        params: SubsetsParams,
    },
    /// The configurations listed in `configs = [["FFdis", "THdis"], ...]`.
    Explicit(Vec<Vec<String>>),
    /// Rounds: a pair-balanced first round, then batches chosen from the results so far to
    /// separate the best `top` regions (`tactile run` carries it round after round).
    Adaptive(AdaptiveParams),
}

/// How a k-subset design balances its configurations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Balance {
    /// Every region and every pair of regions about equally often, one configuration at a time,
    /// so a larger `count` keeps every earlier configuration.
    Pairs,
    /// Every region about equally often (the earlier generator, kept so plans made with it
    /// keep their configurations); a larger `count` can change earlier configurations.
    Regions,
}

impl Balance {
    /// Its name in a plan (`balance = "pairs"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Balance::Pairs => "pairs",
            Balance::Regions => "regions",
        }
    }
}

/// Parameters of a balanced k-subset design.
#[derive(Debug, Clone, PartialEq)]
pub struct SubsetsParams {
    /// Regions per configuration (drawn from the pool).
    pub k: usize,
    /// Configurations to generate.
    pub count: usize,
    /// Seed of the random tie-breaking.
    pub seed: u64,
    /// Start from the study's families (same phalanx, same finger, same quadrant, diagonal).
    pub families: bool,
    /// Regions to draw from, catalog order.
    pub pool: Vec<usize>,
    /// What is balanced.
    pub balance: Balance,
}

/// Parameters of the adaptive design.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveParams {
    /// Regions per configuration (drawn from the pool; the fixed ones come on top).
    pub k: usize,
    /// The size of the best set to find.
    pub top: usize,
    /// Configurations of the first round (a pair-balanced `subsets` design).
    pub initial: usize,
    /// Configurations per later round.
    pub batch: usize,
    /// Most configurations in all, the first round included.
    pub budget: usize,
    /// Confidence at which the best set counts as separated.
    pub confidence: f64,
    /// Successes by which the found set's summed effect may fall short of the best set's (0:
    /// the exact set).
    pub tolerance: f64,
    /// Seed of the first round and of the choices.
    pub seed: u64,
    /// Regions to draw from, catalog order (the fixed ones left out).
    pub pool: Vec<usize>,
    /// Regions in every configuration.
    pub fixed: TactileConfig,
}

impl AdaptiveParams {
    /// The first round as a `subsets` design.
    pub fn first_round(&self) -> SubsetsParams {
        SubsetsParams {
            k: self.k,
            count: self.initial,
            seed: self.seed,
            families: false,
            pool: self.pool.clone(),
            balance: Balance::Pairs,
        }
    }
}

/// Default thumb region of the middle row in the `latitude` design: THprox, the thumb's second
/// bone from the tip, as the middle phalanx is for the fingers.
pub const LATITUDE_THUMB_MIDDLE: &str = "THprox";

fn take_int(t: &mut toml::Table, key: &str, kind: &str, min: i64) -> Result<Option<usize>, DesignError> {
    match t.remove(key) {
        None => Ok(None),
        Some(toml::Value::Integer(v)) if v >= min => Ok(Some(v as usize)),
        Some(v) => Err(at(key, format!("design `{kind}`: `{key}` must be an integer of at least {min}, found {v}"))),
    }
}

fn take_float(
    t: &mut toml::Table,
    key: &str,
    kind: &str,
    range: std::ops::RangeInclusive<f64>,
) -> Result<Option<f64>, DesignError> {
    let v = match t.remove(key) {
        None => return Ok(None),
        Some(toml::Value::Float(f)) => f,
        Some(toml::Value::Integer(i)) => i as f64,
        Some(v) => return Err(at(key, format!("design `{kind}`: `{key}` must be a number, found {v}"))),
    };
    if !range.contains(&v) {
        return Err(at(
            key,
            format!("design `{kind}`: `{key}` must be between {} and {}, found {v}", range.start(), range.end()),
        ));
    }
    Ok(Some(v))
}

fn take_bool(t: &mut toml::Table, key: &str, kind: &str) -> Result<Option<bool>, DesignError> {
    match t.remove(key) {
        None => Ok(None),
        Some(toml::Value::Boolean(b)) => Ok(Some(b)),
        Some(v) => Err(at(key, format!("design `{kind}`: `{key}` must be true or false, found {v}"))),
    }
}

fn take_regions(t: &mut toml::Table, key: &str, kind: &str) -> Result<Option<TactileConfig>, DesignError> {
    match t.remove(key) {
        None => Ok(None),
        Some(toml::Value::Array(list)) => {
            let mut idx = Vec::new();
            for v in list {
                let Some(n) = v.as_str() else {
                    return Err(at(key, format!("design `{kind}`: `{key}` lists region or group names as strings")));
                };
                idx.extend(resolve_name(n).map_err(|e| at(key, format!("design `{kind}`: `{key}`: {e}")))?);
            }
            Ok(Some(TactileConfig::from_indices(idx)))
        }
        Some(v) => Err(at(key, format!("design `{kind}`: `{key}` must be a list of region names, found {v}"))),
    }
}

impl DesignConfig {
    /// Parse a `[[design]]` table.
    pub fn from_table(mut t: toml::Table) -> Result<DesignConfig, DesignError> {
        let kind = match t.remove("kind") {
            Some(toml::Value::String(k)) => k,
            Some(_) => return Err(at("kind", "design `kind` must be a string".into())),
            None => return Err(format!("a [[design]] needs `kind`, one of {}", DESIGNS.join(", ")).into()),
        };
        if !DESIGNS.contains(&kind.as_str()) {
            return Err(at(
                "kind",
                format!(
                    "unknown design `{kind}`{}; this build has {}",
                    suggest::hint(&kind, DESIGNS),
                    DESIGNS.join(", ")
                ),
            ));
        }
        // Unknown keys first: a misspelt parameter is named as such, not as the one it missed.
        if let Some(k) = t.keys().find(|k| !parameters(&kind).contains(&k.as_str())) {
            let known = parameters(&kind);
            let takes = if known.is_empty() {
                "it takes no parameters".to_string()
            } else {
                format!("its parameters: {}", known.join(", "))
            };
            return Err(DesignError {
                unknown_key: true,
                ..at(
                    k,
                    format!(
                        "design `{kind}` has no parameter `{k}`{}; {takes}",
                        suggest::hint(k, known.iter().copied())
                    ),
                )
            });
        }
        let design = match kind.as_str() {
            "baselines" => DesignConfig::Baselines,
            "latitude" => {
                let thumb_middle = match t.remove("thumb_middle") {
                    None => regions::index_of(LATITUDE_THUMB_MIDDLE),
                    Some(toml::Value::String(s)) if s == "none" => None,
                    Some(toml::Value::String(s)) if s.starts_with("TH") && regions::index_of(&s).is_some() => {
                        regions::index_of(&s)
                    }
                    Some(v) => {
                        return Err(at(
                            "thumb_middle",
                            format!(
                                "design `latitude`: `thumb_middle` must be \"THdis\", \"THprox\", \"THpalm\" or \"none\", found {v}"
                            ),
                        ));
                    }
                };
                let move_positions = take_bool(&mut t, "move_positions", &kind)?.unwrap_or(LATITUDE_MOVE_POSITIONS);
                DesignConfig::Latitude { thumb_middle, move_positions }
            }
            "subsets" | "fixed-plus" => {
                let fixed = if kind == "fixed-plus" {
                    let f = take_regions(&mut t, "fixed", &kind)?
                        .ok_or("design `fixed-plus` needs `fixed = [\"fingertips\"]` (regions or groups)")?;
                    if f.is_empty() {
                        return Err(at("fixed", "design `fixed-plus`: `fixed` is empty; use `subsets` instead".into()));
                    }
                    f
                } else {
                    TactileConfig::NONE
                };
                let pool_set =
                    take_regions(&mut t, "pool", &kind)?.unwrap_or(TactileConfig::from_indices(0..REGION_COUNT));
                let pool: Vec<usize> = pool_set.indices().into_iter().filter(|i| !fixed.contains(*i)).collect();
                let k = take_int(&mut t, "k", &kind, 1)?
                    .ok_or_else(|| format!("design `{kind}` needs `k`, the regions drawn per configuration"))?;
                let count = take_int(&mut t, "count", &kind, 1)?
                    .ok_or_else(|| format!("design `{kind}` needs `count`, the configurations to generate"))?;
                let seed = take_int(&mut t, "seed", &kind, 0)?.map_or(DESIGN_SEED, |s| s as u64);
                let families = take_bool(&mut t, "families", &kind)?.unwrap_or(SUBSETS_FAMILIES);
                let balance = match t.remove("balance") {
                    None => SUBSETS_BALANCE,
                    Some(toml::Value::String(b)) if b == "pairs" => Balance::Pairs,
                    Some(toml::Value::String(b)) if b == "regions" => Balance::Regions,
                    Some(v) => {
                        return Err(at(
                            "balance",
                            format!("design `{kind}`: `balance` must be \"pairs\" or \"regions\", found {v}"),
                        ));
                    }
                };
                let params = SubsetsParams { k, count, seed, families, pool, balance };
                if kind == "fixed-plus" {
                    DesignConfig::FixedPlus { fixed, params }
                } else {
                    DesignConfig::Subsets(params)
                }
            }
            "explicit" => {
                let list = match t.remove("configs") {
                    Some(toml::Value::Array(list)) => list,
                    None => return Err("design `explicit` needs `configs = [[\"FFdis\", ...], ...]`".into()),
                    Some(v) => {
                        return Err(at(
                            "configs",
                            format!("design `explicit`: `configs` must be a list of region lists, found {v}"),
                        ));
                    }
                };
                let mut out = Vec::new();
                for item in list {
                    let toml::Value::Array(names) = item else {
                        return Err(at(
                            "configs",
                            "design `explicit`: each entry of `configs` is a list of region names".into(),
                        ));
                    };
                    let names: Option<Vec<String>> =
                        names.into_iter().map(|n| n.as_str().map(str::to_string)).collect();
                    out.push(
                        names.ok_or_else(|| at("configs", "design `explicit`: region names must be strings".into()))?,
                    );
                }
                DesignConfig::Explicit(out)
            }
            "adaptive" => DesignConfig::Adaptive(parse_adaptive(&mut t)?),
            other => unreachable!("design kind `{other}` is checked above"),
        };
        Ok(design)
    }
}

/// The parameters of an `adaptive` design, checked.
fn parse_adaptive(t: &mut toml::Table) -> Result<AdaptiveParams, DesignError> {
    let kind = "adaptive";
    let fixed = take_regions(t, "fixed", kind)?.unwrap_or(TactileConfig::NONE);
    let pool_set = take_regions(t, "pool", kind)?.unwrap_or(TactileConfig::from_indices(0..REGION_COUNT));
    let pool: Vec<usize> = pool_set.indices().into_iter().filter(|i| !fixed.contains(*i)).collect();
    let n = pool.len();
    let k = take_int(t, "k", kind, 1)?.ok_or("design `adaptive` needs `k`, the regions drawn per configuration")?;
    if k >= n {
        return Err(at(
            "k",
            format!("design `adaptive`: k = {k} leaves nothing to choose among the {n} regions of the pool"),
        ));
    }
    let top = take_int(t, "top", kind, 1)?.unwrap_or(ADAPTIVE_TOP.min(n - 1));
    if top >= n {
        return Err(at(
            "top",
            format!("design `adaptive`: top = {top} must be smaller than the {n} regions of the pool"),
        ));
    }
    let initial = take_int(t, "initial", kind, 1)?.unwrap_or(n + ADAPTIVE_EXTRA_FIRST);
    let batch = take_int(t, "batch", kind, 1)?.unwrap_or(ADAPTIVE_BATCH);
    let budget = take_int(t, "budget", kind, 1)?.unwrap_or(initial + 10 * batch);
    if budget < initial {
        return Err(at(
            "budget",
            format!("design `adaptive`: budget = {budget} is smaller than the first round (initial = {initial})"),
        ));
    }
    let confidence = take_float(t, "confidence", kind, 0.5..=0.999)?.unwrap_or(ADAPTIVE_CONFIDENCE);
    let tolerance = take_float(t, "tolerance", kind, 0.0..=f64::MAX)?.unwrap_or(ADAPTIVE_TOLERANCE);
    let seed = take_int(t, "seed", kind, 0)?.map_or(DESIGN_SEED, |s| s as u64);
    let params = AdaptiveParams { k, top, initial, batch, budget, confidence, tolerance, seed, pool, fixed };
    check_subsets(&params.first_round(), kind)?;
    Ok(params)
}

/// The `top` of an adaptive design when the plan gives none: the study's best five.
pub const ADAPTIVE_TOP: usize = 5;
/// Configurations of an adaptive design's first round beyond the pool's size, when the plan
/// gives no `initial` (enough residual degrees of freedom for the first intervals).
pub const ADAPTIVE_EXTRA_FIRST: usize = 5;
/// Configurations per later round when the plan gives no `batch`.
pub const ADAPTIVE_BATCH: usize = 8;
/// The confidence an adaptive design needs that its best set is found, when the plan gives none.
pub const ADAPTIVE_CONFIDENCE: f64 = 0.9;
/// The score difference an adaptive design tolerates within its best set, when the plan gives none.
pub const ADAPTIVE_TOLERANCE: f64 = 0.0;
/// `seed` of a design that draws, when the plan gives none.
pub const DESIGN_SEED: u64 = 0;
/// `families` of a `subsets` or `fixed-plus` design, when the plan gives none.
pub const SUBSETS_FAMILIES: bool = false;
/// `balance` of a `subsets` or `fixed-plus` design, when the plan gives none.
pub const SUBSETS_BALANCE: Balance = Balance::Pairs;
/// `move_positions` of a `latitude` design, when the plan gives none.
pub const LATITUDE_MOVE_POSITIONS: bool = true;

/// The configurations of a design, in a deterministic order.
pub fn generate(design: &DesignConfig) -> Result<Vec<PlannedConfig>, String> {
    Ok(match design {
        DesignConfig::Baselines => vec![
            PlannedConfig::new(TactileConfig::NONE, Some("B1".into()), true),
            PlannedConfig::new(TactileConfig::from_indices(Group::Fingertips.members()), Some("B2".into()), true),
        ],
        DesignConfig::Latitude { thumb_middle, move_positions } => latitude_groups(*thumb_middle)
            .into_iter()
            .map(|(lat, config)| {
                let mut pc = PlannedConfig::new(config, Some(lat.as_str().to_string()), false);
                if *move_positions {
                    pc.task.insert("position_points".into(), lat.as_str().into());
                }
                pc
            })
            .collect(),
        DesignConfig::Subsets(p) => subsets(p, TactileConfig::NONE, "subsets")?
            .into_iter()
            .map(|config| PlannedConfig::new(config, None, false))
            .collect(),
        DesignConfig::FixedPlus { fixed, params } => subsets(params, *fixed, "fixed-plus")?
            .into_iter()
            .map(|config| PlannedConfig::new(config, None, false))
            .collect(),
        DesignConfig::Adaptive(p) => subsets(&p.first_round(), p.fixed, "adaptive")?
            .into_iter()
            .map(|config| PlannedConfig::new(config, None, false))
            .collect(),
        DesignConfig::Explicit(list) => {
            let mut out: Vec<PlannedConfig> = Vec::new();
            for names in list {
                let mut idx = Vec::new();
                for n in names {
                    idx.extend(resolve_name(n)?);
                }
                let config = TactileConfig::from_indices(idx);
                if out.iter().any(|c| c.config == config) {
                    return Err(format!("design `explicit` lists `{config}` twice"));
                }
                out.push(PlannedConfig::new(config, None, false));
            }
            out
        }
    })
}

/// The four latitude groups of the study's first experiment, fingertips first. Each row holds the
/// four fingers' regions of that latitude plus one thumb region: THdis (distal), `thumb_middle`
/// (middle; THprox by default, `None` leaves the row at four), THprox (proximal), THpalm (palm).
pub fn latitude_groups(thumb_middle: Option<usize>) -> Vec<(Latitude, TactileConfig)> {
    Latitude::ALL
        .iter()
        .map(|&lat| {
            let mut idx = Group::Latitude(lat).members();
            if lat == Latitude::Middle {
                idx.extend(thumb_middle);
            }
            (lat, TactileConfig::from_indices(idx))
        })
        .collect()
}

/// The five regions whose centres `task.position_points = "<row>"` observes: the latitude rows
/// with the default thumb regions (THdis, THprox, THprox, THpalm).
pub fn position_rows() -> Vec<(Latitude, TactileConfig)> {
    let thumb_prox = regions::index_of(LATITUDE_THUMB_MIDDLE);
    latitude_groups(thumb_prox)
}

// ---------------------------------------------------------------------------------------------
// Balanced subsets.

/// The study's families of regions: same phalanx (a latitude row), same finger, same "quadrant"
/// (index+middle or ring+little fingers, times the upper two or lower two rows), and the
/// diagonals of the 4 fingers x 4 rows grid (both directions). The thumb's regions join the
/// families of their row and their finger; configurations are completed by balanced draws.
pub fn families() -> Vec<(String, Vec<usize>)> {
    let regs = regions::regions();
    let find = |f: Finger, l: Latitude| regs.iter().position(|r| r.finger == f && r.latitude == l);
    let fingers = [Finger::FF, Finger::MF, Finger::RF, Finger::LF];
    let mut out = Vec::new();
    for lat in Latitude::ALL {
        out.push((format!("phalanx:{lat}"), Group::Latitude(lat).members()));
    }
    for f in Finger::ALL {
        out.push((format!("finger:{f}"), Group::Finger(f).members()));
    }
    for (side, fs) in [("radial", [Finger::FF, Finger::MF]), ("ulnar", [Finger::RF, Finger::LF])] {
        for (half, ls) in
            [("upper", [Latitude::Distal, Latitude::Middle]), ("lower", [Latitude::Proximal, Latitude::Palm])]
        {
            let idx = fs.iter().flat_map(|&f| ls.iter().filter_map(move |&l| find(f, l))).collect();
            out.push((format!("quadrant:{side}-{half}"), idx));
        }
    }
    for d in 0..4 {
        let down = (0..4).filter_map(|i| find(fingers[i], Latitude::ALL[(i + d) % 4])).collect();
        out.push((format!("diagonal:down{d}"), down));
        let up = (0..4).filter_map(|i| find(fingers[i], Latitude::ALL[(d + 4 - i) % 4])).collect();
        out.push((format!("diagonal:up{d}"), up));
    }
    out
}

/// The kinds of families, in the order they are taken.
const FAMILY_KINDS: [&str; 4] = ["phalanx", "finger", "quadrant", "diagonal"];

fn binomial(n: usize, k: usize) -> u128 {
    if k > n {
        return 0;
    }
    (0..k).fold(1u128, |acc, i| acc * (n - i) as u128 / (i + 1) as u128)
}

/// Greedy balanced completion: add regions of `pool` to `chosen` until it has `k`, each time the
/// region seen least often so far, ties broken by fewest pairings with the regions already
/// chosen, then at random.
fn complete(
    chosen: &mut Vec<usize>,
    k: usize,
    pool: &[usize],
    counts: &[usize],
    pairs: &[[usize; REGION_COUNT]],
    rng: &mut SplitMix64,
) {
    while chosen.len() < k {
        let mut best: Option<(usize, usize, u64, usize)> = None;
        for &r in pool {
            if chosen.contains(&r) {
                continue;
            }
            let pair: usize = chosen.iter().map(|&c| pairs[r][c]).sum();
            let key = (counts[r], pair, rng.next_u64(), r);
            if best.is_none_or(|b| (key.0, key.1, key.2) < (b.0, b.1, b.2)) {
                best = Some(key);
            }
        }
        match best {
            Some((_, _, _, r)) => chosen.push(r),
            None => break,
        }
    }
}

/// The configurations of a k-subset design, balanced as `p.balance` says.
pub fn subsets(p: &SubsetsParams, fixed: TactileConfig, kind: &str) -> Result<Vec<TactileConfig>, String> {
    check_subsets(p, kind)?;
    let out = match p.balance {
        Balance::Pairs => pair_balanced(p, fixed, kind)?,
        Balance::Regions => balanced_subsets(p, fixed, kind)?,
    };
    let counts = Coverage::of(&out).region;
    let (lo, hi) = p.pool.iter().fold((usize::MAX, 0), |(lo, hi), &r| (lo.min(counts[r]), hi.max(counts[r])));
    // Exact balance is possible when count * k is a multiple of n; allow one more step of slack
    // for the families, which do not always fit the pool evenly.
    let slack = if p.families { 2 } else { 1 };
    if hi - lo > slack {
        return Err(format!(
            "design `{kind}` cannot be balanced with count = {}, k = {}: region counts range from {lo} to {hi}; try another count or families = false",
            p.count, p.k
        ));
    }
    Ok(out)
}

/// The designs no balance can give: `k` above the pool, more configurations than exist, or too
/// few to cover every region.
fn check_subsets(p: &SubsetsParams, kind: &str) -> Result<(), String> {
    let n = p.pool.len();
    if p.k > n {
        return Err(format!(
            "design `{kind}` cannot be balanced: k = {} but only {n} regions are left to draw from",
            p.k
        ));
    }
    let possible = binomial(n, p.k);
    if (p.count as u128) > possible {
        return Err(format!(
            "design `{kind}` cannot be balanced: count = {} but only {possible} distinct configurations of {} from {n} regions exist",
            p.count, p.k
        ));
    }
    if p.count * p.k < n {
        return Err(format!(
            "design `{kind}` cannot be balanced: {} configurations of {} regions cover only {} of the {n} regions; use count >= {}",
            p.count,
            p.k,
            p.count * p.k,
            n.div_ceil(p.k)
        ));
    }
    Ok(())
}

/// `count` distinct configurations of `fixed` plus `k` regions of `p.pool`, each pool region
/// appearing about equally often (the earlier generator, `balance = "regions"`).
fn balanced_subsets(p: &SubsetsParams, fixed: TactileConfig, kind: &str) -> Result<Vec<TactileConfig>, String> {
    let mut rng = SplitMix64::new(p.seed);
    let mut counts = [0usize; REGION_COUNT];
    let mut pairs = [[0usize; REGION_COUNT]; REGION_COUNT];
    let mut out: Vec<TactileConfig> = Vec::new();
    let add = |c: &[usize],
               out: &mut Vec<TactileConfig>,
               counts: &mut [usize; REGION_COUNT],
               pairs: &mut [[usize; REGION_COUNT]; REGION_COUNT]| {
        for &a in c {
            counts[a] += 1;
            for &b in c {
                if a != b {
                    pairs[a][b] += 1;
                }
            }
        }
        out.push(TactileConfig::from_indices(c.iter().copied()).union(fixed));
    };

    // The study's families first (at most half the budget), restricted to the pool, each cut to
    // k at random or completed by balanced draws; in a seeded random order.
    if p.families {
        let fam = family_order(&p.pool, p.k, &mut rng);
        for mut idx in fam.into_iter().take(p.count / 2) {
            rng.shuffle(&mut idx);
            idx.truncate(p.k);
            complete(&mut idx, p.k, &p.pool, &counts, &pairs, &mut rng);
            let c = TactileConfig::from_indices(idx.iter().copied()).union(fixed);
            if !out.contains(&c) {
                add(&idx, &mut out, &mut counts, &mut pairs);
            }
        }
    }

    // Balanced random draws for the rest.
    let mut failures = 0;
    while out.len() < p.count {
        let mut idx = Vec::with_capacity(p.k);
        complete(&mut idx, p.k, &p.pool, &counts, &pairs, &mut rng);
        let c = TactileConfig::from_indices(idx.iter().copied()).union(fixed);
        if out.contains(&c) {
            failures += 1;
            if failures > 10_000 {
                // Close to exhausting every combination: fall back to any unused one.
                let unused = all_subsets(&p.pool, p.k)
                    .into_iter()
                    .map(|s| TactileConfig::from_indices(s).union(fixed))
                    .find(|c| !out.contains(c));
                match unused {
                    Some(c) => {
                        let idx: Vec<usize> = c.indices().into_iter().filter(|i| !fixed.contains(*i)).collect();
                        add(&idx, &mut out, &mut counts, &mut pairs);
                    }
                    None => return Err(format!("design `{kind}`: ran out of distinct configurations")),
                }
            }
            continue;
        }
        add(&idx, &mut out, &mut counts, &mut pairs);
    }
    Ok(out)
}

/// The study's families restricted to `pool` (those with at least two of its regions, or one
/// when `k = 1`), kinds in turn (phalanx, finger, quadrant, diagonal), shuffled within each kind.
fn family_order(pool: &[usize], k: usize, rng: &mut SplitMix64) -> Vec<Vec<usize>> {
    let mut by_kind: Vec<Vec<Vec<usize>>> = Vec::new();
    for (name, idx) in families() {
        let kind_name = name.split(':').next().unwrap_or("").to_string();
        let idx: Vec<usize> = idx.into_iter().filter(|i| pool.contains(i)).collect();
        if idx.len() < 2.min(k) {
            continue;
        }
        let pos = FAMILY_KINDS.iter().position(|k| *k == kind_name).unwrap_or(0);
        while by_kind.len() <= pos {
            by_kind.push(Vec::new());
        }
        by_kind[pos].push(idx);
    }
    for list in &mut by_kind {
        rng.shuffle(list);
    }
    let longest = by_kind.iter().map(Vec::len).max().unwrap_or(0);
    (0..longest).flat_map(|i| by_kind.iter().filter_map(move |l| l.get(i).cloned())).collect()
}

/// How often each pool region and pair has been used so far, and which configurations.
struct Tally {
    counts: [usize; REGION_COUNT],
    pairs: [[usize; REGION_COUNT]; REGION_COUNT],
    used: std::collections::HashSet<TactileConfig>,
    /// The fewest and most appearances of a pool region, and how many regions have the fewest.
    lo: usize,
    hi: usize,
    at_lo: usize,
}

impl Tally {
    fn new(pool: &[usize]) -> Tally {
        Tally {
            counts: [0; REGION_COUNT],
            pairs: [[0; REGION_COUNT]; REGION_COUNT],
            used: Default::default(),
            lo: 0,
            hi: 0,
            at_lo: pool.len(),
        }
    }

    /// The cost of adding the regions `s`: whether it would leave some pool region two or more
    /// appearances behind another, then how often its pairs were seen, then how often its
    /// regions were (sums), smaller first.
    fn cost(&self, s: &[usize]) -> (bool, usize, usize) {
        let (mut regions, mut at_lo, mut top) = (0, 0, self.hi);
        for r in s {
            let c = self.counts[*r];
            regions += c;
            at_lo += usize::from(c == self.lo);
            top = top.max(c + 1);
        }
        let lo = if at_lo == self.at_lo { self.lo + 1 } else { self.lo };
        let mut pairs = 0;
        for (i, a) in s.iter().enumerate() {
            for b in &s[i + 1..] {
                pairs += self.pairs[*a][*b];
            }
        }
        (top > lo + 1, pairs, regions)
    }

    fn add(&mut self, s: &[usize], config: TactileConfig, pool: &[usize]) {
        for &a in s {
            self.counts[a] += 1;
            for &b in s {
                if a != b {
                    self.pairs[a][b] += 1;
                }
            }
        }
        self.used.insert(config);
        self.lo = pool.iter().map(|r| self.counts[*r]).min().unwrap_or(0);
        self.hi = pool.iter().map(|r| self.counts[*r]).max().unwrap_or(0);
        self.at_lo = pool.iter().filter(|r| self.counts[**r] == self.lo).count();
    }
}

/// How a candidate configuration ranks, smaller first: whether it unbalances the regions, how
/// often its regions were seen, how often its pairs were, and a random tie-break.
type Rank = (bool, usize, usize, u64);

/// Above this many k-subsets of the pool, each configuration is chosen among this many drawn
/// at random instead of among all.
const EXHAUSTIVE_LIMIT: usize = 50_000;

/// The best unused configuration of `fixed` plus one of `options` (subsets of the pool):
/// least-seen regions first, then least-seen pairs, then at random.
fn best_of<'a>(
    options: impl Iterator<Item = &'a [usize]>,
    fixed: TactileConfig,
    tally: &Tally,
    rng: &mut SplitMix64,
) -> Option<(Rank, Vec<usize>)> {
    let mut best: Option<(Rank, &[usize])> = None;
    for s in options {
        let (off, p, r) = tally.cost(s);
        let key = (off, r, p, rng.next_u64());
        if best.as_ref().is_none_or(|(b, _)| key < *b)
            && !tally.used.contains(&TactileConfig::from_indices(s.iter().copied()).union(fixed))
        {
            best = Some((key, s));
        }
    }
    best.map(|(k, s)| (k, s.to_vec()))
}

/// Pair-balanced configurations, one at a time: each takes the least-seen regions, and among
/// those the least-seen pairs (every k-subset of the pool is looked at, or
/// [`EXHAUSTIVE_LIMIT`] drawn at random where there are more). With `families`, every other
/// configuration (while they last) is a family cut to or completed to `k` the same way. Each
/// configuration depends only on the seed and the ones before it, so a larger `count` keeps
/// every earlier configuration.
fn pair_balanced(p: &SubsetsParams, fixed: TactileConfig, kind: &str) -> Result<Vec<TactileConfig>, String> {
    let mut rng = SplitMix64::new(p.seed);
    let mut fams = if p.families { family_order(&p.pool, p.k, &mut rng) } else { Vec::new() };
    let all = (binomial(p.pool.len(), p.k) <= EXHAUSTIVE_LIMIT as u128).then(|| all_subsets(&p.pool, p.k));
    let mut tally = Tally::new(&p.pool);
    let mut out = Vec::with_capacity(p.count);
    while out.len() < p.count {
        // Every other configuration is the first waiting family that keeps the regions balanced.
        let mut pick = None;
        if out.len() % 2 == 0 {
            for i in 0..fams.len() {
                if let Some((key, s)) = family_config(&fams[i], p, fixed, &tally, &mut rng)
                    && !key.0
                {
                    fams.remove(i);
                    pick = Some(s);
                    break;
                }
            }
        }
        let pick = match (pick, &all) {
            (Some(s), _) => Some(s),
            (None, Some(all)) => best_of(all.iter().map(Vec::as_slice), fixed, &tally, &mut rng).map(|b| b.1),
            (None, None) => {
                let drawn: Vec<Vec<usize>> =
                    (0..EXHAUSTIVE_LIMIT).map(|_| random_subset(&p.pool, p.k, &mut rng)).collect();
                best_of(drawn.iter().map(Vec::as_slice), fixed, &tally, &mut rng).map(|b| b.1)
            }
        };
        let Some(s) = pick else {
            return Err(format!("design `{kind}`: ran out of distinct configurations"));
        };
        let config = TactileConfig::from_indices(s.iter().copied()).union(fixed);
        tally.add(&s, config, &p.pool);
        out.push(config);
    }
    Ok(out)
}

/// A family as a configuration of `k`: its best `k` members, or all of them completed by the
/// best other regions of the pool (with its cost); `None` when every such configuration is taken.
fn family_config(
    family: &[usize],
    p: &SubsetsParams,
    fixed: TactileConfig,
    tally: &Tally,
    rng: &mut SplitMix64,
) -> Option<(Rank, Vec<usize>)> {
    if family.len() >= p.k {
        return best_of(all_subsets(family, p.k).iter().map(Vec::as_slice), fixed, tally, rng);
    }
    let rest: Vec<usize> = p.pool.iter().copied().filter(|r| !family.contains(r)).collect();
    let options: Vec<Vec<usize>> = all_subsets(&rest, p.k - family.len())
        .into_iter()
        .map(|mut s| {
            s.extend_from_slice(family);
            s.sort_unstable();
            s
        })
        .collect();
    best_of(options.iter().map(Vec::as_slice), fixed, tally, rng)
}

/// `k` regions of `pool` drawn at random, sorted.
fn random_subset(pool: &[usize], k: usize, rng: &mut SplitMix64) -> Vec<usize> {
    let mut v = pool.to_vec();
    for i in 0..k.min(v.len()) {
        let j = i + rng.below(v.len() - i);
        v.swap(i, j);
    }
    v.truncate(k);
    v.sort_unstable();
    v
}

fn all_subsets(pool: &[usize], k: usize) -> Vec<Vec<usize>> {
    fn rec(pool: &[usize], k: usize, start: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for i in start..pool.len() {
            cur.push(pool[i]);
            rec(pool, k, i + 1, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    rec(pool, k, 0, &mut Vec::new(), &mut out);
    out
}

// ---------------------------------------------------------------------------------------------
// Coverage.

/// How often each region and each pair of regions appears in a list of configurations.
#[derive(Debug, Clone, PartialEq)]
pub struct Coverage {
    /// Configurations counted.
    pub configs: usize,
    /// Appearances of each region, catalog order.
    pub region: [usize; REGION_COUNT],
    /// Appearances of each pair (symmetric; the diagonal is the region count).
    pub pair: [[usize; REGION_COUNT]; REGION_COUNT],
}

impl Coverage {
    /// The coverage of `configs`.
    pub fn of(configs: &[TactileConfig]) -> Coverage {
        let mut cov =
            Coverage { configs: configs.len(), region: [0; REGION_COUNT], pair: [[0; REGION_COUNT]; REGION_COUNT] };
        for c in configs {
            let idx = c.indices();
            for &a in &idx {
                cov.region[a] += 1;
                for &b in &idx {
                    cov.pair[a][b] += 1;
                }
            }
        }
        cov
    }

    /// Distinct partners of region `r`.
    pub fn partners(&self, r: usize) -> usize {
        (0..REGION_COUNT).filter(|&o| o != r && self.pair[r][o] > 0).count()
    }

    /// A short text summary: per region its count and distinct partners, then the pair range.
    pub fn summary(&self) -> String {
        let mut s = format!("{} configurations\n{:<8} {:>5} {:>8}\n", self.configs, "region", "count", "partners");
        for (i, r) in regions::regions().iter().enumerate() {
            s.push_str(&format!("{:<8} {:>5} {:>8}\n", r.name, self.region[i], self.partners(i)));
        }
        let off: Vec<usize> = (0..REGION_COUNT)
            .flat_map(|a| ((a + 1)..REGION_COUNT).map(move |b| (a, b)))
            .map(|(a, b)| self.pair[a][b])
            .collect();
        let (lo, hi) = off.iter().fold((usize::MAX, 0), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        s.push_str(&format!(
            "pairs: each pair appears {lo} to {hi} times; {} of 171 pairs never appear together\n",
            off.iter().filter(|v| **v == 0).count()
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        s.parse().expect("toml")
    }

    fn configs(s: &str) -> Vec<TactileConfig> {
        generate(&DesignConfig::from_table(table(s)).expect("parses"))
            .expect("generates")
            .into_iter()
            .map(|c| c.config)
            .collect()
    }

    #[test]
    fn baselines_are_b1_and_b2() {
        let c = generate(&DesignConfig::from_table(table("kind = 'baselines'")).expect("ok")).expect("ok");
        assert_eq!(c.len(), 2);
        assert!(c[0].config.is_empty());
        assert_eq!(c[1].config.len(), 5);
    }

    #[test]
    fn unknown_designs_and_parameters_are_errors() {
        let e = DesignConfig::from_table(table("kind = 'baseline'")).expect_err("an error");
        assert!(e.message.contains("did you mean `baselines`"), "{e}");
        let e = DesignConfig::from_table(table("kind = 'baselines'\nk = 3")).expect_err("an error");
        assert!(e.message.contains("no parameter `k`"), "{e}");
        let d = DesignConfig::from_table(table("kind = 'explicit'\nconfigs = [['FFdis'], ['FFdis']]")).expect("parses");
        assert!(generate(&d).expect_err("an error").contains("twice"));
        let e = DesignConfig::from_table(table("kind = 'subsets'\nk = 5")).expect_err("an error");
        assert!(e.message.contains("needs `count`"), "{e}");
        let e = DesignConfig::from_table(table("kind = 'fixed-plus'\nfixed = ['tips']\nk = 3\ncount = 5"))
            .expect_err("an error");
        assert!(e.message.contains("unknown region `tips`"), "{e}");
    }

    #[test]
    fn latitude_rows_have_five_regions_each_and_cover_the_hand() {
        let c = configs("kind = 'latitude'");
        assert_eq!(c.len(), 4);
        assert!(c.iter().all(|c| c.len() == 5), "{c:?}");
        assert_eq!(c[0], TactileConfig::from_indices(Group::Fingertips.members()));
        assert!(c[1].names().contains(&"THprox") && c[2].names().contains(&"THprox"));
        assert!(c[3].names().contains(&"THpalm"));
        let all = c.iter().fold(TactileConfig::NONE, |a, b| a.union(*b));
        assert_eq!(all.len(), 19);
        assert_eq!(configs("kind = 'latitude'\nthumb_middle = 'none'")[1].len(), 4);
    }

    #[test]
    fn subsets_are_balanced_distinct_varied_and_deterministic() {
        for (families, balance) in [(true, "pairs"), (false, "pairs"), (true, "regions"), (false, "regions")] {
            let spec =
                format!("kind = 'subsets'\nk = 5\ncount = 38\nseed = 3\nfamilies = {families}\nbalance = '{balance}'");
            let c = configs(&spec);
            assert_eq!(c.len(), 38);
            assert!(c.iter().all(|c| c.len() == 5));
            let mut d = c.clone();
            d.sort();
            d.dedup();
            assert_eq!(d.len(), 38, "no duplicates");
            let cov = Coverage::of(&c);
            let (lo, hi) =
                (cov.region.iter().min().copied().unwrap_or(0), cov.region.iter().max().copied().unwrap_or(0));
            // 38 x 5 = 190 = 19 x 10: every region ten times (give or take the families' slack).
            assert!(
                hi - lo <= if families { 2 } else { 0 },
                "families={families} {balance}: {lo}..{hi}\n{}",
                cov.summary()
            );
            assert!((0..19).all(|r| cov.partners(r) >= 8), "varied partners\n{}", cov.summary());
            assert_eq!(configs(&spec), c, "deterministic");
            assert_ne!(configs(&spec.replace("seed = 3", "seed = 4")), c, "the seed matters");
            // The families are there when asked for: many configurations hold a whole family (or
            // lie inside one), far more than by chance.
            let fams = super::families();
            let whole = c
                .iter()
                .filter(|c| {
                    fams.iter()
                        .any(|(_, f)| f.iter().all(|r| c.contains(*r)) || c.indices().iter().all(|r| f.contains(r)))
                })
                .count();
            assert_eq!(whole >= 10, families, "{families} {balance}: {whole} configurations hold a family");
        }
    }

    /// Every pair's count among `c` (each pair once).
    fn pair_counts(c: &[TactileConfig]) -> Vec<usize> {
        let cov = Coverage::of(c);
        (0..19).flat_map(|a| ((a + 1)..19).map(move |b| (a, b))).map(|(a, b)| cov.pair[a][b]).collect()
    }

    #[test]
    fn pair_balanced_designs_pair_every_region_evenly_and_extend_without_changing() {
        let c = configs("kind = 'subsets'\nk = 5\ncount = 38");
        let pairs = pair_counts(&c);
        // 380 pair slots over 171 pairs: 2.2 each at best (2 or 3).
        assert!(pairs.iter().all(|p| (1..=4).contains(p)), "{pairs:?}");
        assert!(pairs.iter().filter(|p| (2..=3).contains(*p)).count() >= 150, "{pairs:?}");
        let earlier =
            pair_counts(&configs("kind = 'subsets'\nk = 5\ncount = 38\nbalance = 'regions'\nfamilies = true"));
        let var = |v: &[usize]| v.iter().map(|p| (*p as f64 - 380.0 / 171.0).powi(2)).sum::<f64>();
        assert!(
            var(&pairs) < var(&earlier) * 0.8,
            "pairs closer to even than the region-balanced design: {} against {}",
            var(&pairs),
            var(&earlier)
        );
        // A larger count keeps every earlier configuration, in order (also with families).
        for extra in ["", "\nfamilies = true"] {
            let short = configs(&format!("kind = 'subsets'\nk = 5\ncount = 38{extra}"));
            let long = configs(&format!("kind = 'subsets'\nk = 5\ncount = 40{extra}"));
            assert_eq!(long[..38], short[..], "{extra}");
        }
        let short = configs("kind = 'fixed-plus'\nfixed = ['fingertips']\nk = 3\ncount = 28");
        let long = configs("kind = 'fixed-plus'\nfixed = ['fingertips']\nk = 3\ncount = 42");
        assert_eq!(long[..28], short[..]);
    }

    #[test]
    fn region_balance_reproduces_the_earlier_designs() {
        // The configurations the generator gave before pair balance (families on by default then).
        let ids = |s: &str| configs(s).iter().map(|c| c.id()).collect::<Vec<_>>().join(",");
        assert_eq!(
            ids("kind = 'subsets'\nk = 5\ncount = 38\nbalance = 'regions'\nfamilies = true"),
            "t48888,t0f200,t03304,t04852,t02223,t10f00,t2cc00,t08164,t11111,t70088,t000cd,t02194,t24444,t400f0,t00433,t11842,t2000f,t44218,t0a481,t71020,t68102,t03828,t14680,t01548,t40a05,t36020,t18016,t28250,t05182,t42428,t22901,t54041,t00aa2,t09418,t41406,t22890,t0412c,t18241"
        );
        assert_eq!(
            ids("kind = 'fixed-plus'\nfixed = ['fingertips']\nk = 3\ncount = 28\nbalance = 'regions'\nfamilies = true"),
            "t31155,t111f1,t17311,t11953,t11333,t71119,t111d5,t15913,t51199,t11f11,t1d911,t13195,t1111f,t19133,t59511,t33511,t11539,t39311,t57111,t19159,t15591,t51915,t33131,t11399,t15135,t13951,t31513,t59311"
        );
    }

    #[test]
    fn adaptive_designs_start_with_a_pair_balanced_round_and_check_their_parameters() {
        let d = DesignConfig::from_table(table(
            "kind = 'adaptive'\nk = 5\ninitial = 24\nbatch = 6\nbudget = 60\nconfidence = 0.9\ntolerance = 0.5",
        ))
        .expect("parses");
        let DesignConfig::Adaptive(p) = &d else { panic!("{d:?}") };
        assert_eq!((p.k, p.top, p.initial, p.batch, p.budget, p.pool.len()), (5, 5, 24, 6, 60, 19));
        let first: Vec<TactileConfig> = generate(&d).expect("first round").into_iter().map(|c| c.config).collect();
        assert_eq!(
            first,
            configs("kind = 'subsets'\nk = 5\ncount = 24"),
            "the first round is the pair-balanced subsets design"
        );
        let defaults = DesignConfig::from_table(table("kind = 'adaptive'\nk = 3\npool = ['ff', 'mf', 'rf', 'lf']"))
            .expect("parses");
        let DesignConfig::Adaptive(p) = &defaults else { panic!() };
        assert_eq!((p.top, p.initial, p.batch), (ADAPTIVE_TOP, 16 + ADAPTIVE_EXTRA_FIRST, ADAPTIVE_BATCH));
        for (bad, says) in [
            ("k = 19", "leaves nothing to choose"),
            ("k = 5\ntop = 19", "must be smaller"),
            ("k = 5\ninitial = 30\nbudget = 20", "smaller than the first round"),
            ("k = 5\nconfidence = 1.5", "between"),
            ("k = 5\ninitial = 2", "cover only"),
            ("k = 5\ntolerance = 'big'", "must be a number"),
        ] {
            let e = DesignConfig::from_table(table(&format!("kind = 'adaptive'\n{bad}"))).expect_err(bad);
            assert!(e.message.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn fixed_plus_always_holds_the_fixed_regions() {
        let c = configs("kind = 'fixed-plus'\nfixed = ['fingertips']\nk = 3\ncount = 28\nseed = 1");
        let tips = TactileConfig::from_indices(Group::Fingertips.members());
        assert_eq!(c.len(), 28);
        assert!(c.iter().all(|c| c.len() == 8 && c.union(tips) == *c));
        let cov = Coverage::of(&c);
        let others: Vec<usize> = (0..19).filter(|i| !tips.contains(*i)).map(|i| cov.region[i]).collect();
        assert!(others.iter().max().unwrap_or(&0) - others.iter().min().unwrap_or(&0) <= 2, "{others:?}");
        let mut d = c.clone();
        d.sort();
        d.dedup();
        assert_eq!(d.len(), 28);
    }

    #[test]
    fn impossible_designs_are_clear_errors() {
        let make = |s: &str| generate(&DesignConfig::from_table(table(s)).expect("parses"));
        let e = make("kind = 'subsets'\nk = 5\ncount = 3").expect_err("an error");
        assert!(e.contains("cannot be balanced") && e.contains("count >= 4"), "{e}");
        let e = make("kind = 'fixed-plus'\nfixed = ['all']\nk = 1\ncount = 1").expect_err("an error");
        assert!(e.contains("cannot be balanced"), "{e}");
        let e = make("kind = 'subsets'\nk = 2\ncount = 5\npool = ['FFdis', 'MFdis', 'RFdis']").expect_err("an error");
        assert!(e.contains("only 3 distinct"), "{e}");
        // Every combination is fine, though.
        assert_eq!(
            make("kind = 'subsets'\nk = 2\ncount = 3\npool = ['FFdis', 'MFdis', 'RFdis']").expect("ok").len(),
            3
        );
    }

    #[test]
    fn every_documented_parameter_is_accepted() {
        let base = [
            ("latitude", ""),
            ("subsets", "k = 2\ncount = 10\n"),
            ("fixed-plus", "fixed = ['fingertips']\nk = 2\ncount = 7\n"),
            ("explicit", "configs = [['FFdis']]\n"),
            ("adaptive", "k = 5\n"),
        ];
        for d in crate::plan::REFERENCE.iter().filter(|d| d.table == "design" && d.key != "kind") {
            let value = match d.key {
                "configs" => "[['FFdis']]",
                "thumb_middle" => "'THprox'",
                "fixed" | "pool" => "['fingertips', 'palm']",
                "families" | "move_positions" => "false",
                "balance" => "'regions'",
                "confidence" => "0.9",
                "tolerance" => "0.5",
                "initial" | "budget" => "40",
                _ => "3",
            };
            let ok = base.iter().any(|(kind, rest)| {
                let rest: String = rest
                    .lines()
                    .filter(|l| !l.starts_with(&format!("{} =", d.key)))
                    .map(|l| format!("{l}\n"))
                    .collect();
                DesignConfig::from_table(table(&format!("kind = '{kind}'\n{rest}{} = {value}", d.key))).is_ok()
            });
            assert!(ok, "documented design parameter `{}` is accepted by no design", d.key);
        }
    }

    #[test]
    fn latitude_rows_move_the_observed_positions() {
        let rows = generate(&DesignConfig::from_table(table("kind = 'latitude'")).expect("valid")).expect("rows");
        let points: Vec<_> = rows.iter().map(|r| r.task["position_points"].as_str().unwrap_or("")).collect();
        assert_eq!(points, ["distal", "middle", "proximal", "palm"]);
        let fixed =
            generate(&DesignConfig::from_table(table("kind = 'latitude'\nmove_positions = false")).expect("valid"))
                .expect("rows");
        assert!(fixed.iter().all(|r| r.task.is_empty()));
        let names: Vec<Vec<&str>> = position_rows().iter().map(|(_, c)| c.names()).collect();
        assert_eq!(names[1], ["FFmid", "MFmid", "RFmid", "LFmid", "THprox"]);
    }

    #[test]
    fn families_have_the_study_shapes() {
        let f = families();
        assert_eq!(f.iter().filter(|(n, _)| n.starts_with("phalanx")).count(), 4);
        assert!(f.iter().filter(|(n, _)| n.starts_with("diagonal")).all(|(_, idx)| idx.len() == 4));
        assert!(f.iter().filter(|(n, _)| n.starts_with("quadrant")).all(|(_, idx)| idx.len() == 4));
    }
}
