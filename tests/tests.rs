//! Integration tests of the `tactile` binary. Each module is one area:
//!
//! - `plan_check`: broken plans give located errors; good plans expand as documented.
//! - `sweep_faults`: the local runner against a fake worker that crashes, hangs, talks nonsense
//!   or is interrupted; `kill -9` of the orchestrator; the store lock; a changed plan; an
//!   orchestrator that sleeps while it waits.
//! - `sweep_real`: a tiny sweep with the real Python worker (MuJoCo and PPO).
//! - `sweep_slurm`: the Slurm backend against a real single-node Slurm started by the test.
//! - `store_recovery`: a lost or unreadable index rebuilt from the run folders, torn results and
//!   checkpoints, a full disk, `tactile status --verify`.
//! - `report`: designs, region importance and the report of a sweep.
//! - `view`: recorded episodes turned into Rerun recordings.
//! - `bench`: `tactile bench --json` has every figure its documentation lists.
//! - `adaptive_search`: an adaptive design's rounds chosen, run, kept and resumed.
//! - `gpu_share`: the local backend's GPUs handed to workers (`sweep.runs_per_gpu`).
//! - `gpu_kit`: the offline kit for a GPU node built, split, installed and refused when damaged.

mod util;

mod adaptive_search;
mod bench;
mod gpu_kit;
mod gpu_share;
mod plan_check;
mod report;
mod store_recovery;
mod sweep_faults;
mod sweep_real;
mod sweep_slurm;
mod view;
