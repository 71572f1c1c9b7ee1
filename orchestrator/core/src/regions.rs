//! The 19 tactile regions of the hand, embedded from `mjcf/regions.toml` and validated here.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::OnceLock;

/// Number of regions in the catalog.
pub const REGION_COUNT: usize = 19;

/// The catalog file, embedded at compile time so the binary and the Python module agree.
pub const REGIONS_TOML: &str = include_str!("../../../mjcf/regions.toml");

/// A finger of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Finger {
    /// Thumb.
    TH,
    /// First (index) finger.
    FF,
    /// Middle finger.
    MF,
    /// Ring finger.
    RF,
    /// Little finger.
    LF,
}

impl Finger {
    /// All fingers, thumb first.
    pub const ALL: [Finger; 5] = [Finger::TH, Finger::FF, Finger::MF, Finger::RF, Finger::LF];

    /// Short name (`TH`, `FF`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Finger::TH => "TH",
            Finger::FF => "FF",
            Finger::MF => "MF",
            Finger::RF => "RF",
            Finger::LF => "LF",
        }
    }
}

/// The row of the hand a region lies in, from the fingertips down to the upper palm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Latitude {
    /// Distal phalanges (fingertips).
    Distal,
    /// Middle phalanges.
    Middle,
    /// Proximal phalanges.
    Proximal,
    /// Upper palm.
    Palm,
}

impl Latitude {
    /// All latitudes, fingertips first.
    pub const ALL: [Latitude; 4] = [Latitude::Distal, Latitude::Middle, Latitude::Proximal, Latitude::Palm];

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Latitude::Distal => "distal",
            Latitude::Middle => "middle",
            Latitude::Proximal => "proximal",
            Latitude::Palm => "palm",
        }
    }
}

/// One tactile region: a box site on a hand body and the collision geom whose contacts it reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Region name, e.g. `FFdis`.
    pub name: String,
    /// The finger it belongs to.
    pub finger: Finger,
    /// Its row on the hand.
    pub latitude: Latitude,
    /// MJCF body that carries the site.
    pub body: String,
    /// MJCF collision geom whose contacts the region reports (`geom2` of the contact sensor).
    pub geom: String,
    /// Box centre in the body frame (m).
    pub pos: [f64; 3],
    /// Box half-size (m).
    pub half_size: [f64; 3],
    /// Centre on a 2-D palm-side drawing of the hand (0 to 100 on both axes).
    pub draw: [f64; 2],
}

/// Prefix of each region's MJCF box site, its contact sensor and its frame in recorded episodes
/// (`region:FFdis`).
pub const SITE_PREFIX: &str = "region:";
/// Prefix of each region's optional object-only contact sensor (`region_obj:FFdis`).
pub const OBJECT_SENSOR_PREFIX: &str = "region_obj:";

impl Region {
    /// Name of the MJCF site and sensor of this region (`region:FFdis`).
    pub fn site_name(&self) -> String {
        format!("{SITE_PREFIX}{}", self.name)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RegionsFile {
    region: Vec<Region>,
}

/// Error in the embedded catalog (caught by the unit tests, so it never reaches a user).
#[derive(Debug, thiserror::Error)]
#[error("mjcf/regions.toml: {0}")]
pub struct CatalogError(pub String);

fn parse_catalog(text: &str) -> Result<Vec<Region>, CatalogError> {
    let file: RegionsFile = toml::from_str(text).map_err(|e| CatalogError(e.to_string()))?;
    if file.region.len() != REGION_COUNT {
        return Err(CatalogError(format!("expected {REGION_COUNT} regions, found {}", file.region.len())));
    }
    for (i, r) in file.region.iter().enumerate() {
        if file.region[..i].iter().any(|o| o.name == r.name) {
            return Err(CatalogError(format!("region `{}` is declared twice", r.name)));
        }
        if r.half_size.iter().any(|h| *h <= 0.0) {
            return Err(CatalogError(format!("region `{}` has a non-positive half-size", r.name)));
        }
    }
    Ok(file.region)
}

/// The 19 regions in catalog order (the bit order of configuration ids).
pub fn regions() -> &'static [Region] {
    static CATALOG: OnceLock<Vec<Region>> = OnceLock::new();
    CATALOG.get_or_init(|| match parse_catalog(REGIONS_TOML) {
        Ok(r) => r,
        // The catalog is compiled in and validated by `catalog_is_valid`; reaching this is a build bug.
        Err(e) => panic!("{e}"),
    })
}

/// Index of the region called `name` (exact, case-sensitive).
pub fn index_of(name: &str) -> Option<usize> {
    regions().iter().position(|r| r.name == name)
}

/// Region names in catalog order.
pub fn names() -> impl Iterator<Item = &'static str> {
    regions().iter().map(|r| r.name.as_str())
}

/// The region a misspelt name most likely means when it names a finger and a part of it in other
/// words (`FFtip`, `thumb_base`, `MFmiddle`): the finger's region of that part; else the finger's
/// region closest in spelling. `None` when the name names no finger.
fn region_meant(name: &str) -> Option<String> {
    let lower = name.to_ascii_lowercase();
    let fingers = [
        ("ff", "FF"),
        ("mf", "MF"),
        ("rf", "RF"),
        ("lf", "LF"),
        ("th", "TH"),
        ("thumb", "TH"),
        ("index", "FF"),
        ("middle", "MF"),
        ("ring", "RF"),
        ("little", "LF"),
    ];
    let (code, rest) = fingers
        .iter()
        .filter(|(p, _)| lower.starts_with(p))
        .max_by_key(|(p, _)| p.len())
        .map(|(p, c)| (*c, lower[p.len()..].trim_start_matches(['_', '-', ' ']).to_string()))?;
    let parts = [
        ("tip", "dis"),
        ("dist", "dis"),
        ("distal", "dis"),
        ("mid", "mid"),
        ("middle", "mid"),
        ("prox", "prox"),
        ("proximal", "prox"),
        ("base", "prox"),
        ("palm", "palm"),
    ];
    if let Some((_, part)) = parts.iter().find(|(w, _)| rest == *w || rest.starts_with(w)) {
        let candidate = format!("{code}{part}");
        if index_of(&candidate).is_some() {
            return Some(candidate);
        }
    }
    let of_finger: Vec<&str> = names().filter(|n| n.starts_with(code)).collect();
    crate::suggest::did_you_mean(name, of_finger).map(str::to_string)
}

/// Resolve one region-or-group name into indices, with a suggestion when it is unknown.
pub fn resolve_name(name: &str) -> Result<Vec<usize>, String> {
    if let Some(i) = index_of(name) {
        return Ok(vec![i]);
    }
    if let Some(g) = Group::parse(name) {
        return Ok(g.members());
    }
    let hint = match region_meant(name) {
        Some(r) => format!(" (did you mean `{r}`?)"),
        None => crate::suggest::hint(name, names().chain(Group::NAMES)),
    };
    Err(format!(
        "unknown region `{name}`{hint}; expected a region ({}) or a group ({})",
        names().collect::<Vec<_>>().join(", "),
        Group::NAMES.join(", ")
    ))
}

/// Named groups of regions usable in plans besides the region names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Every region.
    All,
    /// The five fingertips (the study's B2).
    Fingertips,
    /// Every region of one latitude.
    Latitude(Latitude),
    /// Every region of one finger.
    Finger(Finger),
}

impl Group {
    /// Group names accepted in plans.
    pub const NAMES: [&'static str; 13] = [
        "all",
        "fingertips",
        "distal",
        "middle",
        "proximal",
        "palm",
        "thumb",
        "ff",
        "mf",
        "rf",
        "lf",
        "index",
        "little",
    ];

    /// Parse a group name.
    pub fn parse(name: &str) -> Option<Group> {
        Some(match name {
            "all" => Group::All,
            "fingertips" => Group::Fingertips,
            "distal" => Group::Latitude(Latitude::Distal),
            "middle" => Group::Latitude(Latitude::Middle),
            "proximal" => Group::Latitude(Latitude::Proximal),
            "palm" => Group::Latitude(Latitude::Palm),
            "thumb" => Group::Finger(Finger::TH),
            "ff" | "index" => Group::Finger(Finger::FF),
            "mf" => Group::Finger(Finger::MF),
            "rf" => Group::Finger(Finger::RF),
            "lf" | "little" => Group::Finger(Finger::LF),
            _ => return None,
        })
    }

    /// Indices of the regions in the group, in catalog order.
    pub fn members(self) -> Vec<usize> {
        regions()
            .iter()
            .enumerate()
            .filter(|(_, r)| match self {
                Group::All => true,
                Group::Fingertips => r.latitude == Latitude::Distal,
                Group::Latitude(l) => r.latitude == l,
                Group::Finger(f) => r.finger == f,
            })
            .map(|(i, _)| i)
            .collect()
    }
}

impl fmt::Display for Latitude {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Display for Finger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_finger_and_a_part_in_other_words_suggest_the_region() {
        for (typo, meant) in [
            ("FFtip", "FFdis"),
            ("thumb_base", "THprox"),
            ("MFmiddle", "MFmid"),
            ("THdist", "THdis"),
            ("ffdis", "FFdis"),
            ("LFpal", "LFpalm"),
        ] {
            let e = resolve_name(typo).unwrap_err();
            assert!(e.contains(&format!("(did you mean `{meant}`?)")), "{typo}: {e}");
        }
        assert!(!resolve_name("banana").unwrap_err().contains("did you mean"));
        assert!(
            resolve_name("fingertip").unwrap_err().contains("did you mean `fingertips`"),
            "a group is still suggested"
        );
    }

    use super::*;

    #[test]
    fn catalog_is_valid() {
        let r = parse_catalog(REGIONS_TOML).expect("catalog parses");
        assert_eq!(r.len(), 19);
        assert_eq!(regions()[0].name, "FFdis");
    }

    #[test]
    fn every_finger_has_its_regions() {
        for f in Finger::ALL {
            let n = Group::Finger(f).members().len();
            assert_eq!(n, if f == Finger::TH { 3 } else { 4 }, "{f}");
        }
        assert_eq!(Group::Fingertips.members().len(), 5);
        assert_eq!(Group::Latitude(Latitude::Palm).members().len(), 5);
        // THprox is the thumb's proximal phalanx, so the middle row has only the four fingers.
        assert_eq!(Group::Latitude(Latitude::Middle).members().len(), 4);
        assert_eq!(Group::Latitude(Latitude::Proximal).members().len(), 5);
    }

    #[test]
    fn groups_parse() {
        for n in Group::NAMES {
            assert!(Group::parse(n).is_some(), "{n}");
        }
        assert!(Group::parse("knuckles").is_none());
    }

    #[test]
    fn broken_catalog_is_an_error() {
        assert!(parse_catalog("[[region]]\nname='x'").is_err());
    }
}
