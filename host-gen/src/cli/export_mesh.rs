//! `host-gen export_mesh` (in progress).

/// Arguments of `host-gen export_mesh`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> Result<(), String> {
    Err("host-gen export_mesh: not built yet".into())
}
