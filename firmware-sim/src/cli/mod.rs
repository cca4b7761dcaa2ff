//! The `firmware-sim` command line (`DESIGN.md` section 8): clap arguments and the
//! thin glue from them to the library. Human text goes to stderr; `--json` prints
//! one JSON object on stdout. Every command returns [`crate::Error`]; `main` prints it.

pub mod classify;
pub mod demo;
pub mod eval;
pub mod merge;
pub mod study;
