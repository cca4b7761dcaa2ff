//! `host-gen targets` (in progress).

/// Arguments of `host-gen targets`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> Result<(), String> {
    Err("host-gen targets: not built yet".into())
}
