//! The `host-gen` command line (`DESIGN.md` section 8). One module per subcommand;
//! `main.rs` only dispatches. Human text goes to stderr, `--json` to stdout.

pub mod export_mesh;
pub mod ig;
pub mod inspect;
pub mod mesh_source;
pub mod pack;
pub mod sal;
pub mod targets;
