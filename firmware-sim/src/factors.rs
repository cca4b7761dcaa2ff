//! The factors of an eval cell (what a study varies): typed, named and optional,
//! so a report asks for `factors.sa` rather than looking up `"sa"` in a map. A
//! report that treats factors generically (which ones vary, table columns, plot
//! series) walks [`Factor::ALL`], which lists them in the column order of
//! `summary.csv` (alphabetical by name).

use atr_core::Algorithm;
use serde::{Deserialize, Serialize};

/// One factor's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Factor {
    /// Template-matching algorithm.
    Algorithm,
    /// Pose bin size, degrees.
    Bin,
    /// SAL or SAR.
    Modality,
    /// Speckle duplicates per training look.
    Ndups,
    /// Quantization levels.
    Nq,
    /// Pose-error bound, degrees.
    PoseError,
    /// Quadratic phase error of the test images, radians.
    Qpe,
    /// Speckle looks averaged per image.
    Sa,
    /// Registration search radius, pixels.
    Shift,
    /// Test-set label.
    Test,
    /// Training-source label.
    Train,
}

impl Factor {
    /// Every factor, in `summary.csv` column order.
    pub const ALL: [Factor; 11] = [
        Factor::Algorithm,
        Factor::Bin,
        Factor::Modality,
        Factor::Ndups,
        Factor::Nq,
        Factor::PoseError,
        Factor::Qpe,
        Factor::Sa,
        Factor::Shift,
        Factor::Test,
        Factor::Train,
    ];

    /// The factor's name in tables and labels.
    pub fn name(self) -> &'static str {
        match self {
            Factor::Algorithm => "algorithm",
            Factor::Bin => "bin",
            Factor::Modality => "modality",
            Factor::Ndups => "ndups",
            Factor::Nq => "nq",
            Factor::PoseError => "pose_error",
            Factor::Qpe => "qpe",
            Factor::Sa => "sa",
            Factor::Shift => "shift",
            Factor::Test => "test",
            Factor::Train => "train",
        }
    }
}

impl std::fmt::Display for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The factors of a pack, a test set or a cell; `None` where it does not apply.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Factors {
    /// Template-matching algorithm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub algorithm: Option<Algorithm>,
    /// Pose bin size, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bin: Option<f64>,
    /// "sal" or "sar".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modality: Option<String>,
    /// Speckle duplicates per training look.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ndups: Option<usize>,
    /// Quantization levels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nq: Option<u8>,
    /// Pose-error bound, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_error: Option<f64>,
    /// Quadratic phase error of the test images, radians.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qpe: Option<f64>,
    /// Speckle looks averaged per image.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sa: Option<usize>,
    /// Registration search radius, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift: Option<u8>,
    /// Test-set label ("sal", "ig", "sal-sa5", ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test: Option<String>,
    /// Training-source label ("ig", "sal", ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train: Option<String>,
}

/// Formats a number for a factor label without trailing zeros.
///
/// ```
/// assert_eq!(firmware_sim::factors::num(10.0), "10");
/// assert_eq!(firmware_sim::factors::num(std::f64::consts::PI), "3.1416");
/// ```
pub fn num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

impl Factors {
    /// `self` with every factor `other` sets taken from `other`.
    pub fn with(mut self, other: &Factors) -> Factors {
        macro_rules! take {
            ($($f:ident),*) => {$(
                if other.$f.is_some() {
                    self.$f = other.$f.clone();
                }
            )*};
        }
        take!(
            algorithm, bin, modality, ndups, nq, pose_error, qpe, sa, shift, test, train
        );
        self
    }

    /// The value of factor `f` as written in tables and labels (numbers without
    /// trailing zeros), `None` where it does not apply.
    pub fn value(&self, f: Factor) -> Option<String> {
        match f {
            Factor::Algorithm => self.algorithm.map(|a| a.to_string()),
            Factor::Bin => self.bin.map(num),
            Factor::Modality => self.modality.clone(),
            Factor::Ndups => self.ndups.map(|v| v.to_string()),
            Factor::Nq => self.nq.map(|v| v.to_string()),
            Factor::PoseError => self.pose_error.map(num),
            Factor::Qpe => self.qpe.map(num),
            Factor::Sa => self.sa.map(|v| v.to_string()),
            Factor::Shift => self.shift.map(|v| v.to_string()),
            Factor::Test => self.test.clone(),
            Factor::Train => self.train.clone(),
        }
    }

    /// [`Factors::value`], "" where the factor does not apply.
    pub fn text(&self, f: Factor) -> String {
        self.value(f).unwrap_or_default()
    }

    /// The factors that are set, in [`Factor::ALL`] order.
    pub fn set(&self) -> impl Iterator<Item = Factor> + '_ {
        Factor::ALL.into_iter().filter(|&f| self.value(f).is_some())
    }

    /// `k=v` for each of `keys`, space-separated.
    pub fn label(&self, keys: &[Factor]) -> String {
        keys.iter()
            .map(|&k| format!("{k}={}", self.text(k)))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_is_in_name_order() {
        let names: Vec<&str> = Factor::ALL.iter().map(|f| f.name()).collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        assert_eq!(names, sorted);
    }

    #[test]
    fn values_labels_and_json() {
        let f = Factors {
            algorithm: Some(Algorithm::Mpm),
            bin: Some(10.0),
            qpe: Some(std::f64::consts::FRAC_PI_2),
            ..Factors::default()
        }
        .with(&Factors {
            sa: Some(80),
            ..Factors::default()
        });
        assert_eq!(
            f.set().collect::<Vec<_>>(),
            [Factor::Algorithm, Factor::Bin, Factor::Qpe, Factor::Sa]
        );
        assert_eq!(
            f.label(&[Factor::Algorithm, Factor::Qpe, Factor::Test]),
            "algorithm=mpm qpe=1.5708 test="
        );
        let json = serde_json::to_string(&f).unwrap();
        assert_eq!(
            json,
            r#"{"algorithm":"mpm","bin":10.0,"qpe":1.5707963267948966,"sa":80}"#
        );
        assert_eq!(serde_json::from_str::<Factors>(&json).unwrap(), f);
    }
}
