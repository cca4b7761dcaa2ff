//! Cross-crate integration tests and golden vectors for salatr: see `tests/`.
