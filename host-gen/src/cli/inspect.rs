//! `host-gen inspect` (in progress).

/// Arguments of `host-gen inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> Result<(), String> {
    Err("host-gen inspect: not built yet".into())
}
