//! Shared definitions of the tactile project, declared once and used by the orchestrator and,
//! through the `tactile-py` binding, by the Python worker.
//!
//! Dependencies run one way: `regions`/`objects` (catalogs) → `config` (sets of regions) →
//! `spec` (what one worker run gets) → `plan` (a TOML sweep, expanded into specs);
//! `protocol` and `results` describe what a worker says and writes back.
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod config;
pub mod design;
pub mod hash;
pub mod layout;
pub mod objects;
pub mod plan;
pub mod plandiff;
pub mod protocol;
pub mod regions;
pub mod results;
pub mod rng;
pub mod settings;
pub mod spec;
pub mod suggest;

pub use config::TactileConfig;
pub use objects::{ObjectKind, ObjectShape};
pub use plan::{Plan, PlanError, Regime};
pub use regions::{Finger, Latitude, Region};
pub use spec::RunSpec;
