//! firmware-sim: atr-core run on the host exactly as the sensor runs it, fed
//! simulated SAL images, and the study's experiments reproduced as reports.
//!
//! Layers, each using only the ones below it:
//!
//! - [`cli`]: clap arguments and the glue to the library (`main` prints the one
//!   [`Error`] line);
//! - [`studies`]: one module per experiment (baseline, speckle, qpe, correlation,
//!   prediction, cad_templates, timing, anova, demo), each owning its plan, its
//!   records, its figures and its report section, behind the [`studies::Study`]
//!   trait and the [`studies::STUDIES`] registry;
//! - [`report`]: the eval report every eval-style study shares (summaries,
//!   confusion matrices, F1 plots, the ANOVA section);
//! - [`plan`] and [`eval`]: eval plans (sources, packs trained on the fly, test
//!   sets, cells with typed [`factors`]) and the study's protocol as a job with a
//!   typed spec and record;
//! - [`job`] and [`record`]: units, shards (`--shard i/N`), `merge`, `job.json`, and
//!   typed CSV records whose header is their field names;
//! - [`plot`] and [`stats`] (with [`stats::anova`]): plotting and statistics, which
//!   know nothing of studies;
//! - [`confuser`]: `--confuser` mesh SPECs (vehicles outside the library);
//! - [`error`]: the [`Error`] enum every layer returns.

pub mod cli;
pub mod confuser;
pub mod error;
pub mod eval;
pub mod factors;
pub mod job;
pub mod plan;
pub mod plot;
pub mod record;
pub mod report;
pub mod stats;
pub mod studies;

pub use error::{Error, Result};
