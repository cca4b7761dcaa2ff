//! `host-gen`: CAD meshes to IG images, simulated SAL/SAR images and template packs.

use clap::{Parser, Subcommand};
use host_gen::cli;

#[derive(Parser, Debug)]
#[command(
    name = "host-gen",
    version,
    about = "CAD meshes to IG images, SAL/SAR images and ATR template packs"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

// `allow_negative_numbers`: a negative value (`--el -5`, `--bin -10`) reaches the
// option's own check and its message, not clap's "unexpected argument '-5'".
#[derive(Subcommand, Debug)]
enum Cmd {
    /// List the built-in targets: name, size, triangles.
    Targets(cli::targets::Args),
    /// Write a built-in target as OBJ.
    ExportMesh(cli::export_mesh::Args),
    /// Form an IG image (one ray per cell, cos(gamma) per hit).
    #[command(allow_negative_numbers = true)]
    Ig(cli::ig::Args),
    /// Simulate a SAL (or SAR) image.
    #[command(allow_negative_numbers = true)]
    Sal(cli::sal::Args),
    /// Build a template pack.
    #[command(allow_negative_numbers = true)]
    Pack(cli::pack::Args),
    /// Print a template pack's header.
    Inspect(cli::inspect::Args),
    /// Draw .npy images as one PNG: upscaled, labelled, with a colour bar.
    #[command(allow_negative_numbers = true)]
    Show(cli::show::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.cmd {
        Cmd::Targets(a) => cli::targets::run(a),
        Cmd::ExportMesh(a) => cli::export_mesh::run(a),
        Cmd::Ig(a) => cli::ig::run(a),
        Cmd::Sal(a) => cli::sal::run(a),
        Cmd::Pack(a) => cli::pack::run(a),
        Cmd::Inspect(a) => cli::inspect::run(a),
        Cmd::Show(a) => cli::show::run(a),
    };
    if let Err(e) = result {
        // A reader that closed the pipe (`| head -1`) wanted no more: no message, but
        // not success either (128 + SIGPIPE, as a process killed by it).
        if e.is_broken_pipe() {
            std::process::exit(141);
        }
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
