//! Files in and out: `.npy` images ([`npy`]), PNG previews ([`png`]), atomic writes
//! ([`atomic`]), progress bars on stderr ([`progress`]) and the rejection thresholds
//! beside a pack ([`thresholds`]). Everything that writes a
//! file writes it through [`atomic::write_atomic`].

pub mod atomic;
pub mod npy;
pub mod png;
pub mod progress;
pub mod thresholds;
