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
//! Q formats and rounding, in one place:
//!
//! | quantity | format | rounding |
//! | --- | --- | --- |
//! | input pixels | `u16` linear amplitude | - |
//! | pose | `u32` millidegrees, wrapped to `[0, 360000)` | host rounds half away from zero |
//! | sin, cos | Q1.30 `i32`, quarter-wave table, 0.25 deg steps | linear interpolation, round half up |
//! | alignment coordinates | Q33.30 `i64` | half away from zero to a pixel index |
//! | quantization floor | U32.32 `u64` (`10^(-tau/20)`) | host rounds down |
//! | quantization thresholds | `u32` pixel values | exact ceiling of the rational boundary |
//! | QMSE means | U5.11 `u16` (header `qmse_frac_bits`) | host rounds to nearest |
//! | QMSE score | `i64`, units `2^-22` (sum of squared level differences) | exact |
//! | MPM penalties | Q(15-f).f `i16`, `f` = header `mpm_frac_bits` | host rounds half away from zero, saturates (counted) |
//! | MPM score | `i64`, units `2^-f` | exact |
//!
//! The host half (the template trainer, the pack writer and the float64 reference
//! pipeline) is the separate `std` crate `atr-model`; this crate has no `std`
//! feature and never links `std` outside its own unit tests.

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
pub mod qmse;
pub mod quantize;
pub mod shift;
pub mod trig;
mod trig_table;

pub use classify::{Algorithm, ClassScore, ClassifyError, Decision, MAX_SHIFT, Options, Scratch, classify};
pub use pack::{FORMAT_VERSION, Header, MAX_CLASSES, Pack, PackError, PackView};
pub use pose::Pose;
pub use shift::Shift;
