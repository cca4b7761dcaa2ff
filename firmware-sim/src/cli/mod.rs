//! The `firmware-sim` command line (`DESIGN.md` section 8). Human text goes to
//! stderr; `--json` prints one JSON object on stdout.

pub mod classify;
pub mod demo;
pub mod eval;
pub mod merge;
pub mod study;

use host_gen::mesh::spec::MeshSpec;
use host_gen::source::TargetModel;

/// Loads the classes `names` as built-in targets, or from `--mesh NAME=FILE` where
/// given (meshes in metres, z up, x forward unless the file says otherwise).
pub fn load_targets(names: &[String], meshes: &[String]) -> Result<Vec<TargetModel>, String> {
    let mut files = std::collections::BTreeMap::new();
    for m in meshes {
        let spec: MeshSpec = m
            .parse()
            .map_err(|e: host_gen::mesh::spec::MeshSpecError| e.to_string())?;
        files.insert(spec.name, spec.path);
    }
    names
        .iter()
        .map(|n| {
            let mesh = match files.get(n) {
                Some(f) => {
                    host_gen::mesh::load_file(f, &host_gen::mesh::NormalizeOptions::default())
                        .map_err(|e| e.to_string())?
                        .0
                }
                None => host_gen::targets::builtin(n)
                    .map_err(|e| format!("{e} (give --mesh {n}=FILE for a class that is not built in)"))?,
            };
            Ok(TargetModel::new(n, &mesh))
        })
        .collect()
}

/// The built-in targets in the study's class order.
pub fn builtin_targets() -> Result<Vec<TargetModel>, String> {
    let names: Vec<String> = host_gen::targets::builtin_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    load_targets(&names, &[])
}
