//! `[[sensing]]`: the sensing models a plan crosses its configurations with. Each is a set of
//! `tactile_*` task settings (what a region's sensor reports, its range, resolution, noise and
//! latency) and what a sensor of that kind costs per region. A configuration without touch has no
//! sensor to model: it runs once per seed and object, under the sweep's `[task]`, and is the shared
//! control of every sensing model.

use super::error::Ctx;
use super::raw::RawSensing;
use crate::config::TactileConfig;
use crate::regions;
use crate::settings;
use serde_json::{Map, Value};
use std::ops::Range;
use toml::Spanned;

/// The `[[sensing]]` key of each task setting a sensing model sets.
pub const SENSING_KEYS: &[(&str, &str)] = &[
    ("encoding", "tactile_encoding"),
    ("threshold", "tactile_threshold"),
    ("range", "tactile_range"),
    ("resolution", "tactile_resolution"),
    ("latency", "tactile_latency"),
    ("noise_force", "tactile_noise_force"),
    ("noise_torque", "tactile_noise_torque"),
];

/// A sensing model of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct SensingModel {
    /// Label (the encoding's name unless the table gives one).
    pub label: String,
    /// The task settings it sets over the sweep's (`tactile_encoding` always).
    pub task: Map<String, Value>,
    /// The cost of one region's sensor (`None`: the plan gives no costs).
    pub cost: Option<f64>,
    /// Regions whose sensor costs something else, by region index.
    pub region_cost: Vec<(usize, f64)>,
}

impl SensingModel {
    /// The encoding (`tactile_encoding`).
    pub fn encoding(&self) -> &str {
        self.task.get("tactile_encoding").and_then(Value::as_str).unwrap_or("wrench6")
    }

    /// The cost of configuration `c`'s sensors under this model (`None` when the plan gives no
    /// cost for some region of it).
    pub fn cost_of(&self, c: TactileConfig) -> Option<f64> {
        sensor_cost(c, self.cost, |i| self.region_cost.iter().find(|(r, _)| *r == i).map(|(_, v)| *v))
    }
}

/// The sensor cost of configuration `c`: the sum over its regions of the region's own price
/// (`priced_apart`, by region index) or else `per_region`; `None` when some region has neither.
pub fn sensor_cost(
    c: TactileConfig,
    per_region: Option<f64>,
    priced_apart: impl Fn(usize) -> Option<f64>,
) -> Option<f64> {
    c.indices().into_iter().map(|i| priced_apart(i).or(per_region)).sum()
}

fn number(ctx: &Ctx, v: &Spanned<toml::Value>, what: &str) -> Result<f64, super::PlanError> {
    match v.get_ref() {
        toml::Value::Float(x) if x.is_finite() && *x >= 0.0 => Ok(*x),
        toml::Value::Integer(i) if *i >= 0 => Ok(*i as f64),
        other => Err(ctx.at(v, format!("{what} must be a number of at least 0, found {other}"))),
    }
}

/// The `[[sensing]]` tables: labels unique and well formed, every setting checked as in `[task]`
/// at its value, each model over `task` resolved together, no two models the same, costs
/// non-negative and their regions known.
pub(super) fn parse_sensing(
    ctx: &Ctx,
    raw: Vec<RawSensing>,
    task: &Map<String, Value>,
) -> Result<Vec<SensingModel>, super::PlanError> {
    let mut out: Vec<(SensingModel, Range<usize>)> = Vec::new();
    for s in raw {
        let mut overrides = Map::new();
        let values = [
            Some(&s.encoding),
            s.threshold.as_ref(),
            s.range.as_ref(),
            s.resolution.as_ref(),
            s.latency.as_ref(),
            s.noise_force.as_ref(),
            s.noise_torque.as_ref(),
        ];
        for ((key, setting), value) in SENSING_KEYS.iter().zip(values) {
            let Some(value) = value else { continue };
            let json =
                serde_json::to_value(value.get_ref()).map_err(|e| ctx.at(value, format!("sensing.{key}: {e}")))?;
            let checked = settings::TASK
                .check(setting, &json)
                .map_err(|e| ctx.at(value, format!("sensing.{key} (task.{setting}): {}", e.message)))?;
            overrides.insert((*setting).to_string(), checked);
        }
        let encoding = overrides["tactile_encoding"].as_str().unwrap_or_default().to_string();
        let (label, place) = match &s.label {
            Some(l) => (l.get_ref().clone(), l.span()),
            None => (encoding.clone(), s.encoding.span()),
        };
        if label.is_empty() || !label.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
            return Err(
                ctx.err(Some(place), format!("sensing label `{label}` must be letters, digits, `-`, `_` or `.`"))
            );
        }
        let line_of = |span: &Range<usize>| ctx.err(Some(span.clone()), "").line.unwrap_or(0);
        if let Some((_, first)) = out.iter().find(|(x, _)| x.label == label) {
            let hint = if s.label.is_none() { "; give each a `label`" } else { "" };
            return Err(ctx.err(
                Some(place),
                format!("sensing model `{label}` is listed twice (first on line {}){hint}", line_of(first)),
            ));
        }
        let mut merged = task.clone();
        merged.extend(overrides.clone());
        settings::TASK
            .resolve(&merged)
            .map_err(|e| ctx.err(Some(place.clone()), format!("sensing model `{label}`: {}", e.message)))?;
        if let Some((twin, first)) = out.iter().find(|(x, _)| x.task == overrides) {
            return Err(ctx.err(
                Some(place),
                format!(
                    "sensing model `{label}` sets the same values as `{}` (line {}): the two would be the same runs",
                    twin.label,
                    line_of(first)
                ),
            ));
        }
        let cost = s.cost.as_ref().map(|v| number(ctx, v, "sensing.cost")).transpose()?;
        let mut region_cost = Vec::new();
        for (name, value) in s.region_cost.iter().flatten() {
            let v = number(ctx, value, &format!("sensing.region_cost.{}", name.get_ref()))?;
            let members =
                regions::resolve_name(name.get_ref()).map_err(|m| ctx.at(name, format!("sensing.region_cost: {m}")))?;
            for i in members {
                region_cost.retain(|(r, _)| *r != i);
                region_cost.push((i, v));
            }
        }
        out.push((SensingModel { label, task: overrides, cost, region_cost }, place));
    }
    Ok(out.into_iter().map(|(s, _)| s).collect())
}
