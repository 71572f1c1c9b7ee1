//! Experimental designs: generators of tactile configurations, used in plans as
//! `[[design]] kind = "..."` with parameters.
//!
//! This is the extension point for new designs: add a variant to [`DesignConfig`], parse its
//! parameters in [`DesignConfig::from_table`] and generate its configurations in [`generate`].

use crate::config::TactileConfig;
use crate::plan::{resolve_region_name, PlannedConfig};
use crate::regions::Group;
use crate::suggest;

/// Designs this build knows.
pub const DESIGNS: [&str; 2] = ["baselines", "explicit"];

/// A design with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignConfig {
    /// B1 (no touch) and B2 (the five fingertips).
    Baselines,
    /// The configurations listed in `configs = [["FFdis", "THdis"], ...]`.
    Explicit(Vec<Vec<String>>),
}

impl DesignConfig {
    /// Parse a `[[design]]` table.
    pub fn from_table(mut t: toml::Table) -> Result<DesignConfig, String> {
        let kind = match t.remove("kind") {
            Some(toml::Value::String(k)) => k,
            Some(_) => return Err("design `kind` must be a string".into()),
            None => return Err(format!("a [[design]] needs `kind`, one of {}", DESIGNS.join(", "))),
        };
        let design = match kind.as_str() {
            "baselines" => DesignConfig::Baselines,
            "explicit" => {
                let Some(toml::Value::Array(list)) = t.remove("configs") else {
                    return Err("design `explicit` needs `configs = [[\"FFdis\", ...], ...]`".into());
                };
                let mut out = Vec::new();
                for item in list {
                    let toml::Value::Array(names) = item else {
                        return Err("design `explicit`: each entry of `configs` is a list of region names".into());
                    };
                    let names: Option<Vec<String>> = names.into_iter().map(|n| n.as_str().map(str::to_string)).collect();
                    out.push(names.ok_or("design `explicit`: region names must be strings")?);
                }
                DesignConfig::Explicit(out)
            }
            other => {
                return Err(format!("unknown design `{other}`{}; this build has {}", suggest::hint(other, DESIGNS), DESIGNS.join(", ")));
            }
        };
        if let Some(k) = t.keys().next() {
            return Err(format!("design `{kind}` has no parameter `{k}`"));
        }
        Ok(design)
    }
}

/// The configurations of a design, in a deterministic order.
pub fn generate(design: &DesignConfig) -> Result<Vec<PlannedConfig>, String> {
    Ok(match design {
        DesignConfig::Baselines => vec![
            PlannedConfig { config: TactileConfig::NONE, label: Some("B1".into()), baseline: true },
            PlannedConfig {
                config: TactileConfig::from_indices(Group::Fingertips.members()),
                label: Some("B2".into()),
                baseline: true,
            },
        ],
        DesignConfig::Explicit(list) => {
            let mut out: Vec<PlannedConfig> = Vec::new();
            for names in list {
                let mut idx = Vec::new();
                for n in names {
                    idx.extend(resolve_region_name(n)?);
                }
                let config = TactileConfig::from_indices(idx);
                if out.iter().any(|c| c.config == config) {
                    return Err(format!("design `explicit` lists `{config}` twice"));
                }
                out.push(PlannedConfig { config, label: None, baseline: false });
            }
            out
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        s.parse().expect("toml")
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
        let e = DesignConfig::from_table(table("kind = 'baseline'")).unwrap_err();
        assert!(e.contains("did you mean `baselines`"), "{e}");
        let e = DesignConfig::from_table(table("kind = 'baselines'\nk = 3")).unwrap_err();
        assert!(e.contains("no parameter `k`"), "{e}");
        let d = DesignConfig::from_table(table("kind = 'explicit'\nconfigs = [['FFdis'], ['FFdis']]")).expect("parses");
        assert!(generate(&d).unwrap_err().contains("twice"));
    }
}
