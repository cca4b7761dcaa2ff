//! [`Error`]: every way host-gen's library can fail, wrapping the typed error of the
//! module that failed and the file or class it failed on. `Display` is the one line
//! a user sees (the binaries print it after `error: `); [`std::error::Error::source`]
//! gives the leaf error.

use std::fmt;
use std::path::PathBuf;

use atr_core::PackError;
use atr_model::pack_write::WriteError;
use atr_model::train::TrainError;

use crate::ig::IgError;
use crate::io::atomic::AtomicWriteError;
use crate::io::montage::MontageWriteError;
use crate::io::npy::{NpyError, NpyWriteError};
use crate::io::png::PngWriteError;
use crate::mesh::MeshError;
use crate::mesh::spec::MeshSpecError;
use crate::sim::SimError;
use crate::sim::ig_speckle::IgSpeckleError;

/// A host-gen failure.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A folder could not be created.
    CreateFolder {
        /// The folder.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A file could not be removed.
    Remove {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A file could not be written (the error names it).
    Write(AtomicWriteError),
    /// A mesh file could not be loaded, or a built-in target name is unknown (the
    /// error names the file or target).
    Mesh(MeshError),
    /// A mesh SPEC or class manifest is malformed.
    MeshSpec(MeshSpecError),
    /// A `.npy` image could not be read (the error names the file).
    Npy(NpyError),
    /// A `.npy` image could not be written (the error names the file).
    NpyWrite(NpyWriteError),
    /// A PNG preview could not be drawn or written (the error names the file).
    Png(PngWriteError),
    /// A montage (`show`, `inspect --templates`) could not be drawn or written (the
    /// error names the file).
    Montage(MontageWriteError),
    /// An IG image of a target could not be formed.
    Ig {
        /// The target: class name, built-in name or mesh file.
        target: String,
        /// Why.
        source: IgError,
    },
    /// An ig-speckle image of a target could not be formed.
    IgSpeckle {
        /// The target: class name, built-in name or mesh file.
        target: String,
        /// Why.
        source: IgSpeckleError,
    },
    /// A simulated SAL/SAR image of a target could not be formed.
    Sim {
        /// The target: class name, built-in name or mesh file.
        target: String,
        /// Why.
        source: SimError,
    },
    /// Training failed (the class whose image was refused, where there is one).
    Train {
        /// The class.
        class: Option<String>,
        /// Why.
        source: TrainError,
    },
    /// Templates could not be rounded into a pack.
    PackWrite(WriteError),
    /// Rejection thresholds could not be calibrated.
    Calibrate(atr_model::calibrate::CalibrateError),
    /// A template pack read back failed atr-core's checks.
    Pack {
        /// The pack file.
        path: PathBuf,
        /// The failed check.
        source: PackError,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, source } => write!(f, "{}: cannot read: {source}", path.display()),
            Error::CreateFolder { path, source } => write!(f, "{}: cannot create folder: {source}", path.display()),
            Error::Remove { path, source } => write!(f, "{}: cannot remove: {source}", path.display()),
            Error::Write(e) => e.fmt(f),
            Error::Mesh(e) => e.fmt(f),
            Error::MeshSpec(e) => e.fmt(f),
            Error::Npy(e) => e.fmt(f),
            Error::NpyWrite(e) => e.fmt(f),
            Error::Png(e) => e.fmt(f),
            Error::Montage(e) => e.fmt(f),
            Error::Ig { target, source } => write!(f, "{target}: {source}"),
            Error::IgSpeckle { target, source } => write!(f, "{target}: {source}"),
            Error::Sim { target, source } => write!(f, "{target}: {source}"),
            Error::Train { class: Some(c), source } => write!(f, "{c}: {source}"),
            Error::Train { class: None, source } => source.fmt(f),
            Error::PackWrite(e) => e.fmt(f),
            Error::Calibrate(e) => e.fmt(f),
            Error::Pack { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } | Error::CreateFolder { source, .. } | Error::Remove { source, .. } => {
                Some(source)
            }
            Error::Write(e) => Some(e),
            Error::Mesh(e) => Some(e),
            Error::MeshSpec(e) => Some(e),
            Error::Npy(e) => Some(e),
            Error::NpyWrite(e) => Some(e),
            Error::Png(e) => Some(e),
            Error::Montage(e) => Some(e),
            Error::Ig { source, .. } => Some(source),
            Error::IgSpeckle { source, .. } => Some(source),
            Error::Sim { source, .. } => Some(source),
            Error::Train { source, .. } => Some(source),
            Error::PackWrite(e) => Some(e),
            Error::Calibrate(e) => Some(e),
            Error::Pack { source, .. } => Some(source),
        }
    }
}

macro_rules! from_leaf {
    ($($leaf:ty => $variant:ident),* $(,)?) => {
        $(impl From<$leaf> for Error {
            fn from(e: $leaf) -> Self {
                Error::$variant(e)
            }
        })*
    };
}

from_leaf!(
    AtomicWriteError => Write,
    MeshError => Mesh,
    MeshSpecError => MeshSpec,
    NpyError => Npy,
    NpyWriteError => NpyWrite,
    PngWriteError => Png,
    MontageWriteError => Montage,
    WriteError => PackWrite,
);

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn display_is_the_leaf_line_and_source_is_the_leaf() {
        let e = Error::from(crate::mesh::spec::parse("van.obj").unwrap_err());
        assert_eq!(e.to_string(), "--mesh van.obj: expected NAME=FILE[,key=value..]");
        assert!(e.source().is_some_and(|s| s.to_string() == e.to_string()));
        let e = Error::Io {
            path: "/x/p.atrpack".into(),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        };
        assert!(e.to_string().starts_with("/x/p.atrpack: cannot read: "), "{e}");
        assert!(e.source().is_some());
        // Failures that are not reads say what failed.
        let os = || std::io::Error::from(std::io::ErrorKind::AlreadyExists);
        let e = Error::CreateFolder {
            path: "/x/t".into(),
            source: os(),
        };
        assert!(e.to_string().starts_with("/x/t: cannot create folder: "), "{e}");
        let e = Error::Remove {
            path: "/x/p.atrpack.thresholds.json".into(),
            source: os(),
        };
        assert!(
            e.to_string()
                .starts_with("/x/p.atrpack.thresholds.json: cannot remove: "),
            "{e}"
        );
    }
}
