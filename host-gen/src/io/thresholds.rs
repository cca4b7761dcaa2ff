//! Rejection thresholds beside a pack: `F.atrpack.thresholds.json`, written by
//! `host-gen pack --accept A` and read by `firmware-sim eval`, until the pack format
//! carries threshold tables itself.
//!
//! The file names the pack it belongs to by its length and CRC-32 (the pack's last
//! four bytes), so thresholds of another build are refused, not silently applied.

use std::path::{Path, PathBuf};

use atr_core::Algorithm;
use atr_model::calibrate::{Calibration, CalibrationPose, Granularity, Thresholds};
use serde::{Deserialize, Serialize};

/// The `format` field of a thresholds file.
pub const FORMAT: &str = "salatr-thresholds-1";

/// The file's JSON form.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct File {
    format: String,
    pack_bytes: usize,
    pack_crc: u32,
    accept: f64,
    granularity: String,
    /// "true" or "core" (absent in older files: true).
    #[serde(default = "true_pose")]
    pose: String,
    looks_per_class: Vec<usize>,
    tables: Vec<Table>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct Table {
    /// "qmse" or "mpm".
    algorithm: String,
    n_bins: usize,
    n_classes: usize,
    values: Vec<i64>,
}

/// Why a thresholds file was refused.
#[derive(Debug)]
pub enum ThresholdsError {
    /// Not readable.
    Io(PathBuf, std::io::Error),
    /// Not a thresholds file, or a malformed one.
    Parse(PathBuf, String),
    /// It belongs to another pack.
    OtherPack(PathBuf),
}

impl std::fmt::Display for ThresholdsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ThresholdsError::Io(p, e) => write!(f, "{}: {e}", p.display()),
            ThresholdsError::Parse(p, e) => write!(f, "{}: not a {FORMAT} file: {e}", p.display()),
            ThresholdsError::OtherPack(p) => write!(
                f,
                "{}: thresholds of another pack (length or CRC differ); rebuild with host-gen pack --accept",
                p.display()
            ),
        }
    }
}

impl std::error::Error for ThresholdsError {}

/// Where the thresholds of `pack` live: `PACK.thresholds.json`.
pub fn sidecar(pack: &Path) -> PathBuf {
    let mut s = pack.as_os_str().to_owned();
    s.push(".thresholds.json");
    PathBuf::from(s)
}

fn true_pose() -> String {
    "true".into()
}

fn crc_of(pack: &[u8]) -> u32 {
    pack.last_chunk::<4>().map_or(0, |b| u32::from_le_bytes(*b))
}

/// The JSON text of `cal` for the pack `pack`.
pub fn to_json(cal: &Calibration, pack: &[u8]) -> String {
    let f = File {
        format: FORMAT.into(),
        pack_bytes: pack.len(),
        pack_crc: crc_of(pack),
        accept: cal.accept,
        granularity: cal.granularity.name().into(),
        pose: cal.pose.name().into(),
        looks_per_class: cal.looks_per_class.clone(),
        tables: cal
            .tables
            .iter()
            .map(|t| Table {
                algorithm: t.algorithm.to_string(),
                n_bins: t.n_bins,
                n_classes: t.n_classes,
                values: t.values.clone(),
            })
            .collect(),
    };
    serde_json::to_string(&f).unwrap_or_default()
}

/// Reads the thresholds file `path` of the pack `pack`.
pub fn read(path: &Path, pack: &[u8]) -> Result<Calibration, ThresholdsError> {
    let text = std::fs::read_to_string(path).map_err(|e| ThresholdsError::Io(path.into(), e))?;
    let bad = |m: String| ThresholdsError::Parse(path.into(), m);
    let f: File = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if f.format != FORMAT {
        return Err(bad(format!("format {:?}", f.format)));
    }
    if f.pack_bytes != pack.len() || f.pack_crc != crc_of(pack) {
        return Err(ThresholdsError::OtherPack(path.into()));
    }
    let granularity = match f.granularity.as_str() {
        "class" => Granularity::Class,
        "bin" => Granularity::Bin,
        g => return Err(bad(format!("granularity {g:?}"))),
    };
    let pose = match f.pose.as_str() {
        "true" => CalibrationPose::True,
        "core" => CalibrationPose::Core,
        p => return Err(bad(format!("pose {p:?}"))),
    };
    let mut tables = Vec::new();
    for t in f.tables {
        if t.values.len() != t.n_bins * t.n_classes {
            return Err(bad(format!("{} table of {} values", t.algorithm, t.values.len())));
        }
        let algorithm = match t.algorithm.as_str() {
            "qmse" => Algorithm::Qmse,
            "mpm" => Algorithm::Mpm,
            a => return Err(bad(format!("algorithm {a:?}"))),
        };
        tables.push(Thresholds {
            algorithm,
            n_bins: t.n_bins,
            n_classes: t.n_classes,
            values: t.values,
        });
    }
    Ok(Calibration {
        accept: f.accept,
        granularity,
        pose,
        looks_per_class: f.looks_per_class,
        tables,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_refuses_another_pack() {
        let cal = Calibration {
            accept: 0.95,
            granularity: Granularity::Bin,
            pose: CalibrationPose::Core,
            looks_per_class: vec![3, 4],
            tables: vec![Thresholds {
                algorithm: Algorithm::Mpm,
                n_bins: 1,
                n_classes: 2,
                values: vec![-5, 70],
            }],
        };
        let pack = [1u8, 2, 3, 4, 5, 6];
        let dir = std::env::temp_dir().join(format!("salatr-thr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.thresholds.json");
        std::fs::write(&p, to_json(&cal, &pack)).unwrap();
        assert_eq!(read(&p, &pack).unwrap(), cal);
        assert!(matches!(
            read(&p, &[1, 2, 3, 4, 5, 7]),
            Err(ThresholdsError::OtherPack(_))
        ));
        assert_eq!(
            sidecar(Path::new("a/b.atrpack")),
            PathBuf::from("a/b.atrpack.thresholds.json")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
