//! targets (in progress)
