//! The study's evaluation protocol as a [`Job`]: test images at the
//! test elevation and azimuths 0:step:358, the estimated pose = true pose +
//! U(-e, e), SA and QPE applied to SAL test images, R seeded runs, every image
//! handed to atr-core through the same API the no_std probe uses.
//!
//! Units are (test set, class, azimuth). For a unit, run `r` draws its speckle from
//! `test_seed(seed, class, k, r)` and one uniform `u_r` in [-1, 1) from its own
//! stream; every pose-error level `e` then uses `az + e u_r` (common random numbers:
//! the curves of F1 against pose error differ only through `e`). Nothing depends on
//! which shard or thread ran the unit.

use atr_core::{Algorithm, AutoOptions, Options, Pack, PackView, Pose, Scratch, classify, classify_auto};
use atr_model::units::PoseDegrees;
use host_gen::geometry::Look;
use host_gen::sensor::{Gain, to_u16};
use host_gen::sim::speckle::derive_seed;
use host_gen::source::{ImageSource, TargetModel, azimuths};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::factors::Factors;
use crate::job::{Job, JobMeta, Kind};
use crate::record::{Fixed, Shift, Spaced};

/// Pixels of the default image (51 x 51); larger packs are refused.
pub const MAX_PIXELS: usize = 51 * 51;

/// The seed of run `run` of look `k` of class `class` in a test set seeded `seed`
/// (a different family from the training seeds).
pub fn test_seed(seed: u64, class: usize, k: usize, run: usize) -> u64 {
    let base = derive_seed(seed, 0x07e5_75e7_u64);
    derive_seed(derive_seed(derive_seed(base, class as u64), k as u64), run as u64)
}

/// The pose-error draw `u` in [-1, 1) of run `run` of look `k` of class `class`.
pub fn pose_draw(seed: u64, class: usize, k: usize, run: usize) -> f64 {
    let s = derive_seed(test_seed(seed, class, k, run), 0x9053);
    ChaCha8Rng::seed_from_u64(s).random_range(-1.0..1.0)
}

/// A test set: a source and its looks.
#[derive(Clone, Debug)]
pub struct TestSet {
    /// Label for reports ("sal-sa80", "ig", ...).
    pub label: String,
    /// Where the images come from.
    pub source: ImageSource,
    /// Test elevation, degrees.
    pub el_deg: f64,
    /// Azimuth step, degrees.
    pub az_step_deg: f64,
    /// Factor values for reports (test, sa, qpe, modality).
    pub factors: Factors,
}

/// A template pack under test.
#[derive(Clone, Debug)]
pub struct PackEntry {
    /// Label for reports.
    pub label: String,
    /// Factor values (nq, bin, ndups, train source).
    pub factors: Factors,
    /// The pack's bytes.
    pub bytes: Vec<u8>,
}

/// Where the estimated pose handed to atr-core comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PoseSource {
    /// The true azimuth plus U(-e, e), e the cell's pose-error bound (the study's protocol).
    #[default]
    Given,
    /// atr-core's own estimate from the image (`atr_core::classify_auto`); the
    /// pose-error bound is unused.
    Core,
}

/// One cell of the factorial: a pack, a test set, an algorithm, a shift radius and
/// a pose-error bound (or the core's pose estimate).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Index into the packs.
    pub pack: usize,
    /// Index into the test sets.
    pub test: usize,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Registration search radius.
    pub max_shift: u8,
    /// Pose-error bound e, degrees.
    pub pose_error: f64,
    /// Where the estimated pose comes from (absent in older job.json: given).
    #[serde(default)]
    pub pose_source: PoseSource,
    /// Every factor of the cell (pack, test and cell factors), for reports.
    pub factors: Factors,
}

/// What a report needs to know about an eval job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalSpec {
    /// Class names in class-index order.
    pub classes: Vec<String>,
    /// Seeded runs.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// The cells.
    pub cells: Vec<Cell>,
    /// Test-set labels.
    pub tests: Vec<String>,
    /// Pack labels.
    pub packs: Vec<String>,
    /// Free-form description of the size that ran.
    pub size: String,
}

crate::csv_record! {
    /// One decision: a row of an eval's `results.csv` (after the unit).
    pub struct EvalRecord {
        /// Cell index.
        pub cell: usize,
        /// Run index.
        pub run: usize,
        /// True class.
        pub true_class: usize,
        /// True class's name.
        pub true_name: String,
        /// True azimuth, degrees.
        pub az_deg: Fixed<3>,
        /// Estimated pose handed to atr-core, degrees.
        pub est_pose_deg: Fixed<3>,
        /// Declared class.
        pub declared_class: usize,
        /// Declared class's name.
        pub declared_name: String,
        /// Pose bin atr-core used.
        pub bin: u16,
        /// 1 if the aligned image was all zero.
        pub zero_image: u8,
        /// Pixels saturated at the sensor gain.
        pub saturated: usize,
        /// Integer score per class.
        pub scores: Spaced<i64>,
        /// Best registration shift per class.
        pub shifts: Spaced<Shift>,
    }
}

/// Where a unit's test frames come from.
enum Frames {
    /// A prepared random look (SAL geometry, or an IG prepared for speckle): a new
    /// draw per run.
    Speckled(host_gen::source::PreparedImage),
    /// A deterministic (IG or SAR) frame, the same for every run.
    Fixed(host_gen::sensor::SensorFrame),
}

/// A classification job over cells.
pub struct EvalJob<'a> {
    kind: Kind,
    targets: &'a [TargetModel],
    views: Vec<PackView<'a>>,
    tests: Vec<TestSet>,
    spec: EvalSpec,
    gain: Gain,
    /// (test index, azimuths) flattened: unit -> (test, class, k).
    units: Vec<(usize, usize, usize)>,
    az: Vec<Vec<f64>>,
}

/// Why a plan is not a job.
fn bad(m: String) -> Error {
    Error::Study(m)
}

impl<'a> EvalJob<'a> {
    /// A job of `kind` classifying `tests` with `packs` under `cells`. Every pack
    /// must hold the targets' classes in the same order and 51 x 51 images.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: Kind,
        targets: &'a [TargetModel],
        packs: &'a [PackEntry],
        tests: Vec<TestSet>,
        cells: Vec<Cell>,
        runs: usize,
        seed: u64,
        size: &str,
    ) -> Result<Self> {
        let classes: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
        for c in &classes {
            crate::record::check_name(c).map_err(|e| bad(format!("test targets: {e}")))?;
        }
        let mut views = Vec::new();
        for p in packs {
            let v = Pack::from_bytes(&p.bytes).map_err(|source| Error::Pack {
                pack: format!("pack {}", p.label),
                source,
            })?;
            let names: Vec<&str> = (0..v.n_classes()).filter_map(|i| v.class_name(i)).collect();
            if names != classes.iter().map(String::as_str).collect::<Vec<_>>() {
                return Err(bad(format!(
                    "pack {}: classes {names:?} differ from the test targets {classes:?}",
                    p.label
                )));
            }
            if v.pixels() > MAX_PIXELS {
                return Err(bad(format!(
                    "pack {}: {} x {} images exceed {MAX_PIXELS} pixels",
                    p.label,
                    v.rows(),
                    v.cols()
                )));
            }
            views.push(v);
        }
        for c in &cells {
            let v = views
                .get(c.pack)
                .ok_or_else(|| bad("cell refers to a missing pack".into()))?;
            if tests.get(c.test).is_none() {
                return Err(bad("cell refers to a missing test set".into()));
            }
            let has = match c.algorithm {
                Algorithm::Qmse => v.has_qmse(),
                Algorithm::Mpm => v.has_mpm(),
            };
            if !has {
                return Err(bad(format!(
                    "pack {} holds no {} tables",
                    packs[c.pack].label, c.algorithm
                )));
            }
        }
        let az: Vec<Vec<f64>> = tests.iter().map(|t| azimuths(t.az_step_deg)).collect();
        let mut units = Vec::new();
        for (t, a) in az.iter().enumerate() {
            for c in 0..targets.len() {
                for k in 0..a.len() {
                    units.push((t, c, k));
                }
            }
        }
        let spec = EvalSpec {
            classes,
            runs: runs.max(1),
            seed,
            cells,
            tests: tests.iter().map(|t| t.label.clone()).collect(),
            packs: packs.iter().map(|p| p.label.clone()).collect(),
            size: size.to_string(),
        };
        Ok(Self {
            kind,
            targets,
            views,
            tests,
            spec,
            gain: Gain::Peak,
            units,
            az,
        })
    }

    /// The job's spec.
    pub fn spec(&self) -> &EvalSpec {
        &self.spec
    }
}

impl Job for EvalJob<'_> {
    type Record = EvalRecord;
    type Spec = EvalSpec;

    fn meta(&self) -> JobMeta<EvalSpec> {
        JobMeta::new::<EvalRecord>(self.kind, self.units.len(), self.spec.clone())
    }

    fn run_unit(&self, u: usize) -> Result<Vec<EvalRecord>> {
        let &(t, c, k) = self.units.get(u).ok_or_else(|| bad(format!("unit {u} out of range")))?;
        let test = &self.tests[t];
        let target = &self.targets[c];
        let az = self.az[t][k];
        let look = Look::new(az, test.el_deg);
        let cells: Vec<(usize, &Cell)> = self
            .spec
            .cells
            .iter()
            .enumerate()
            .filter(|(_, cell)| cell.test == t)
            .collect();
        // What does not depend on the seed (SAL geometry, the IG under ig-speckle) is
        // prepared once per look and only the speckle differs per run; IG and SAR
        // images have no speckle, so one frame serves every run.
        let prepared = target.prepare(&test.source, look)?;
        let source = if prepared.is_random() {
            Frames::Speckled(prepared)
        } else {
            Frames::Fixed(to_u16(&prepared.image(test_seed(self.spec.seed, c, k, 0))?, self.gain))
        };
        let mut scratch = Box::new(Scratch::<MAX_PIXELS>::new());
        let mut out = Vec::new();
        for run in 0..self.spec.runs {
            let speckled;
            let frame = match &source {
                Frames::Speckled(prep) => {
                    speckled = to_u16(&prep.image(test_seed(self.spec.seed, c, k, run))?, self.gain);
                    &speckled
                }
                Frames::Fixed(f) => f,
            };
            let draw = pose_draw(self.spec.seed, c, k, run);
            for &(ci, cell) in &cells {
                let opts = Options {
                    algorithm: cell.algorithm,
                    max_shift: cell.max_shift,
                };
                let failed = |source| Error::Classify {
                    image: format!("{} az {az:.3}", target.name),
                    source,
                };
                let view = &self.views[cell.pack];
                let (est, d) = match cell.pose_source {
                    PoseSource::Given => {
                        let est = az + cell.pose_error * draw;
                        let pose = Pose::from_degrees(est)
                            .ok_or_else(|| bad(format!("{}: non-finite pose {est}", target.name)))?;
                        (
                            est,
                            classify(view, &frame.pixels, pose, &opts, &mut scratch).map_err(failed)?,
                        )
                    }
                    PoseSource::Core => {
                        let a = classify_auto(view, &frame.pixels, &opts, &AutoOptions::DEFAULT, &mut scratch)
                            .map_err(failed)?;
                        (a.pose.degrees(), a.decision)
                    }
                };
                out.push(EvalRecord {
                    cell: ci,
                    run,
                    true_class: c,
                    true_name: self.spec.classes.get(c).cloned().unwrap_or_default(),
                    az_deg: Fixed(az),
                    est_pose_deg: Fixed(est),
                    declared_class: usize::from(d.class),
                    declared_name: self.spec.classes.get(usize::from(d.class)).cloned().unwrap_or_default(),
                    bin: d.bin,
                    zero_image: u8::from(d.zero_image()),
                    saturated: frame.saturated,
                    scores: Spaced(d.scores().iter().map(|s| s.score).collect()),
                    shifts: Spaced(d.scores().iter().map(|s| Shift::from(s.shift)).collect()),
                });
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factors::Factors;

    #[test]
    fn job_json_round_trips_into_the_spec() {
        let cell = Cell {
            pack: 1,
            test: 0,
            algorithm: Algorithm::Mpm,
            max_shift: 2,
            pose_error: 4.0,
            pose_source: PoseSource::Given,
            factors: Factors {
                algorithm: Some(Algorithm::Mpm),
                qpe: Some(std::f64::consts::FRAC_PI_2),
                sa: Some(80),
                test: Some("sal".into()),
                ..Factors::default()
            },
        };
        let spec = EvalSpec {
            classes: vec!["a".into(), "b".into()],
            runs: 3,
            seed: 7,
            cells: vec![cell],
            tests: vec!["sal".into()],
            packs: vec!["ig-nq4-bin10".into(), "x".into()],
            size: "tiny".into(),
        };
        let meta = JobMeta::new::<EvalRecord>(Kind::Demo, 12, spec);
        let text = serde_json::to_string_pretty(&meta).unwrap();
        assert!(
            text.contains(r#""kind": "demo""#) && text.contains(r#""algorithm": "mpm""#),
            "{text}"
        );
        let back: JobMeta<EvalSpec> = serde_json::from_str(&text).unwrap();
        assert_eq!(back, meta);
        // Through the untyped form merge and report read.
        let untyped: JobMeta = serde_json::from_str(&text).unwrap();
        assert_eq!(
            untyped.spec::<EvalSpec>(std::path::Path::new("job.json")).unwrap(),
            meta.spec
        );
        // A job.json from before pose sources reads as the given pose.
        assert!(text.contains(r#""pose_source": "given""#), "{text}");
        let old = text.replace(r#""pose_source": "given","#, "");
        assert!(!old.contains("pose_source"), "{old}");
        let back_old: JobMeta<EvalSpec> = serde_json::from_str(&old).unwrap();
        assert_eq!(back_old, meta);
        assert_eq!(
            meta.header.join(","),
            "unit,cell,run,true_class,true_name,az_deg,est_pose_deg,declared_class,declared_name,bin,zero_image,saturated,scores,shifts"
        );
    }
}
