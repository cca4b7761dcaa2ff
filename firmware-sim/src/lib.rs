//! firmware-sim: atr-core run on the host exactly as the sensor runs it, fed
//! simulated SAL images, and the study's experiments reproduced as reports.
//!
//! - [`eval`]: the study's protocol as a [`job::Job`] (test images, pose error,
//!   seeded runs, classification through atr-core);
//! - [`job`]: units, shards (`--shard i/N`) and `merge`;
//! - [`studies`], [`correlation`], [`timing`], [`domains`]: the experiments;
//! - [`report`], [`figures`], [`plot`], [`stats`], [`anova`]: what they write.

pub mod anova;
pub mod cli;
pub mod correlation;
pub mod domains;
pub mod eval;
pub mod figures;
pub mod job;
pub mod plot;
pub mod report;
pub mod stats;
pub mod studies;
pub mod timing;
