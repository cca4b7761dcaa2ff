//! Helpers shared by host-gen's command-line integration tests: running the binary
//! (on a given number of threads) and a temp folder per test binary.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// `name` in a temp folder of this test binary's own (`tag` and the process id).
pub fn tmp(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("salatr-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Runs host-gen with `args` (rayon's default thread count): (success, stdout, stderr).
pub fn host_gen(args: &[&str]) -> (bool, String, String) {
    output(Command::new(env!("CARGO_BIN_EXE_host-gen")).args(args))
}

/// [`host_gen`] on `threads` rayon threads (`RAYON_NUM_THREADS`), for checks that a
/// result does not depend on the thread count.
pub fn host_gen_threads(args: &[&str], threads: usize) -> (bool, String, String) {
    output(
        Command::new(env!("CARGO_BIN_EXE_host-gen"))
            .args(args)
            .env("RAYON_NUM_THREADS", threads.to_string()),
    )
}

fn output(c: &mut Command) -> (bool, String, String) {
    let o = c.output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}
