//! Files in and out: `.npy` images ([`npy`]), PNG previews ([`png`]), labelled
//! montages with a colour bar ([`montage`]), atomic writes
//! ([`atomic`]) and progress bars on stderr ([`progress`]). Everything that writes a
//! file writes it through [`atomic::write_atomic`].

pub mod atomic;
pub mod montage;
pub mod npy;
pub mod png;
pub mod progress;
