//! The analysis of tactile sweeps: per-run scores and convergence speed from `metrics.jsonl`,
//! region importance the study's way and with an additive model and bootstrap intervals, and
//! the report (tables, heat maps, learning curves, one HTML page and a JSON of every number).
//!
//! Dependencies run one way: `curve` and `stats` (numbers) → `importance` (estimators) →
//! `sweep` and `scores_csv` (inputs) → `report` (its model, the analysis that fills it, and the
//! writing that renders it, with `plots` for the SVG figures, rendered to PNG by resvg); `power`
//! (detectable effects from a pilot store) scores a pilot through the report's analysis.
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod adaptive;
pub mod claims;
pub mod curve;
pub mod importance;
pub mod inference;
pub mod model;
pub mod power;
pub mod simulate;
pub mod stats;

pub use curve::ScoreKind;
pub use importance::{ImportanceOptions, Observation, importance, study_estimator};
pub mod plots;
pub mod report;
pub mod scores_csv;
pub mod sweep;

pub use report::{Report, ReportOptions, analyze};
