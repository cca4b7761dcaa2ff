//! `host-gen export-mesh --target NAME --out F.obj`: writes a built-in target (or any
//! mesh file, normalised into the target frame) as OBJ with one `g` per group.

use std::path::PathBuf;

use super::CliError;
use super::error::check_extension;
use super::mesh_source::MeshSource;

/// Arguments of `host-gen export-mesh`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to export.
    #[command(flatten)]
    pub source: MeshSource,
    /// Output OBJ file (written atomically).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    check_extension("--out", &args.out, ".obj", true)?;
    let mesh = args.source.load()?;
    let text = crate::mesh::obj::to_obj_string(&mesh);
    crate::io::atomic::write_atomic(&args.out, text.as_bytes())?;
    eprintln!(
        "wrote {} ({} triangles, {} groups)",
        args.out.display(),
        mesh.triangles.len(),
        mesh.groups.len()
    );
    Ok(())
}
