//! `--target NAME | --mesh SPEC [--units U] [--up A] [--forward A]`: where a command's
//! mesh comes from. Shared by ig, sal and export-mesh through `#[command(flatten)]`;
//! [`ClassMeshes`] is the many-class form of pack, eval and study. A SPEC
//! ([`crate::mesh::spec`]) is `[NAME=]FILE[,units=..][,up=..][,forward=..][,scale=S]`;
//! its keys win over the flags, which are the defaults.

use std::path::PathBuf;

use super::CliError;
use crate::mesh::spec::{self, MeshSpec};
use crate::mesh::{Forward, Mesh, NormalizeOptions, NormalizeReport, Units, UpAxis};

/// A built-in target or a mesh file with its units and axes.
///
/// ```
/// use clap::Parser;
/// #[derive(Parser)]
/// struct Cli {
///     #[command(flatten)]
///     src: host_gen::cli::mesh_source::MeshSource,
/// }
/// let cli = Cli::parse_from(["x", "--mesh", "car.obj,up=y", "--forward", "-z"]);
/// assert_eq!(cli.src.mesh.as_deref(), Some("car.obj,up=y"));
/// ```
#[derive(clap::Args, Debug, Clone)]
pub struct MeshSource {
    /// Built-in target (`host-gen targets` lists them).
    #[arg(long, value_name = "NAME", conflicts_with = "mesh", required_unless_present = "mesh")]
    pub target: Option<String>,
    /// Mesh file (.obj, .stl binary or ASCII, .facet) as a SPEC:
    /// `[NAME=]FILE[,units=U][,up=A][,forward=A][,scale=S]` (its keys win over the flags).
    #[arg(long, value_name = "SPEC")]
    pub mesh: Option<String>,
    /// Units of the mesh file's coordinates, unless its SPEC says (a facet title naming
    /// its units wins).
    #[arg(long, value_enum, default_value_t = Units::M)]
    pub units: Units,
    /// Which file axis points up, unless the SPEC says.
    #[arg(long, value_enum, default_value_t = UpAxis::Z)]
    pub up: UpAxis,
    /// Which file axis points to the nose, unless the SPEC says.
    #[arg(long, value_enum, default_value_t = Forward::X, allow_hyphen_values = true)]
    pub forward: Forward,
}

/// The classes of `host-gen pack`, `firmware-sim eval` and `firmware-sim study`
/// given as meshes: `--mesh SPEC ..` and `--classes F.toml ..` (in that order), with
/// `--units`, `--up` and `--forward` as the defaults for what a SPEC or manifest
/// table does not say.
///
/// ```
/// use clap::Parser;
/// #[derive(Parser)]
/// struct Cli {
///     #[command(flatten)]
///     classes: host_gen::cli::mesh_source::ClassMeshes,
/// }
/// let cli = Cli::parse_from(["x", "--mesh", "van=v.obj,forward=z", "--up", "y"]);
/// let specs = cli.classes.specs().unwrap();
/// let o = specs[0].options(&cli.classes.defaults());
/// assert_eq!((o.up.name(), o.forward.name()), ("y", "z"));
/// ```
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ClassMeshes {
    /// A class from a mesh file: `NAME=FILE[,units=U][,up=A][,forward=A][,scale=S]`
    /// (keys left out take --units/--up/--forward); repeat for more classes.
    #[arg(long, value_name = "SPEC")]
    pub mesh: Vec<String>,
    /// A class manifest: one TOML table per class, `[NAME]` with `file` and any of
    /// units, up, forward, scale (a relative file is relative to the manifest).
    #[arg(long, value_name = "F.toml")]
    pub classes: Vec<PathBuf>,
    /// Units of the mesh files, where a SPEC or manifest does not say.
    #[arg(long, value_enum, default_value_t = Units::M)]
    pub units: Units,
    /// Which file axis points up, where a SPEC or manifest does not say.
    #[arg(long, value_enum, default_value_t = UpAxis::Z)]
    pub up: UpAxis,
    /// Which file axis points to the nose, where a SPEC or manifest does not say.
    #[arg(long, value_enum, default_value_t = Forward::X, allow_hyphen_values = true)]
    pub forward: Forward,
}

impl ClassMeshes {
    /// The flags as the defaults of every SPEC.
    pub fn defaults(&self) -> NormalizeOptions {
        NormalizeOptions {
            units: self.units,
            up: self.up,
            forward: self.forward,
        }
    }

    /// The SPECs, then the manifests' classes.
    pub fn specs(&self) -> Result<Vec<MeshSpec>, spec::MeshSpecError> {
        spec::collect(&self.mesh, &self.classes)
    }

    /// Whether no mesh class was given.
    pub fn is_empty(&self) -> bool {
        self.mesh.is_empty() && self.classes.is_empty()
    }
}

/// Loads the class `spec` (its keys, else `defaults`), prints its normalisation
/// report and any orientation warning, and returns the mesh with its provenance
/// record (the file's SHA-256, the units and axes used, the scale).
pub fn load_class(
    spec: &MeshSpec,
    defaults: &NormalizeOptions,
) -> Result<(Mesh, crate::provenance::ClassRecord), crate::Error> {
    let (mesh, report) = spec.load(defaults)?;
    print_report(&report);
    let record = crate::provenance::ClassRecord::from_spec(spec, &report)?;
    Ok((mesh, record))
}

/// Prints a mesh's normalisation report and, when it looks mis-oriented, the warning
/// that says which key would fix it, to stderr.
pub fn print_report(report: &NormalizeReport) {
    eprintln!("{report}");
    if let Some(w) = report.size_warning() {
        eprintln!("warning: {w}");
    }
    if let Some(w) = report.orientation_warning() {
        eprintln!("warning: {w}");
    }
}

impl MeshSource {
    /// A source for a built-in target.
    pub fn builtin(name: &str) -> Self {
        MeshSource {
            target: Some(name.to_string()),
            mesh: None,
            units: Units::M,
            up: UpAxis::Z,
            forward: Forward::X,
        }
    }

    /// A source for a mesh file with the given units and axes.
    pub fn file(path: impl Into<PathBuf>, opts: NormalizeOptions) -> Self {
        MeshSource {
            target: None,
            mesh: Some(path.into().display().to_string()),
            units: opts.units,
            up: opts.up,
            forward: opts.forward,
        }
    }

    /// The `--mesh` SPEC, parsed (`None` for a built-in target).
    pub fn spec(&self) -> Result<Option<MeshSpec>, CliError> {
        Ok(self.mesh.as_deref().map(spec::parse_file).transpose()?)
    }

    /// The flags' units and axes as normalisation options (the SPEC's defaults).
    pub fn options(&self) -> NormalizeOptions {
        NormalizeOptions {
            units: self.units,
            up: self.up,
            forward: self.forward,
        }
    }

    /// A short name: the target name or the file's stem.
    pub fn label(&self) -> String {
        match (&self.target, &self.mesh) {
            (Some(t), _) => t.clone(),
            (None, Some(p)) => match spec::parse_file(p) {
                Ok(s) => s.name,
                Err(_) => p.clone(),
            },
            (None, None) => String::new(),
        }
    }

    /// The name errors and reports use: the mesh file's path, or the target name.
    pub fn display_name(&self) -> String {
        match (&self.mesh, self.spec()) {
            (Some(_), Ok(Some(s))) => s.path.display().to_string(),
            (Some(m), _) => m.clone(),
            (None, _) => self.label(),
        }
    }

    /// Loads the mesh in the target frame without printing anything.
    pub fn load_quiet(&self) -> Result<(Mesh, Option<NormalizeReport>), CliError> {
        match (&self.target, &self.mesh) {
            (Some(name), None) => Ok((crate::targets::builtin(name)?, None)),
            (None, Some(arg)) => {
                let (m, r) = spec::parse_file(arg)?.load(&self.options())?;
                Ok((m, Some(r)))
            }
            (Some(_), Some(_)) => Err(CliError::BothMeshSources),
            (None, None) => Err(CliError::NoMeshSource),
        }
    }

    /// Loads the mesh in the target frame and prints the normalisation report (or, for
    /// a built-in target, its size) to stderr.
    pub fn load(&self) -> Result<Mesh, CliError> {
        let (mesh, report) = self.load_quiet()?;
        match report {
            Some(r) => print_report(&r),
            None => {
                let e = mesh.extents();
                eprintln!(
                    "target {}: built-in, {} triangles, {:.3} x {:.3} x {:.3} m (L x W x H)",
                    mesh.name,
                    mesh.triangles.len(),
                    e.x,
                    e.y,
                    e.z
                );
            }
        }
        Ok(mesh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        src: MeshSource,
    }

    fn parse(args: &[&str]) -> Result<MeshSource, clap::Error> {
        let mut all = vec!["x"];
        all.extend_from_slice(args);
        Cli::try_parse_from(all).map(|c| c.src)
    }

    #[test]
    fn flags_parse_with_defaults_and_negative_axes() {
        let s = parse(&["--target", "camry"]).unwrap();
        assert_eq!(s.options(), NormalizeOptions::default());
        assert_eq!(s.label(), "camry");
        let s = parse(&["--mesh", "a/car.obj", "--units", "cm", "--up", "y", "--forward", "-x"]).unwrap();
        assert_eq!((s.units, s.up, s.forward), (Units::Cm, UpAxis::Y, Forward::NegX));
        assert_eq!(s.label(), "car");
        let s = parse(&["--mesh", "car.obj", "--forward=-z"]).unwrap();
        assert_eq!(s.forward, Forward::NegZ);
    }

    #[test]
    fn exactly_one_source() {
        assert!(parse(&[]).is_err());
        assert!(parse(&["--target", "camry", "--mesh", "car.obj"]).is_err());
        assert!(parse(&["--mesh", "car.obj", "--units", "furlong"]).is_err());
    }

    #[test]
    fn load_reports_errors_in_one_line() {
        let e = MeshSource::builtin("corolla").load().unwrap_err().to_string();
        assert!(
            e.contains("corolla") && e.contains("avalon") && !e.contains('\n'),
            "{e}"
        );
        let e = MeshSource::file("/nonexistent/car.obj", NormalizeOptions::default())
            .load()
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/car.obj") && !e.contains('\n'), "{e}");
        let m = MeshSource::builtin("sentra").load().unwrap();
        assert_eq!(m.name, "sentra");
    }
}
