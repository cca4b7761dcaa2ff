//! The `host-gen` command line (`DESIGN.md` section 8). One module per subcommand;
//! `main.rs` only dispatches and prints a [`CliError`] as one line. Human text goes
//! to stderr, `--json` to stdout.

pub mod error;
pub mod export_mesh;
pub mod ig;
pub mod inspect;
pub mod mesh_source;
pub mod pack;
pub mod sal;
pub mod show;
pub mod targets;

pub use error::CliError;
