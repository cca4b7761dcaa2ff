//! Files in and out: `.npy` images ([`npy`]), PNG previews ([`png`]), labelled
//! montages with a colour bar ([`montage`]), atomic writes ([`atomic`]), progress
//! bars on stderr ([`progress`]), host-side rejection thresholds ([`thresholds`]) and
//! a command's result on stdout ([`stdout_line`]).
//! Everything that writes a
//! file writes it through [`atomic::write_atomic`].

pub mod atomic;
pub mod montage;
pub mod npy;
pub mod png;
pub mod progress;
pub mod thresholds;

/// Writes `text` and a line break to the locked stdout and flushes it: the error,
/// where `println!` would panic (a full disk, a reader that closed the pipe). Both
/// binaries print their results through it; their `main` exits quietly with status
/// 141 (128 + SIGPIPE) on a broken pipe and reports any other failure.
pub fn stdout_line(text: impl std::fmt::Display) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")?;
    out.flush()
}
