//! ig (in progress)
