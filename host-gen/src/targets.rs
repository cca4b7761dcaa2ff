//! Built-in procedural vehicles (being built: none available yet).

use crate::mesh::{Mesh, MeshError};

/// Names of the built-in targets.
pub fn builtin_names() -> &'static [&'static str] {
    &["avalon", "sentra", "camry", "tacoma", "mpv"]
}

/// The built-in target `name`, normalised into the target frame.
pub fn builtin(name: &str) -> Result<Mesh, MeshError> {
    Err(MeshError::UnknownTarget {
        name: name.to_string(),
        valid: builtin_names().iter().map(|s| s.to_string()).collect(),
    })
}
