//! `NAME=FILE`: a class named `NAME` whose mesh is read from `FILE` (the `--mesh`
//! arguments of `host-gen pack` and `firmware-sim eval`).
//!
//! ```
//! use host_gen::mesh::spec::MeshSpec;
//! let s: MeshSpec = "van=meshes/van.obj".parse().unwrap();
//! assert_eq!((s.name.as_str(), s.path.to_str()), ("van", Some("meshes/van.obj")));
//! assert_eq!(
//!     "van.obj".parse::<MeshSpec>().unwrap_err().to_string(),
//!     "--mesh van.obj: expected NAME=FILE"
//! );
//! ```

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

/// A class name and the mesh file it is read from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshSpec {
    /// Class name (non-empty).
    pub name: String,
    /// Mesh file (non-empty).
    pub path: PathBuf,
}

/// A `NAME=FILE` argument without `=`, or with an empty side.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshSpecError {
    /// The argument as given.
    pub spec: String,
}

impl fmt::Display for MeshSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "--mesh {}: expected NAME=FILE", self.spec)
    }
}

impl std::error::Error for MeshSpecError {}

/// Splits `NAME=FILE` at its first `=`; both parts must be non-empty.
pub fn parse(spec: &str) -> Result<MeshSpec, MeshSpecError> {
    spec.split_once('=')
        .filter(|(n, f)| !n.is_empty() && !f.is_empty())
        .map(|(name, file)| MeshSpec {
            name: name.to_string(),
            path: PathBuf::from(file),
        })
        .ok_or_else(|| MeshSpecError { spec: spec.to_string() })
}

impl FromStr for MeshSpec {
    type Err = MeshSpecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_sides_must_be_present() {
        assert_eq!(
            parse("a=b=c").unwrap(),
            MeshSpec {
                name: "a".into(),
                path: "b=c".into()
            }
        );
        for bad in ["", "=", "a=", "=b", "ab"] {
            assert_eq!(parse(bad).unwrap_err().spec, bad);
        }
    }
}
