//! `--target NAME | --mesh F [--units U] [--up A] [--forward A]`: where a command's
//! mesh comes from. Shared by ig, sal and pack through `#[command(flatten)]`.

use std::path::PathBuf;

use super::CliError;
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
/// let cli = Cli::parse_from(["x", "--mesh", "car.obj", "--up", "y", "--forward", "-z"]);
/// assert_eq!(cli.src.mesh.as_deref(), Some(std::path::Path::new("car.obj")));
/// ```
#[derive(clap::Args, Debug, Clone)]
pub struct MeshSource {
    /// Built-in target (`host-gen targets` lists them).
    #[arg(long, value_name = "NAME", conflicts_with = "mesh", required_unless_present = "mesh")]
    pub target: Option<String>,
    /// Mesh file: .obj, .stl (binary or ASCII) or .facet.
    #[arg(long, value_name = "FILE")]
    pub mesh: Option<PathBuf>,
    /// Units of the mesh file's coordinates (a facet title naming its units wins).
    #[arg(long, value_enum, default_value_t = Units::M)]
    pub units: Units,
    /// Which file axis points up.
    #[arg(long, value_enum, default_value_t = UpAxis::Z)]
    pub up: UpAxis,
    /// Which file axis points to the nose.
    #[arg(long, value_enum, default_value_t = Forward::X, allow_hyphen_values = true)]
    pub forward: Forward,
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
            mesh: Some(path.into()),
            units: opts.units,
            up: opts.up,
            forward: opts.forward,
        }
    }

    /// The units and axes as normalisation options.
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
            (None, Some(p)) => p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            (None, None) => String::new(),
        }
    }

    /// The name errors and reports use: the mesh file's path, or the target name.
    pub fn display_name(&self) -> String {
        match &self.mesh {
            Some(path) => path.display().to_string(),
            None => self.label(),
        }
    }

    /// Loads the mesh in the target frame without printing anything.
    pub fn load_quiet(&self) -> Result<(Mesh, Option<NormalizeReport>), CliError> {
        match (&self.target, &self.mesh) {
            (Some(name), None) => Ok((crate::targets::builtin(name)?, None)),
            (None, Some(path)) => {
                let (m, r) = crate::mesh::load_file(path, &self.options())?;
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
            Some(r) => eprintln!("{r}"),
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
