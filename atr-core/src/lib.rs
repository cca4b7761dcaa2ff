//! # atr-core
//!
//! The onboard half of salatr: a template-matching automatic target recognizer
//! (QMSE and MPM, the study's Section 4.1) for synthetic-aperture ladar images, in
//! integer / fixed-point arithmetic, `#![no_std]`, with no allocation and no
//! panics.
//!
//! Per image: [`align`] by the estimated pose (nearest neighbour, fixed-point
//! trigonometry), [`quantize`] into nQ levels, pick the pose bin, score every class
//! of the bin with [`qmse`] or [`mpm`] (optionally over registration shifts), and
//! declare the lowest score. The templates arrive as a pack of borrowed bytes that
//! [`Pack::from_bytes`] validates once; the working memory is a caller-owned
//! [`Scratch`] sized by a const generic.
//!
//! The host half (the template trainer, the pack writer and the float64 reference
//! pipeline) is the separate `std` crate `atr-model`; this crate has no `std`
//! feature and never links `std` outside its own unit tests.
//!
//! The sections below are `atr-core/USAGE.md` (its example runs as a doctest) and
//! `atr-core/Q_FORMATS.md` (the Q formats and rounding of every quantity); the
//! top-level README links to both instead of repeating them.
#![doc = ""]
#![doc = include_str!("../USAGE.md")]
#![doc = ""]
#![doc = include_str!("../Q_FORMATS.md")]
#![cfg_attr(not(test), no_std)]
#![cfg_attr(
    not(test),
    deny(
        clippy::indexing_slicing,
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::arithmetic_side_effects
    )
)]

pub mod align;
pub mod classify;
pub mod mpm;
pub mod pack;
pub mod pose;
pub mod pose_estimate;
pub mod qmse;
pub mod quantize;
pub mod shift;
pub mod trig;
mod trig_table;

pub use classify::{Algorithm, ClassScore, ClassifyError, Decision, MAX_SHIFT, Options, Scratch, classify};
pub use pack::{FORMAT_VERSION, Header, MAX_CLASSES, Pack, PackError, PackView};
pub use pose::Pose;
pub use pose_estimate::{AutoDecision, AutoOptions, Axis, classify_auto, estimate_axis};
pub use shift::Shift;
