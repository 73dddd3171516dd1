//! `wbc-eval`: the paper's evaluation protocol (Portela et al., ICRA 2025, Table I) for a trained
//! policy and the model-based baselines, with its reports.
//!
//! - [`protocol`]: payload masses, terrain set-ups, the evaluation config (randomization, noise
//!   and curriculum off, added end-effector mass on), and the loop over controller × mass ×
//!   terrain on one fixed command set (`sim_core::eval::command_set`).
//! - [`controller`]: the trained policy as a `sim_core::eval::Controller` (one batched forward
//!   per control step).
//! - [`report`]: `results.json`, `results.md` (the Table-I-like table) and `commands.csv`.
//! - [`geometry`]: the commands binned by where each target lay (height above the ground,
//!   radius from the trunk), for `results.md` and `results.json`.
//! - [`plots`]: the PNG figures (plotters, bitmap backend, text through a TTF file read at run
//!   time).
//! - [`curves`]: training scalars from `metrics.csv` or TensorBoard event files.
//! - [`record`]: `episodes.html`, a self-contained episode viewer.
//! - [`progress`]: the progress line on stderr.
//! - [`compare`]: `--compare`, one table of earlier evaluations of several policies.
//! - [`cli`]: the command line (`learner/src/bin/wbc_eval.rs` only parses and calls it).

pub mod cli;
pub mod compare;
pub mod controller;
pub mod curves;
pub mod geometry;
pub mod plots;
pub mod progress;
pub mod protocol;
pub mod record;
pub mod report;

pub use controller::PolicyController;
pub use protocol::{ControllerKind, EvalRun, MassSpec, Setup};
