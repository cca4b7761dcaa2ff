//! [`MeshError`]: everything that can go wrong loading or normalising a mesh.
//!
//! Every variant carries the file (or built-in target name) it is about, and where the
//! format has lines, the line, so that its `Display` is the one line a user sees.

use std::fmt;

use glam::DVec3;

/// A mesh could not be loaded, validated or normalised.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum MeshError {
    /// The file could not be read.
    Io {
        /// File name.
        file: String,
        /// The operating system's message.
        message: String,
    },
    /// The extension and the content match none of the supported formats.
    UnknownFormat {
        /// File name.
        file: String,
    },
    /// A text format holds binary bytes, or a binary file is truncated or malformed.
    Binary {
        /// File name.
        file: String,
        /// What was found where.
        detail: String,
    },
    /// A line does not parse.
    Syntax {
        /// File name.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What was expected.
        message: String,
    },
    /// A vertex coordinate is NaN or infinite.
    NonFinite {
        /// File name.
        file: String,
        /// Where: "line 12", "triangle 3".
        at: String,
    },
    /// A face refers to a vertex that does not exist.
    IndexOutOfRange {
        /// File name.
        file: String,
        /// Where: "line 12", "part wheel facet 3".
        at: String,
        /// The index as written in the file.
        index: i64,
        /// How many vertices there are (to which the index must refer).
        vertices: usize,
    },
    /// Nothing is left after dropping degenerate triangles (or there were none).
    NoTriangles {
        /// File name.
        file: String,
        /// Triangles read.
        read: usize,
        /// Triangles dropped as degenerate.
        degenerate: usize,
    },
    /// The mesh spans more than `limit_m` metres: almost certainly a units mistake.
    TooLarge {
        /// File name.
        file: String,
        /// Length x width x height after units, metres.
        extents: DVec3,
        /// The limit, metres.
        limit_m: f64,
        /// Where the units came from ("--units", "file title", a SPEC's or manifest's
        /// key: [`crate::mesh::NormalizeReport::units_source`]).
        units_source: &'static str,
    },
    /// The target does not fit into the imaged scene.
    LargerThanScene {
        /// File name.
        file: String,
        /// Length x width x height, metres.
        extents: DVec3,
        /// The scene's side, metres.
        scene_m: f64,
    },
    /// tobj rejected the OBJ file.
    Obj {
        /// File name.
        file: String,
        /// tobj's message.
        message: String,
    },
    /// stl_io rejected the STL file.
    Stl {
        /// File name.
        file: String,
        /// stl_io's message.
        message: String,
    },
    /// The `--up` / `--forward` pair names the same axis twice.
    Axes {
        /// File name.
        file: String,
        /// The conflict.
        message: String,
    },
    /// No built-in target has that name.
    UnknownTarget {
        /// The name asked for.
        name: String,
        /// The valid names.
        valid: Vec<String>,
    },
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MeshError::Io { file, message } => write!(f, "{file}: cannot read: {message}"),
            MeshError::UnknownFormat { file } => write!(
                f,
                "{file}: unknown mesh format (expected .obj, .stl or .facet, or content that looks like one)"
            ),
            MeshError::Binary { file, detail } => write!(f, "{file}: {detail}"),
            MeshError::Syntax { file, line, message } => write!(f, "{file}: line {line}: {message}"),
            MeshError::NonFinite { file, at } => {
                write!(f, "{file}: {at}: vertex coordinate is NaN or infinite")
            }
            MeshError::IndexOutOfRange {
                file,
                at,
                index,
                vertices,
            } => write!(
                f,
                "{file}: {at}: vertex index {index} out of range (the file has {vertices} vertices there)"
            ),
            MeshError::NoTriangles { file, read, degenerate } => write!(
                f,
                "{file}: no triangles left ({read} read, {degenerate} degenerate dropped)"
            ),
            MeshError::TooLarge {
                file,
                extents,
                limit_m,
                units_source,
            } => {
                write!(
                    f,
                    "{file}: mesh is {:.1} x {:.1} x {:.1} m, larger than {limit_m} m: ",
                    extents.x, extents.y, extents.z
                )?;
                if *units_source == "file title" {
                    write!(
                        f,
                        "its title names the wrong units? (scale=S in the mesh spec rescales it)"
                    )
                } else {
                    write!(f, "wrong --units (or units= in the mesh spec), or a stray vertex?")
                }
            }
            MeshError::LargerThanScene { file, extents, scene_m } => write!(
                f,
                "{file}: target {:.2} x {:.2} x {:.2} m (footprint diagonal {:.2} m) is larger than the {scene_m} m scene",
                extents.x,
                extents.y,
                extents.z,
                extents.x.hypot(extents.y)
            ),
            MeshError::Obj { file, message } => write!(f, "{file}: OBJ: {message}"),
            MeshError::Stl { file, message } => write!(f, "{file}: STL: {message}"),
            MeshError::Axes { file, message } => write!(f, "{file}: {message}"),
            MeshError::UnknownTarget { name, valid } => {
                write!(f, "unknown target {name:?} (built-in targets: {})", valid.join(", "))
            }
        }
    }
}

impl std::error::Error for MeshError {}
