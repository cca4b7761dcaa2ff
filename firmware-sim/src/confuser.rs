//! Confusers: vehicles that are not in the library, whose test images a pack
//! should reject as "unknown" (`firmware-sim eval --confuser`).
//!
//! An argument is one or more mesh SPECs separated by commas,
//! `NAME=FILE[,units=m|cm|mm|in][,up=z|y][,forward=x|y|z|-x|-y|-z][,scale=S]`
//! (`DESIGN.md` section 8): a comma-separated item whose key is one of `units`,
//! `up`, `forward`, `scale` belongs to the SPEC before it, any other `NAME=FILE`
//! starts the next. `scale` multiplies the normalised mesh about its footprint
//! centre (the target frame's origin), for files whose units are not real ones.

use host_gen::mesh::NormalizeOptions;
use host_gen::mesh::spec::{self, KEYS, MeshSpec};
use host_gen::source::TargetModel;

use crate::error::{Error, Result};

/// Parses the `--confuser` arguments (each a comma-separated list of SPECs) with
/// the one mesh SPEC parser ([`host_gen::mesh::spec::parse`]): the argument is cut
/// before every item that is not a `units`/`up`/`forward`/`scale` key.
///
/// ```
/// use firmware_sim::confuser::parse;
/// let s = parse(&["a=x.obj,up=y,forward=z,scale=1.7,b=y.stl".to_string()]).unwrap();
/// assert_eq!((s.len(), s[0].scale, s[1].name.as_str()), (2, Some(1.7), "b"));
/// assert!(parse(&["up=y".to_string()]).is_err());
/// ```
pub fn parse(args: &[String]) -> Result<Vec<MeshSpec>> {
    let mut out = Vec::new();
    for arg in args {
        let mut specs: Vec<String> = Vec::new();
        for item in arg.split(',').filter(|s| !s.is_empty()) {
            let is_key = item.split_once('=').is_some_and(|(k, _)| KEYS.contains(&k));
            match specs.last_mut() {
                Some(last) if is_key => {
                    last.push(',');
                    last.push_str(item);
                }
                None if is_key => {
                    return Err(Error::Usage(format!("--confuser {item}: a key before any NAME=FILE")));
                }
                _ => specs.push(item.to_string()),
            }
        }
        for s in specs {
            // Named as the option it came from (the parser says `--mesh SPEC`).
            let spec = spec::parse(&s).map_err(|e| {
                host_gen::Error::from(spec::MeshSpecError {
                    origin: format!("--confuser {s}"),
                    ..e
                })
            })?;
            out.push(spec);
        }
    }
    Ok(out)
}

/// Loads the confusers; a name that is also a library class is refused.
pub fn load(specs: &[MeshSpec], classes: &[String]) -> Result<Vec<TargetModel>> {
    let mut names: Vec<&str> = classes.iter().map(String::as_str).collect();
    specs
        .iter()
        .map(|s| {
            if names.contains(&s.name.as_str()) {
                return Err(Error::Usage(format!(
                    "--confuser {}: the name is already a library class or confuser",
                    s.name
                )));
            }
            names.push(&s.name);
            let (mesh, report) = s.load(&NormalizeOptions::default()).map_err(host_gen::Error::from)?;
            let e = mesh.extents();
            eprintln!(
                "confuser {}: {} ({} triangles), {:.2} x {:.2} x {:.2} m",
                s.name,
                s.path.display(),
                report.triangles_out,
                e.x,
                e.y,
                e.z
            );
            Ok(TargetModel::new(&s.name, &mesh))
        })
        .collect()
}
