//! Records the git commit the binaries are built from (`host_gen::provenance`):
//! `SALATR_GIT_COMMIT` is `git rev-parse --short HEAD` (empty when git or the
//! repository is absent, e.g. a build from a crates.io tarball) and `SALATR_GIT_DIRTY`
//! is "1" when `git status --porcelain` lists changes. Never fails the build.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    String::from_utf8(out.stdout).ok().map(|s| s.trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "--short", "HEAD"]).unwrap_or_default();
    let dirty = if commit.is_empty() {
        ""
    } else {
        match git(&["status", "--porcelain", "--untracked-files=no"]) {
            Some(s) if !s.is_empty() => "1",
            Some(_) => "0",
            None => "",
        }
    };
    println!("cargo:rustc-env=SALATR_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=SALATR_GIT_DIRTY={dirty}");
    // Rebuild when HEAD moves or the index changes (a commit, a checkout, git add);
    // edits to tracked files rebuild host-gen anyway when they are its own sources.
    for p in ["HEAD", "index"] {
        if let Some(path) = git(&["rev-parse", "--git-path", p]) {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"])
        && let Some(path) = git(&["rev-parse", "--git-path", &r])
    {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
