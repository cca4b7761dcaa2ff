//! The `firmware-sim` command line (`DESIGN.md` section 8): clap arguments and the
//! thin glue from them to the library. Human text goes to stderr; `--json` prints
//! one JSON object on stdout. Every command returns [`crate::Error`]; `main` prints it.

pub mod classify;
pub mod demo;
pub mod eval;
pub mod merge;
pub mod study;

/// The parser of a count that must be at least 1 (`--runs`): 0 runs would report
/// nothing, so it is a one-line error, not silently one run.
pub(crate) fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// `--sa N`'s check, before any work: 1..=100000 speckle looks (the sources would
/// clamp 0 to 1 look while the report said 0).
pub(crate) fn check_speckle_looks(sa: usize) -> crate::error::Result<()> {
    if (1..=100_000).contains(&sa) {
        Ok(())
    } else {
        Err(crate::error::Error::Usage(format!(
            "--sa {sa}: expected 1..=100000 speckle looks"
        )))
    }
}
