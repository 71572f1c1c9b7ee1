//! The report of a sweep, in three layers that depend one way:
//!
//! 1. [`findings`]: the model, every number as serialisable types (what `report.json` holds);
//! 2. the analysis that fills it from the experiments: [`analyse`] (per run, configuration and
//!    region), [`headline`] (the answer of each experiment in a few lines) and [`regimes`] (touch
//!    across observation regimes) and [`sensing`] (sensing models compared);
//! 3. the writing that renders it: [`table`] (Markdown, CSV, LaTeX and HTML tables), [`page`] (the
//!    HTML page's pieces) and [`write`](mod@write) (every file of the report).
//!
//! The model imports neither the analysis nor the writing, and the analysis does not import the
//! writing. The names used across the crate and by the CLI are re-exported here.

pub mod analyse;
pub mod findings;
pub mod headline;
pub mod page;
pub mod regimes;
pub mod sensing;
pub mod table;
pub mod write;

pub use analyse::{STUDY_MIN_CONFIGS, analyze, heat_regions, options_from_json, pictures_supported};
pub use findings::{
    ConfigSummary, CurveSummary, ExperimentReport, ExtraImage, Headline, MissingRun, Progress, Report, ReportOptions,
    SeedScore, SensingComparison, ShortCurve, SweepInteraction, Table, TouchAcrossRegimes, TouchEffect,
};
pub use write::{MANIFEST, OUTPUT_PREFIXES, clean, interaction_sentence, previous_outputs, refuse_clash, write};
