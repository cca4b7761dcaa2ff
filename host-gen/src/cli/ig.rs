//! `host-gen ig` (in progress).

/// Arguments of `host-gen ig`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> Result<(), String> {
    Err("host-gen ig: not built yet".into())
}
