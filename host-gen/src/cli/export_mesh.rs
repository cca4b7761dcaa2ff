//! `host-gen export-mesh --target NAME --out F.obj`: writes a built-in target (or any
//! mesh file, normalised into the target frame) as OBJ with one `g` per group.

use std::path::PathBuf;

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
pub fn run(args: &Args) -> Result<(), String> {
    let is_obj = args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj"));
    if !is_obj {
        return Err(format!("{}: --out must name an .obj file", args.out.display()));
    }
    let mesh = args.source.load()?;
    let text = crate::mesh::obj::to_obj_string(&mesh);
    crate::fsutil::write_atomic(&args.out, text.as_bytes())?;
    eprintln!(
        "wrote {} ({} triangles, {} groups)",
        args.out.display(),
        mesh.triangles.len(),
        mesh.groups.len()
    );
    Ok(())
}
