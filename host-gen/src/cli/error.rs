//! [`CliError`]: a bad command-line argument, or a [`crate::Error`] from the work.

use std::fmt;
use std::path::PathBuf;

use crate::sim::SimError;

/// Why a `host-gen` subcommand failed. `main` prints its `Display`, one line.
#[derive(Debug)]
#[non_exhaustive]
pub enum CliError {
    /// A file argument does not have the extension the command writes.
    Extension {
        /// The flag, e.g. `--out`.
        flag: &'static str,
        /// The path given.
        path: PathBuf,
        /// The extension expected, with its dot.
        expected: &'static str,
    },
    /// Two output options name the same file (the second write would replace the first).
    SameFile {
        /// The path.
        path: PathBuf,
        /// The first option, e.g. `--out`.
        first: &'static str,
        /// The second option, e.g. `--png`.
        second: &'static str,
    },
    /// A folder stands where `host-gen pack` removes a stale thresholds file.
    SidecarFolder(PathBuf),
    /// A numeric argument is out of its range.
    OutOfRange {
        /// The flag, e.g. `--nq`.
        flag: &'static str,
        /// The value given.
        value: String,
        /// The range expected, in words.
        expected: &'static str,
    },
    /// `--algorithms` names an algorithm that does not exist.
    UnknownAlgorithm(String),
    /// Neither `--targets` nor `--mesh NAME=FILE` gave a class.
    NoClasses,
    /// A class name is given twice.
    DuplicateClass(String),
    /// Both `--target` and `--mesh` were given.
    BothMeshSources,
    /// Neither `--target` nor `--mesh` was given.
    NoMeshSource,
    /// The simulation parameters refuse the look (checked before any mesh is loaded).
    SimParams {
        /// The subcommand.
        command: &'static str,
        /// Why.
        source: SimError,
    },
    /// Part of the target falls outside the scene, and `--allow-outside` was not given.
    OutsideScene(crate::Error),
    /// The work failed.
    Run(crate::Error),
    /// Writing the result to stdout failed (a full disk, a closed terminal).
    Stdout(std::io::Error),
}

impl CliError {
    /// Whether this is a write to stdout that found the pipe closed (`| head -3`): the
    /// reader wanted no more, so `main` ends quietly.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, CliError::Stdout(e) if e.kind() == std::io::ErrorKind::BrokenPipe)
    }

    /// `e` as [`CliError::OutsideScene`] when `outside` (the scene-extent check
    /// failed, so `--allow-outside` is the hint), else as [`CliError::Run`].
    pub fn run_or_outside(outside: bool, e: crate::Error) -> CliError {
        if outside {
            CliError::OutsideScene(e)
        } else {
            CliError::Run(e)
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Stdout(e) => write!(f, "stdout: cannot write the result: {e}"),
            CliError::Extension { flag, path, expected } => {
                write!(f, "{}: {flag} must end in {expected}", path.display())
            }
            CliError::SameFile { path, first, second } => {
                write!(f, "{}: {second} and {first} name the same file", path.display())
            }
            CliError::SidecarFolder(p) => write!(
                f,
                "{}: is a folder, where host-gen pack removes a stale thresholds file beside the pack; move it away",
                p.display()
            ),
            CliError::OutOfRange { flag, value, expected } => write!(f, "{flag} {value}: expected {expected}"),
            CliError::UnknownAlgorithm(a) => write!(f, "--algorithms: unknown algorithm {a:?} (qmse, mpm)"),
            CliError::NoClasses => f.write_str("no classes: give --targets or --mesh NAME=FILE"),
            CliError::DuplicateClass(c) => write!(f, "class {c} is given twice"),
            CliError::BothMeshSources => f.write_str("give either --target or --mesh, not both"),
            CliError::NoMeshSource => f.write_str("give --target NAME or --mesh FILE"),
            CliError::SimParams { command, source } => write!(f, "{command}: {source}"),
            CliError::OutsideScene(e) => write!(f, "{e} (--allow-outside drops and counts such points)"),
            CliError::Run(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for CliError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            CliError::SimParams { source, .. } => Some(source),
            CliError::OutsideScene(e) | CliError::Run(e) => Some(e),
            _ => None,
        }
    }
}

impl From<crate::Error> for CliError {
    fn from(e: crate::Error) -> Self {
        CliError::Run(e)
    }
}

macro_rules! from_leaf {
    ($($leaf:ty),* $(,)?) => {
        $(impl From<$leaf> for CliError {
            fn from(e: $leaf) -> Self {
                CliError::Run(e.into())
            }
        })*
    };
}

from_leaf!(
    crate::io::atomic::AtomicWriteError,
    crate::io::npy::NpyWriteError,
    crate::io::png::PngWriteError,
    crate::mesh::MeshError,
    crate::mesh::spec::MeshSpecError,
);

/// Checks that `path` ends in `.{ext}` (case-insensitively when `any_case`).
pub(crate) fn check_extension(
    flag: &'static str,
    path: &std::path::Path,
    expected: &'static str,
    any_case: bool,
) -> Result<(), CliError> {
    let want = expected.trim_start_matches('.');
    let ok = path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        if any_case {
            e.eq_ignore_ascii_case(want)
        } else {
            e == want
        }
    });
    if ok {
        Ok(())
    } else {
        Err(CliError::Extension {
            flag,
            path: path.to_path_buf(),
            expected,
        })
    }
}

/// Refuses two output options that name the same file: the same path, or the same
/// name in the same folder however the folder is spelt (`./x`, `a/../x`, a link).
pub(crate) fn check_distinct(
    first: &'static str,
    a: &std::path::Path,
    second: &'static str,
    b: &std::path::Path,
) -> Result<(), CliError> {
    if same_file_path(a, b) {
        Err(CliError::SameFile {
            path: b.to_path_buf(),
            first,
            second,
        })
    } else {
        Ok(())
    }
}

/// Whether `a` and `b` name one file: equal paths, or one file name in folders that
/// resolve to the same place.
fn same_file_path(a: &std::path::Path, b: &std::path::Path) -> bool {
    if a == b {
        return true;
    }
    let key = |p: &std::path::Path| {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => std::path::Path::new("."),
        };
        Some((std::fs::canonicalize(dir).ok()?, p.file_name()?.to_owned()))
    };
    matches!((key(a), key(b)), (Some(x), Some(y)) if x == y)
}
