//! Confusers: vehicles that are not in the library, whose test images a pack
//! should reject as "unknown" (`firmware-sim eval --confuser`).
//!
//! An argument is one or more mesh SPECs separated by commas,
//! `NAME=FILE[,units=m|cm|mm|in][,up=z|y][,forward=x|y|z|-x|-y|-z][,scale=S]`
//! (`DESIGN.md` section 8): a comma-separated item whose key is one of `units`,
//! `up`, `forward`, `scale` belongs to the SPEC before it, any other `NAME=FILE`
//! starts the next. `scale` multiplies the normalised mesh about its footprint
//! centre (the target frame's origin), for files whose units are not real ones.

use std::path::PathBuf;

use clap::ValueEnum;
use host_gen::mesh::spec::MeshSpec;
use host_gen::mesh::{Forward, NormalizeOptions, Units, UpAxis};
use host_gen::source::TargetModel;

use crate::error::{Error, Result};

/// One confuser mesh and how to read it.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfuserSpec {
    /// Name in reports.
    pub name: String,
    /// Mesh file.
    pub path: PathBuf,
    /// Units, up and forward axes.
    pub opts: NormalizeOptions,
    /// Scale applied after normalisation.
    pub scale: f64,
}

const KEYS: [&str; 4] = ["units", "up", "forward", "scale"];

/// Parses the `--confuser` arguments (each a comma-separated list of SPECs).
///
/// ```
/// use firmware_sim::confuser::parse;
/// let s = parse(&["a=x.obj,up=y,forward=z,scale=1.7,b=y.stl".to_string()]).unwrap();
/// assert_eq!((s.len(), s[0].scale, s[1].name.as_str()), (2, 1.7, "b"));
/// assert!(parse(&["up=y".to_string()]).is_err());
/// ```
pub fn parse(args: &[String]) -> Result<Vec<ConfuserSpec>> {
    let mut out: Vec<ConfuserSpec> = Vec::new();
    let bad = |item: &str, what: &str| Error::Usage(format!("--confuser {item}: {what}"));
    for arg in args {
        for item in arg.split(',').filter(|s| !s.is_empty()) {
            let key = item.split_once('=').map(|(k, _)| k);
            match (key, out.last_mut()) {
                (Some(k), last) if KEYS.contains(&k) => {
                    let last = last.ok_or_else(|| bad(item, "a key before any NAME=FILE"))?;
                    let v = &item[k.len() + 1..];
                    match k {
                        "units" => last.opts.units = Units::from_str(v, true).map_err(|e| bad(item, &e))?,
                        "up" => last.opts.up = UpAxis::from_str(v, true).map_err(|e| bad(item, &e))?,
                        "forward" => last.opts.forward = Forward::from_str(v, true).map_err(|e| bad(item, &e))?,
                        _ => {
                            last.scale = v
                                .parse::<f64>()
                                .ok()
                                .filter(|s| s.is_finite() && *s > 0.0)
                                .ok_or_else(|| bad(item, "expected a scale > 0"))?
                        }
                    }
                }
                _ => {
                    let spec: MeshSpec = item.parse().map_err(host_gen::Error::from)?;
                    out.push(ConfuserSpec {
                        name: spec.name,
                        path: spec.path,
                        opts: NormalizeOptions::default(),
                        scale: 1.0,
                    });
                }
            }
        }
    }
    Ok(out)
}

/// Loads the confusers; a name that is also a library class is refused.
pub fn load(specs: &[ConfuserSpec], classes: &[String]) -> Result<Vec<TargetModel>> {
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
            let (mut mesh, report) = host_gen::mesh::load_file(&s.path, &s.opts)?;
            for v in &mut mesh.vertices {
                *v *= s.scale;
            }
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
