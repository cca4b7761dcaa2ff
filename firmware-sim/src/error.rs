//! The one error type of firmware-sim. Every fallible function returns
//! [`Result`]; only `main` turns an [`Error`] into the one-line message the user
//! sees (`error: <Display>`), so each variant's message names the file or argument
//! and what was wrong.

use std::fmt;
use std::path::PathBuf;

/// Everything that can go wrong in firmware-sim.
#[derive(Debug)]
pub enum Error {
    /// A file or directory could not be read, written or created.
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// host-gen (mesh loading, image formation, training, pack writing, file writing)
    /// failed; its message names the file or target.
    HostGen(host_gen::Error),
    /// A class name is neither a built-in target nor given by `--mesh NAME=FILE`.
    UnknownTarget {
        /// The class name.
        name: String,
        /// host-gen's reason.
        source: host_gen::Error,
    },
    /// A template pack failed atr-core's checks.
    Pack {
        /// The pack (file or label).
        pack: String,
        /// atr-core's reason.
        source: atr_core::PackError,
    },
    /// atr-core refused to classify an image.
    Classify {
        /// The image (file or target).
        image: String,
        /// atr-core's reason.
        source: atr_core::ClassifyError,
    },
    /// A `job.json` (or a value in it) is not the description of this kind of job.
    Json {
        /// The file.
        path: PathBuf,
        /// serde_json's reason.
        source: serde_json::Error,
    },
    /// A line of a results or partial CSV could not be read back.
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when writing, or when no line is to blame).
        line: usize,
        /// What was wrong with it.
        what: String,
    },
    /// `--shard` was not `i/N` with `0 <= i < N`.
    BadShard(String),
    /// The inputs of `merge` do not make up one whole job.
    Merge(String),
    /// A command-line argument or the combination of them is invalid.
    Usage(String),
    /// A plot could not be drawn or written.
    Plot(crate::plot::PlotError),
    /// A statistic could not be computed (mismatched sizes, a degenerate design).
    Stats(crate::stats::StatsError),
    /// A test mesh is not the mesh (bytes or orientation) a pack's class was trained
    /// on, and `--allow-mesh-mismatch` was not given.
    MeshMismatch {
        /// The pack.
        pack: String,
        /// The class.
        class: String,
        /// What differs, in words.
        differences: Vec<String>,
    },
    /// A study's plan or inputs are inconsistent (e.g. a pack whose classes differ
    /// from the test targets).
    Study(String),
    /// Standard output could not be written (`--json` into a full disk, a closed
    /// pipe): [`print_stdout`]. `main` exits quietly on a broken pipe.
    Stdout(std::io::Error),
}

/// firmware-sim's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Writes `line` and a line break to standard output and flushes it
/// ([`host_gen::io::stdout_line`]): an error ([`Error::Stdout`]) where `println!`
/// would panic (a full disk, a closed pipe).
pub fn print_stdout(line: impl fmt::Display) -> Result<()> {
    host_gen::io::stdout_line(line).map_err(Error::Stdout)
}

impl Error {
    /// Whether this is a write to standard output that found the pipe closed (`| head`):
    /// not worth a message.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, Error::Stdout(e) if e.kind() == std::io::ErrorKind::BrokenPipe)
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Io { path, source }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Error::HostGen(e) => write!(f, "{e}"),
            Error::UnknownTarget { name, source } => {
                write!(f, "{source} (give --mesh {name}=FILE for a class that is not built in)")
            }
            Error::Merge(m) | Error::Usage(m) | Error::Study(m) => f.write_str(m),
            Error::Pack { pack, source } => write!(f, "{pack}: {source}"),
            Error::Classify { image, source } => write!(f, "{image}: {source}"),
            Error::Json { path, source } => write!(f, "{}: not a job description: {source}", path.display()),
            Error::Csv { path, line: 0, what } => write!(f, "{}: {what}", path.display()),
            Error::Csv { path, line, what } => write!(f, "{}: line {line}: {what}", path.display()),
            Error::BadShard(s) => write!(
                f,
                "--shard {s}: expected i/N with 0 <= i < N (0-based, as SLURM_ARRAY_TASK_ID)"
            ),
            Error::Plot(e) => write!(f, "{e}"),
            Error::Stats(e) => write!(f, "{e}"),
            Error::Stdout(e) => write!(f, "stdout: {e}"),
            Error::MeshMismatch {
                pack,
                class,
                differences,
            } => write!(
                f,
                "{pack}: class {class}: the test mesh is not the one the pack was trained on: {} \
                 (give the class the pack's SPEC, or --allow-mesh-mismatch)",
                differences.join("; ")
            ),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Pack { source, .. } => Some(source),
            Error::Classify { source, .. } => Some(source),
            Error::Json { source, .. } => Some(source),
            Error::HostGen(e) => Some(e),
            Error::UnknownTarget { source, .. } => Some(source),
            Error::Plot(e) => Some(e),
            Error::Stats(e) => Some(e),
            Error::Stdout(e) => Some(e),
            _ => None,
        }
    }
}

/// Any of host-gen's errors, and its leaf errors through it.
impl<E: Into<host_gen::Error>> From<E> for Error {
    fn from(e: E) -> Self {
        Error::HostGen(e.into())
    }
}

impl From<crate::plot::PlotError> for Error {
    fn from(e: crate::plot::PlotError) -> Self {
        Error::Plot(e)
    }
}

impl From<crate::stats::StatsError> for Error {
    fn from(e: crate::stats::StatsError) -> Self {
        Error::Stats(e)
    }
}
