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

use std::collections::BTreeMap;

use atr_core::{Algorithm, Options, Pack, PackView, Pose, Scratch, classify};
use atr_model::units::PoseDegrees;
use host_gen::geometry::Look;
use host_gen::sensor::{Gain, to_u16};
use host_gen::sim::{Mode, speckle::derive_seed};
use host_gen::source::{ImageSource, TargetModel, azimuths};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::job::{Job, JobMeta};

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
    /// Factor values for reports (e.g. sa, qpe, mode).
    pub factors: BTreeMap<String, String>,
}

/// A template pack under test.
#[derive(Clone, Debug)]
pub struct PackEntry {
    /// Label for reports.
    pub label: String,
    /// Factor values (nq, bin, ndups, train source).
    pub factors: BTreeMap<String, String>,
    /// The pack's bytes.
    pub bytes: Vec<u8>,
}

/// One cell of the factorial: a pack, a test set, an algorithm, a shift radius and
/// a pose-error bound.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Index into the packs.
    pub pack: usize,
    /// Index into the test sets.
    pub test: usize,
    /// "qmse" or "mpm".
    pub algorithm: String,
    /// Registration search radius.
    pub max_shift: u8,
    /// Pose-error bound e, degrees.
    pub pose_error: f64,
    /// Every factor of the cell (pack, test and cell factors), for reports.
    pub factors: BTreeMap<String, String>,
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

/// The CSV header of eval results.
pub const HEADER: [&str; 12] = [
    "unit",
    "cell",
    "run",
    "true_class",
    "az_deg",
    "est_pose_deg",
    "declared_class",
    "bin",
    "zero_image",
    "saturated",
    "scores",
    "shifts",
];

/// Where a unit's test frames come from.
enum Frames {
    /// A prepared SAL look and its SA: a new speckle draw per run.
    Speckled(Box<host_gen::sim::PreparedLook>, usize),
    /// A deterministic (IG or SAR) frame, the same for every run.
    Fixed(host_gen::sensor::SensorFrame),
}

/// A classification job over cells.
pub struct EvalJob<'a> {
    kind: String,
    targets: &'a [TargetModel],
    views: Vec<PackView<'a>>,
    tests: Vec<TestSet>,
    spec: EvalSpec,
    gain: Gain,
    /// (test index, azimuths) flattened: unit -> (test, class, k).
    units: Vec<(usize, usize, usize)>,
    az: Vec<Vec<f64>>,
}

fn algorithm(s: &str) -> Result<Algorithm, String> {
    match s {
        "qmse" => Ok(Algorithm::Qmse),
        "mpm" => Ok(Algorithm::Mpm),
        _ => Err(format!("unknown algorithm {s:?}")),
    }
}

impl<'a> EvalJob<'a> {
    /// A job of `kind` classifying `tests` with `packs` under `cells`. Every pack
    /// must hold the targets' classes in the same order and 51 x 51 images.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: &str,
        targets: &'a [TargetModel],
        packs: &'a [PackEntry],
        tests: Vec<TestSet>,
        cells: Vec<Cell>,
        runs: usize,
        seed: u64,
        size: &str,
    ) -> Result<Self, String> {
        let classes: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
        let mut views = Vec::new();
        for p in packs {
            let v = Pack::from_bytes(&p.bytes).map_err(|e| format!("pack {}: {e}", p.label))?;
            let names: Vec<&str> = (0..v.n_classes()).filter_map(|i| v.class_name(i)).collect();
            if names != classes.iter().map(String::as_str).collect::<Vec<_>>() {
                return Err(format!(
                    "pack {}: classes {names:?} differ from the test targets {classes:?}",
                    p.label
                ));
            }
            if v.pixels() > MAX_PIXELS {
                return Err(format!(
                    "pack {}: {} x {} images exceed {MAX_PIXELS} pixels",
                    p.label,
                    v.rows(),
                    v.cols()
                ));
            }
            views.push(v);
        }
        for c in &cells {
            algorithm(&c.algorithm)?;
            let v = views.get(c.pack).ok_or("cell refers to a missing pack")?;
            if tests.get(c.test).is_none() {
                return Err("cell refers to a missing test set".into());
            }
            let has = if c.algorithm == "qmse" {
                v.has_qmse()
            } else {
                v.has_mpm()
            };
            if !has {
                return Err(format!("pack {} holds no {} tables", packs[c.pack].label, c.algorithm));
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
            kind: kind.to_string(),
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
    fn meta(&self) -> JobMeta {
        JobMeta {
            kind: self.kind.clone(),
            units: self.units.len(),
            header: HEADER.iter().map(|s| s.to_string()).collect(),
            spec: serde_json::to_value(&self.spec).unwrap_or_default(),
        }
    }

    fn run_unit(&self, u: usize) -> Result<Vec<Vec<String>>, String> {
        let &(t, c, k) = self.units.get(u).ok_or("unit out of range")?;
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
        // SAL geometry is prepared once per look and only the speckle differs per run;
        // IG and SAR images have no speckle, so one frame serves every run.
        let source = match &test.source {
            ImageSource::Simulated(p) if p.mode == Mode::Sal => {
                let pl = target
                    .simulator()
                    .prepare(look, p)
                    .map_err(|e| format!("{}: {e}", target.name))?;
                Frames::Speckled(Box::new(pl), p.sa)
            }
            other => Frames::Fixed(to_u16(
                &target
                    .image(other, look, test_seed(self.spec.seed, c, k, 0))
                    .map_err(|e| e.to_string())?,
                self.gain,
            )),
        };
        let mut scratch = Box::new(Scratch::<MAX_PIXELS>::new());
        let mut out = Vec::new();
        for run in 0..self.spec.runs {
            let speckled;
            let frame = match &source {
                Frames::Speckled(pl, sa) => {
                    speckled = to_u16(&pl.image(*sa, test_seed(self.spec.seed, c, k, run)), self.gain);
                    &speckled
                }
                Frames::Fixed(f) => f,
            };
            let draw = pose_draw(self.spec.seed, c, k, run);
            for &(ci, cell) in &cells {
                let est = az + cell.pose_error * draw;
                let pose = Pose::from_degrees(est).ok_or("non-finite pose")?;
                let opts = Options {
                    algorithm: algorithm(&cell.algorithm)?,
                    max_shift: cell.max_shift,
                };
                let d = classify(&self.views[cell.pack], &frame.pixels, pose, &opts, &mut scratch)
                    .map_err(|e| format!("{}: {e}", target.name))?;
                let scores: Vec<String> = d.scores().iter().map(|s| s.score.to_string()).collect();
                let shifts: Vec<String> = d
                    .scores()
                    .iter()
                    .map(|s| format!("{}:{}", s.shift.dr, s.shift.dc))
                    .collect();
                out.push(vec![
                    ci.to_string(),
                    run.to_string(),
                    c.to_string(),
                    format!("{az:.3}"),
                    format!("{est:.3}"),
                    d.class.to_string(),
                    d.bin.to_string(),
                    u8::from(d.zero_image()).to_string(),
                    frame.saturated.to_string(),
                    scores.join(" "),
                    shifts.join(" "),
                ]);
            }
        }
        Ok(out)
    }
}

/// One decision parsed back from `results.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// Cell index.
    pub cell: usize,
    /// Run index.
    pub run: usize,
    /// True class.
    pub true_class: usize,
    /// Azimuth, degrees.
    pub az_deg: f64,
    /// Declared class.
    pub declared: usize,
    /// Integer scores per class.
    pub scores: Vec<i64>,
}

/// Parses eval records.
pub fn decisions(csv: &str) -> Result<Vec<Decision>, String> {
    crate::job::records(csv)
        .into_iter()
        .enumerate()
        .map(|(n, (_, r))| {
            let bad = || format!("results.csv line {}: malformed record", n + 2);
            let num = |i: usize| r.get(i).and_then(|v| v.parse::<usize>().ok()).ok_or_else(bad);
            Ok(Decision {
                cell: num(0)?,
                run: num(1)?,
                true_class: num(2)?,
                az_deg: r.get(3).and_then(|v| v.parse().ok()).ok_or_else(bad)?,
                declared: num(5)?,
                scores: r
                    .get(9)
                    .ok_or_else(bad)?
                    .split(' ')
                    .map(|s| s.parse().map_err(|_| bad()))
                    .collect::<Result<_, _>>()?,
            })
        })
        .collect()
}
