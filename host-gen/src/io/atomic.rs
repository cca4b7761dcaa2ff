//! Atomic file writes: every file host-gen and firmware-sim write goes through
//! [`write_atomic`], so an interrupted run never leaves a half-written file.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why [`write_atomic`] failed; every variant names the file.
#[derive(Debug)]
#[non_exhaustive]
pub enum AtomicWriteError {
    /// The directory the file should go into does not exist.
    NoDirectory {
        /// The file.
        path: PathBuf,
        /// Its directory.
        dir: PathBuf,
    },
    /// The path names no file (it ends in `..` or is a root).
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// Something that is not a folder stands where the file's folder should be.
    ParentNotAFolder {
        /// The file.
        path: PathBuf,
        /// Its would-be folder.
        dir: PathBuf,
    },
    /// A folder stands at the path (the final rename would fail on it).
    IsAFolder {
        /// The path.
        path: PathBuf,
    },
    /// Creating, writing, syncing or renaming the temporary file failed.
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
}

impl fmt::Display for AtomicWriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AtomicWriteError::NoDirectory { path, dir } => {
                write!(f, "{}: directory {} does not exist", path.display(), dir.display())
            }
            AtomicWriteError::NotAFile { path } => write!(f, "{}: not a file path", path.display()),
            AtomicWriteError::ParentNotAFolder { path, dir } => {
                write!(f, "{}: {} is not a folder", path.display(), dir.display())
            }
            AtomicWriteError::IsAFolder { path } => write!(f, "{}: is a folder, not a file", path.display()),
            AtomicWriteError::Io { path, source } => write!(f, "{}: cannot write: {source}", path.display()),
        }
    }
}

impl std::error::Error for AtomicWriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            AtomicWriteError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Checks that [`write_atomic`] can put a file at `path`, without writing anything:
/// its folder exists (and is a folder), the path names a file, and no folder stands
/// at it. A command runs this on every output before its work, so a bad output path
/// fails at once and leaves every existing file as it was.
pub fn check_target(path: &Path) -> Result<(), AtomicWriteError> {
    target_parts(path).map(|_| ())
}

/// The folder and file name of `path`, checked as [`check_target`] says.
fn target_parts(path: &Path) -> Result<(PathBuf, &std::ffi::OsStr), AtomicWriteError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        let path = path.to_path_buf();
        return Err(if dir.exists() {
            AtomicWriteError::ParentNotAFolder { path, dir }
        } else {
            AtomicWriteError::NoDirectory { path, dir }
        });
    }
    let file_name = path.file_name().ok_or_else(|| AtomicWriteError::NotAFile {
        path: path.to_path_buf(),
    })?;
    // A symbolic link is replaced, not followed, by the rename: only a real folder stops it.
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir()) {
        return Err(AtomicWriteError::IsAFolder {
            path: path.to_path_buf(),
        });
    }
    Ok((dir, file_name))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory,
/// flushed and synced, then renamed over the target. An interrupted or failed run
/// never leaves a half-written file behind. `path` is checked as [`check_target`]
/// checks it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), AtomicWriteError> {
    let (dir, file_name) = target_parts(path)?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(AtomicWriteError::Io {
            path: path.to_path_buf(),
            source: e,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = std::env::temp_dir().join(format!("salatr-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.bin");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "temporary file left behind: {names:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_directory_is_a_clear_error() {
        let e = write_atomic(Path::new("/nonexistent-salatr-dir/x.bin"), b"x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/nonexistent-salatr-dir/x.bin") && e.contains("does not exist"),
            "{e}"
        );
    }

    #[test]
    fn a_folder_at_the_path_or_a_file_as_its_folder_is_refused_and_left_alone() {
        let dir = std::env::temp_dir().join(format!("salatr-atomic-target-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let file = dir.join("afile");
        std::fs::write(&file, b"keep").unwrap();
        let e = check_target(&dir.join("sub")).unwrap_err().to_string();
        assert!(e.ends_with("sub: is a folder, not a file"), "{e}");
        let e = write_atomic(&dir.join("sub"), b"x").unwrap_err().to_string();
        assert!(e.ends_with("sub: is a folder, not a file"), "{e}");
        assert!(dir.join("sub").is_dir());
        let e = check_target(&file.join("x.bin")).unwrap_err().to_string();
        assert!(e.ends_with("afile is not a folder"), "{e}");
        assert_eq!(std::fs::read(&file).unwrap(), b"keep");
        check_target(&dir.join("new.bin")).unwrap();
        assert!(!dir.join("new.bin").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
