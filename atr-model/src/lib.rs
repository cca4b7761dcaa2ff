//! # atr-model
//!
//! The host half of salatr's ATR: everything that builds or checks what
//! [`atr_core`] flies with, in `std` and `f64`.
//!
//! - [`train`]: QMSE means and MPM penalty tables from training images, aligned
//!   and quantized by atr-core's own fixed-point code (or by the float reference);
//! - [`pack_write`]: rounds trained templates into the pack's Q formats and writes
//!   the bytes `atr-core/PACK_FORMAT.md` specifies (the offsets of
//!   [`atr_core::pack::field`]);
//! - [`mod@reference`]: the whole pipeline in float64, to bound what the integer
//!   arithmetic costs;
//! - [`calibrate`]: rejection thresholds from held-apart looks' own-class scores
//!   at an acceptance target;
//! - [`templates`]: the trained templates and their configuration, shared by the
//!   three above;
//! - [`units`]: degrees and decibels into the core's integer formats;
//! - [`golden`]: the `tests/golden/` case format (read, write, replay), shared by the
//!   golden test and `firmware-sim classify --emit-golden`;
//! - [`pack_file`]: a pack file read no further than the length its preamble
//!   declares, shared by host-gen and firmware-sim.
//!
//! Module dependencies form a DAG: `templates` and `units` depend on no other
//! module; `reference` on `templates`; `train` on `templates`, `units` and
//! `reference`; `pack_write` on `templates` and `units`; `golden` and `pack_file` on
//! none (atr-core only); `calibrate` on `pack_write` (it reads a written pack through atr-core).

pub mod calibrate;
pub mod golden;
pub mod pack_file;
pub mod pack_write;
pub mod reference;
pub mod templates;
pub mod train;
pub mod units;

pub use pack_write::{PackMeta, WriteError, WriteReport, write_pack};
pub use templates::{Templates, TrainConfig};
pub use train::{FrontEnd, TrainError, Trainer};
pub use units::{PoseDegrees, floor_ratio_q32};
