//! Helpers shared by firmware-sim's CLI integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use firmware_sim::plan::{build_packs_step, ig_source, load_targets};

/// A fresh temporary folder `fs-TAG-PID`.
pub fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fs-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `firmware-sim ARGS`: whether it succeeded, and its stderr.
pub fn fs(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(args)
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// An IG pack of two built-in targets (avalon, tacoma), 4 training looks, nQ 4, bin
/// 90, written to `d/ig.atrpack`.
pub fn ig_pack(d: &Path) -> PathBuf {
    let names = vec!["avalon".to_string(), "tacoma".to_string()];
    let t = load_targets(&names, &[]).unwrap();
    let p = build_packs_step(&t, &ig_source(), "ig", &[4], &[90.0], 1, 0, 90.0, false, None).unwrap();
    let path = d.join("ig.atrpack");
    std::fs::write(&path, &p[0].bytes).unwrap();
    path
}
