//! `host-gen sal` (in progress).

/// Arguments of `host-gen sal`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> Result<(), String> {
    Err("host-gen sal: not built yet".into())
}
