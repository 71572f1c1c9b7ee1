//! Tactile configurations: which of the 19 regions a run senses, with a stable canonical id.

use crate::regions::{self, REGION_COUNT};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A set of regions. The canonical id is the set's bit mask in catalog order, as `t` plus five
/// hex digits (`t00000` is no touch, `t11111`-style ids never depend on listing order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct TactileConfig {
    mask: u32,
}

impl TactileConfig {
    /// The empty configuration (no touch; the study's B1).
    pub const NONE: TactileConfig = TactileConfig { mask: 0 };

    /// From region indices (catalog order); out-of-range indices are ignored.
    pub fn from_indices<I: IntoIterator<Item = usize>>(indices: I) -> Self {
        let mask = indices.into_iter().filter(|i| *i < REGION_COUNT).fold(0u32, |m, i| m | (1 << i));
        TactileConfig { mask }
    }

    /// From region names; the first unknown name is returned as the error.
    pub fn from_names<'a, I: IntoIterator<Item = &'a str>>(names: I) -> Result<Self, String> {
        let mut idx = Vec::new();
        for n in names {
            idx.push(regions::index_of(n).ok_or_else(|| n.to_string())?);
        }
        Ok(Self::from_indices(idx))
    }

    /// From a canonical id (`t` + hex mask).
    pub fn parse_id(id: &str) -> Option<Self> {
        let hex = id.strip_prefix('t')?;
        let mask = u32::from_str_radix(hex, 16).ok()?;
        (mask < (1 << REGION_COUNT)).then_some(TactileConfig { mask })
    }

    /// The bit mask.
    pub fn mask(self) -> u32 {
        self.mask
    }

    /// Canonical id, stable across listing order.
    pub fn id(self) -> String {
        format!("t{:05x}", self.mask)
    }

    /// Number of regions.
    pub fn len(self) -> usize {
        self.mask.count_ones() as usize
    }

    /// No region at all.
    pub fn is_empty(self) -> bool {
        self.mask == 0
    }

    /// Does it include region `index`?
    pub fn contains(self, index: usize) -> bool {
        index < REGION_COUNT && self.mask & (1 << index) != 0
    }

    /// Region indices in catalog order.
    pub fn indices(self) -> Vec<usize> {
        (0..REGION_COUNT).filter(|i| self.contains(*i)).collect()
    }

    /// Region names in catalog order.
    pub fn names(self) -> Vec<&'static str> {
        self.indices().into_iter().map(|i| regions::regions()[i].name.as_str()).collect()
    }

    /// Union of two configurations.
    pub fn union(self, other: TactileConfig) -> TactileConfig {
        TactileConfig { mask: self.mask | other.mask }
    }
}

impl fmt::Display for TactileConfig {
    /// `none` or the region names joined by `+` in catalog order.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() { f.write_str("none") } else { f.write_str(&self.names().join("+")) }
    }
}

/// A configuration of a plan, with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedConfig {
    /// The regions.
    pub config: TactileConfig,
    /// Label.
    pub label: Option<String>,
    /// Runs first.
    pub baseline: bool,
    /// Task settings of this configuration over the sweep's (a design's choice, e.g. the latitude
    /// design moves the observed positions with the touch sensors).
    pub task: serde_json::Map<String, serde_json::Value>,
}

impl PlannedConfig {
    /// A configuration with no settings of its own.
    pub fn new(config: TactileConfig, label: Option<String>, baseline: bool) -> Self {
        PlannedConfig { config, label, baseline, task: Default::default() }
    }
}

/// A configuration as it travels in specs and results: id, label and names, all derived.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigRecord {
    /// Canonical id.
    pub id: String,
    /// Label from the plan (`B1`) or the region list.
    pub label: String,
    /// Region names in catalog order.
    pub regions: Vec<String>,
}

impl ConfigRecord {
    /// Build the record of `config` with an optional label.
    pub fn new(config: TactileConfig, label: Option<&str>) -> Self {
        ConfigRecord {
            id: config.id(),
            label: label.map_or_else(|| config.to_string(), str::to_string),
            regions: config.names().into_iter().map(str::to_string).collect(),
        }
    }

    /// The configuration, checked against the catalog.
    pub fn config(&self) -> Result<TactileConfig, String> {
        let c = TactileConfig::from_names(self.regions.iter().map(String::as_str))
            .map_err(|n| format!("unknown region `{n}`"))?;
        if c.id() != self.id {
            return Err(format!("config id `{}` does not match its regions (expected `{}`)", self.id, c.id()));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_is_order_independent_and_round_trips() {
        let a = TactileConfig::from_names(["THdis", "FFdis"]).expect("known");
        let b = TactileConfig::from_names(["FFdis", "THdis"]).expect("known");
        assert_eq!(a, b);
        assert_eq!(a.id(), b.id());
        assert_eq!(TactileConfig::parse_id(&a.id()), Some(a));
        assert_eq!(a.to_string(), "FFdis+THdis");
        assert_eq!(TactileConfig::NONE.id(), "t00000");
        assert_eq!(TactileConfig::NONE.to_string(), "none");
    }

    #[test]
    fn unknown_names_are_reported() {
        assert_eq!(TactileConfig::from_names(["FFdis", "FFtip"]), Err("FFtip".to_string()));
        assert!(TactileConfig::parse_id("t80000").is_none());
        assert!(TactileConfig::parse_id("x1").is_none());
    }

    #[test]
    fn record_checks_its_id() {
        let c = TactileConfig::from_names(["MFpalm"]).expect("known");
        let mut r = ConfigRecord::new(c, None);
        assert_eq!(r.config(), Ok(c));
        r.id = "t00001".into();
        assert!(r.config().is_err());
    }
}
