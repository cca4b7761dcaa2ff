//! `host-gen pack` (in progress).

/// Arguments of `host-gen pack`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> Result<(), String> {
    Err("host-gen pack: not built yet".into())
}
