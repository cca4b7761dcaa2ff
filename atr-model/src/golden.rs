//! The golden-vector format of `tests/golden/` (`tests/tests/golden_core.rs` has
//! the committed cases and how they are made): reading, writing and replaying one
//! case, shared by the golden test and by `firmware-sim classify --emit-golden`, so
//! that an emitted case replays through exactly the code the committed ones do.
//!
//! A case `NAME` is three files in one directory: `NAME.atrpack` (a template pack),
//! `NAME.images.u16le` (images of the pack's `rows x cols` `u16` little-endian each,
//! back to back) and `NAME.expected.txt`, one query per line (lines starting with
//! `#` are comments):
//!
//! ```text
//! image=<k> pose_mdeg=<i64> <qmse|mpm> s=<shift> => class=<c> bin=<b> aligned_max=<m> scores= <score>@<dr>,<dc> ...
//! ```

use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};

use atr_core::{Algorithm, Decision, Options, Pack, PackView, Pose, Scratch, classify};

/// Largest image a replay classifies (a 51 x 51 SAL image, what the host tools make).
pub const MAX_REPLAY_PIXELS: usize = 51 * 51;

/// The left of a line: which image, at which pose, how.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Query {
    /// Index of the image in the case's `.images.u16le`.
    pub image: usize,
    /// Estimated pose, millidegrees (any value; the core wraps it).
    pub pose_mdeg: i64,
    /// Algorithm.
    pub algorithm: Algorithm,
    /// Registration search radius, pixels.
    pub max_shift: u8,
}

impl Query {
    /// `image=<k> pose_mdeg=<p> <algo> s=<shift>`.
    pub fn left(&self) -> String {
        format!(
            "image={} pose_mdeg={} {} s={}",
            self.image, self.pose_mdeg, self.algorithm, self.max_shift
        )
    }

    /// The query of a whole line (its left of ` => `), or `None` if malformed.
    pub fn parse(line: &str) -> Option<Self> {
        let left = line.split(" => ").next()?;
        let mut it = left.split_whitespace();
        let image = it.next()?.strip_prefix("image=")?.parse().ok()?;
        let pose_mdeg = it.next()?.strip_prefix("pose_mdeg=")?.parse().ok()?;
        let algorithm = match it.next()? {
            "qmse" => Algorithm::Qmse,
            "mpm" => Algorithm::Mpm,
            _ => return None,
        };
        let max_shift = it.next()?.strip_prefix("s=")?.parse().ok()?;
        Some(Self {
            image,
            pose_mdeg,
            algorithm,
            max_shift,
        })
    }

    /// The whole line: this query and what the core decided.
    pub fn line(&self, d: &Decision) -> String {
        let mut line = format!(
            "{} => class={} bin={} aligned_max={} scores=",
            self.left(),
            d.class,
            d.bin,
            d.aligned_max
        );
        for s in d.scores() {
            let _ = write!(line, " {}@{},{}", s.score, s.shift.dr, s.shift.dc);
        }
        line
    }

    /// Classifies this query against `pack` and formats the whole line; `None` when
    /// the image does not exist or the core refuses it.
    pub fn run<const N: usize>(
        &self,
        pack: &PackView<'_>,
        images: &[Vec<u16>],
        scratch: &mut Scratch<N>,
    ) -> Option<String> {
        let opts = Options {
            algorithm: self.algorithm,
            max_shift: self.max_shift,
        };
        let img = images.get(self.image)?;
        let d = classify(pack, img, Pose::from_millidegrees(self.pose_mdeg), &opts, scratch).ok()?;
        Some(self.line(&d))
    }
}

/// The three files of case `name` in `dir`: pack, images, expected lines.
pub fn case_paths(dir: &Path, name: &str) -> [PathBuf; 3] {
    [
        dir.join(format!("{name}.atrpack")),
        dir.join(format!("{name}.images.u16le")),
        dir.join(format!("{name}.expected.txt")),
    ]
}

/// The names of the cases in `dir` (every `NAME.expected.txt`), sorted.
pub fn case_names(dir: &Path) -> std::io::Result<Vec<String>> {
    let mut names: Vec<String> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            e.file_name()
                .to_str()
                .and_then(|n| n.strip_suffix(".expected.txt"))
                .map(str::to_string)
        })
        .collect();
    names.sort();
    Ok(names)
}

/// Splits `bytes` into images of `pixels` `u16` LE each; `None` if the length is
/// not a whole number of images.
pub fn images_from_bytes(bytes: &[u8], pixels: usize) -> Option<Vec<Vec<u16>>> {
    let size = pixels.checked_mul(2).filter(|&s| s > 0)?;
    if !bytes.len().is_multiple_of(size) {
        return None;
    }
    Some(
        bytes
            .chunks_exact(size)
            .map(|img| img.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect())
            .collect(),
    )
}

/// `images` as `u16` LE, back to back.
pub fn images_to_bytes(images: &[Vec<u16>]) -> Vec<u8> {
    images.iter().flatten().flat_map(|v| v.to_le_bytes()).collect()
}

/// Why a case does not replay.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReplayError {
    /// A file could not be read.
    Io(PathBuf, std::io::Error),
    /// The pack fails atr-core's checks.
    Pack(PathBuf, atr_core::PackError),
    /// The pack's images exceed [`MAX_REPLAY_PIXELS`].
    TooLarge(PathBuf, usize),
    /// The images file is not a whole number of the pack's images.
    Images(PathBuf),
    /// A line is not a query (1-based line number, the line).
    Unparsable(PathBuf, usize, String),
    /// The query cannot run (no such image, or the core refused it).
    Refused(PathBuf, usize, String),
    /// The core's answer differs (line number, expected, got).
    Differs(PathBuf, usize, String, String),
    /// The expected file holds no query.
    NoQueries(PathBuf),
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReplayError::Io(p, e) => write!(f, "{}: cannot read: {e}", p.display()),
            ReplayError::Pack(p, e) => write!(f, "{}: {e}", p.display()),
            ReplayError::TooLarge(p, n) => {
                write!(
                    f,
                    "{}: {n}-pixel images exceed the replay's {MAX_REPLAY_PIXELS}",
                    p.display()
                )
            }
            ReplayError::Images(p) => write!(f, "{}: not a whole number of the pack's images", p.display()),
            ReplayError::Unparsable(p, n, l) => write!(f, "{}:{n}: not a query: {l:?}", p.display()),
            ReplayError::Refused(p, n, l) => {
                write!(f, "{}:{n}: no such image or the core refused it: {l:?}", p.display())
            }
            ReplayError::Differs(p, n, want, got) => {
                write!(
                    f,
                    "{}:{n}: golden vector differs: expected {want:?}, got {got:?}",
                    p.display()
                )
            }
            ReplayError::NoQueries(p) => write!(f, "{}: no queries", p.display()),
        }
    }
}

impl std::error::Error for ReplayError {}

/// A case read from its files: the pack bytes, its images and its expected lines
/// with their 1-based line numbers.
#[derive(Clone, Debug)]
pub struct Case {
    /// The expected file (for messages).
    pub expected_path: PathBuf,
    /// Pack bytes.
    pub pack: Vec<u8>,
    /// Images.
    pub images: Vec<Vec<u16>>,
    /// Expected lines (comments and blank lines dropped), with line numbers.
    pub lines: Vec<(usize, String)>,
}

impl Case {
    /// Reads case `name` from `dir`, checking the pack and the images' length.
    pub fn read(dir: &Path, name: &str) -> Result<Self, ReplayError> {
        let [pack_p, img_p, exp_p] = case_paths(dir, name);
        let read = |p: &Path| std::fs::read(p).map_err(|e| ReplayError::Io(p.to_path_buf(), e));
        let pack = read(&pack_p)?;
        let pixels = Pack::from_bytes(&pack)
            .map_err(|e| ReplayError::Pack(pack_p.clone(), e))?
            .pixels();
        if pixels > MAX_REPLAY_PIXELS {
            return Err(ReplayError::TooLarge(pack_p, pixels));
        }
        let images = images_from_bytes(&read(&img_p)?, pixels).ok_or(ReplayError::Images(img_p))?;
        let text = String::from_utf8_lossy(&read(&exp_p)?).into_owned();
        let lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
            .map(|(k, l)| (k + 1, l.to_string()))
            .collect();
        Ok(Self {
            expected_path: exp_p,
            pack,
            images,
            lines,
        })
    }

    /// The queries of the expected lines.
    pub fn queries(&self) -> Result<Vec<Query>, ReplayError> {
        self.lines
            .iter()
            .map(|(n, l)| {
                Query::parse(l).ok_or_else(|| ReplayError::Unparsable(self.expected_path.clone(), *n, l.clone()))
            })
            .collect()
    }

    /// Classifies every query and compares the lines; the number replayed.
    pub fn replay(&self) -> Result<usize, ReplayError> {
        let view = Pack::from_bytes(&self.pack).map_err(|e| ReplayError::Pack(self.expected_path.clone(), e))?;
        let queries = self.queries()?;
        if queries.is_empty() {
            return Err(ReplayError::NoQueries(self.expected_path.clone()));
        }
        let mut scratch = Box::new(Scratch::<MAX_REPLAY_PIXELS>::new());
        for (q, (n, want)) in queries.iter().zip(&self.lines) {
            let got = q
                .run(&view, &self.images, &mut scratch)
                .ok_or_else(|| ReplayError::Refused(self.expected_path.clone(), *n, want.clone()))?;
            if &got != want {
                return Err(ReplayError::Differs(self.expected_path.clone(), *n, want.clone(), got));
            }
        }
        Ok(queries.len())
    }
}

/// Replays case `name` of `dir`: every query classified and compared; the number
/// replayed.
pub fn replay_case(dir: &Path, name: &str) -> Result<usize, ReplayError> {
    Case::read(dir, name)?.replay()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_lines_round_trip() {
        let l = "image=3 pose_mdeg=-45000 mpm s=3 => class=1 bin=5 aligned_max=31259 scores= 36124@0,0 11454@0,0";
        let q = Query::parse(l).unwrap();
        assert_eq!(
            q,
            Query {
                image: 3,
                pose_mdeg: -45_000,
                algorithm: Algorithm::Mpm,
                max_shift: 3
            }
        );
        assert_eq!(q.left(), "image=3 pose_mdeg=-45000 mpm s=3");
        assert_eq!(Query::parse("image=x pose_mdeg=0 mpm s=0"), None);
        assert_eq!(Query::parse("image=0 pose_mdeg=0 svm s=0"), None);
        assert_eq!(
            images_from_bytes(&[1, 0, 2, 0, 3, 0, 4, 0], 2),
            Some(vec![vec![1, 2], vec![3, 4]])
        );
        assert_eq!(images_from_bytes(&[1, 0, 2], 1), None);
        assert_eq!(images_to_bytes(&[vec![1, 2], vec![3, 4]]), [1, 0, 2, 0, 3, 0, 4, 0]);
    }
}
