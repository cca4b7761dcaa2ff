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
use std::path::Path;

use atr_core::{Algorithm, AutoOptions, Options, Pack, PackView, Pose, Scratch, classify, classify_auto};
use atr_model::calibrate::{Calibration, Thresholds};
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
use crate::job::{Job, JobMeta, Kind, UnitCheck};
use crate::record::{CsvRow, Fixed, Record as _, Shift, Spaced};

/// Pixels of the default image (51 x 51); larger packs are refused.
pub const MAX_PIXELS: usize = 51 * 51;

/// The verdict of a rejected decision (`classify`'s `decision`), which no class may
/// be named.
pub const REJECTED: &str = "unknown";

/// Reads and validates the pack file `path` ([`atr_model::pack_file::read`]: no
/// further than the length it declares); errors name the file.
pub fn read_pack(path: &Path) -> Result<Vec<u8>> {
    use atr_model::pack_file::{PackFileError, read};
    read(path).map_err(|e| match e {
        PackFileError::Io(source) => Error::Io {
            path: path.to_path_buf(),
            source,
        },
        PackFileError::Pack(source) => Error::Pack {
            pack: path.display().to_string(),
            source,
        },
    })
}

/// Checks the class names of a pack firmware-sim loaded (`pack` names it in the
/// error, with the class index): host-gen's rules for class names and a CSV round
/// trip ([`crate::record::check_name`]), no name twice, and none the rejection
/// verdict [`REJECTED`]. A CRC-valid pack can hold any bytes: a name with a line
/// break would forge lines of output.
pub fn check_pack_names(pack: &str, v: &PackView<'_>) -> Result<()> {
    let mut names: Vec<&str> = Vec::new();
    for i in 0..v.n_classes() {
        let bad = |what: String| Error::Usage(format!("{pack}: class {i}: {what}"));
        let name = v.class_name(i).ok_or_else(|| bad("no readable name".into()))?;
        crate::record::check_name(name).map_err(bad)?;
        if let Some(j) = names.iter().position(|n| *n == name) {
            return Err(bad(format!("class name {name:?} is the name of class {j} too")));
        }
        if name == REJECTED {
            return Err(bad(format!(
                "class name {name:?} is the verdict of a rejected decision"
            )));
        }
        names.push(name);
    }
    Ok(())
}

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
    /// Host-side rejection thresholds that replace the pack's own (`--thresholds F`);
    /// `None`: the pack's (atr-core's `Decision::accepted`).
    pub thresholds: Option<Calibration>,
    /// Accept every decision, whatever thresholds the pack holds.
    pub no_reject: bool,
}

/// Where a cell's accept decision comes from.
#[derive(Clone, Debug)]
enum Accept {
    /// Every decision is accepted.
    All,
    /// atr-core's own `Decision::accepted` (the pack's thresholds).
    Core,
    /// Host-side thresholds.
    Host(Thresholds),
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
    /// The rejection thresholds of the cell's pack and algorithm, `[bin][class]`
    /// (absent: the pack has none, every decision is accepted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thresholds: Option<Vec<i64>>,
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
    /// Confuser names (meshes not in the library); their decisions carry
    /// `true_class = classes.len() + index`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub confusers: Vec<String>,
}

impl EvalSpec {
    /// Whether `true_class` is a confuser, not a library class.
    pub fn is_confuser(&self, true_class: usize) -> bool {
        true_class >= self.classes.len()
    }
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
        /// 1 if the decision is accepted (the declared class's score is within its
        /// threshold, or the pack has none), 0 if it is "unknown".
        pub accepted: u8,
    }
}

/// The check of an eval job's records ([`UnitCheck`]), made from its job.json: the
/// spec first (classes, runs, cells), then per unit every record's fields against
/// it (cell, run, classes and their names, azimuth, bin, flags, one score and shift
/// per class) and the unit's records as a whole: one true class and azimuth, and
/// one record per (cell, run) for every cell of the unit's test set and every run,
/// exactly what [`EvalJob::run_unit`] writes.
pub struct EvalCheck {
    spec: EvalSpec,
    /// Units of the job.
    units: usize,
    /// Pose bins of each cell's pack, where job.json tells (its thresholds, or its
    /// bin factor).
    bins: Vec<Option<usize>>,
}

impl EvalCheck {
    /// The check of the eval job `meta`, read from `job_json` (named in errors).
    pub fn from_meta(meta: &crate::job::JobMeta, job_json: &Path) -> Result<Self> {
        Self::new(meta.spec(job_json)?, meta.units, job_json)
    }

    /// The check of an eval job of `units` units and spec `spec`, read from `job_json`;
    /// `Err` when the spec itself is not one a job writes.
    pub fn new(spec: EvalSpec, units: usize, job_json: &Path) -> Result<Self> {
        let bad = |what: String| Error::Study(format!("{}: spec: {what}", job_json.display()));
        if spec.classes.is_empty() {
            return Err(bad("classes is empty (a job has at least one class)".into()));
        }
        let names = spec.classes.iter().chain(&spec.confusers);
        for (i, c) in names.clone().enumerate() {
            let what = if i < spec.classes.len() {
                format!("class {i}")
            } else {
                format!("confuser {}", i - spec.classes.len())
            };
            crate::record::check_name(c).map_err(|e| bad(format!("{what}: {e}")))?;
            if let Some(j) = names.clone().take(i).position(|n| n == c) {
                return Err(bad(format!("{what} {c:?}: the name of class or confuser {j} too")));
            }
        }
        if spec.runs == 0 {
            return Err(bad("runs is 0 (a job runs at least once)".into()));
        }
        if spec.cells.is_empty() {
            return Err(bad("cells is empty".into()));
        }
        let n = spec.classes.len();
        let mut bins = Vec::new();
        for (i, c) in spec.cells.iter().enumerate() {
            if c.pack >= spec.packs.len() || c.test >= spec.tests.len() {
                return Err(bad(format!(
                    "cell {i}: pack {} / test {} outside the job's {} packs / {} tests",
                    c.pack,
                    c.test,
                    spec.packs.len(),
                    spec.tests.len()
                )));
            }
            let from_thresholds = match &c.thresholds {
                Some(t) if t.is_empty() || t.len() % n != 0 => {
                    return Err(bad(format!("cell {i}: {} thresholds, not bins x {n} classes", t.len())));
                }
                Some(t) => Some(t.len() / n),
                None => None,
            };
            let from_factor = c
                .factors
                .bin
                .filter(|b| b.is_finite() && *b > 0.0 && *b <= 360.0)
                .map(|b| atr_core::pose::bin_count((b * 1000.0).round() as u32) as usize);
            bins.push(from_thresholds.or(from_factor));
        }
        Ok(Self { spec, units, bins })
    }

    /// The name of true class `c` (a class or a confuser).
    fn true_name(&self, c: usize) -> Option<&str> {
        let s = &self.spec;
        s.classes
            .get(c)
            .or_else(|| c.checked_sub(s.classes.len()).and_then(|j| s.confusers.get(j)))
            .map(String::as_str)
    }

    /// What is wrong with one record on its own.
    fn check_record(&self, r: &EvalRecord) -> std::result::Result<(), String> {
        let s = &self.spec;
        let n = s.classes.len();
        let cell = s
            .cells
            .get(r.cell)
            .ok_or_else(|| format!("cell {} outside the job's {} cells (job.json)", r.cell, s.cells.len()))?;
        if r.run >= s.runs {
            return Err(format!("run {} outside the job's {} runs (job.json)", r.run, s.runs));
        }
        let true_name = self.true_name(r.true_class).ok_or_else(|| {
            format!(
                "true_class {} outside the job's {n} classes and {} confusers (job.json)",
                r.true_class,
                s.confusers.len()
            )
        })?;
        if r.true_name != true_name {
            return Err(format!(
                "true_name {:?} is not the name of class {}, {true_name:?}",
                r.true_name, r.true_class
            ));
        }
        let declared = s.classes.get(r.declared_class).ok_or_else(|| {
            format!(
                "declared_class {} outside the job's {n} classes (job.json)",
                r.declared_class
            )
        })?;
        if &r.declared_name != declared {
            return Err(format!(
                "declared_name {:?} is not the name of class {}, {declared:?}",
                r.declared_name, r.declared_class
            ));
        }
        if !(r.az_deg.0.is_finite() && (0.0..360.0).contains(&r.az_deg.0)) {
            return Err(format!("az_deg {}: not an azimuth in [0, 360)", r.az_deg.0));
        }
        if !r.est_pose_deg.0.is_finite() {
            return Err(format!("est_pose_deg {}: not a finite angle", r.est_pose_deg.0));
        }
        if let Some(nb) = self.bins[r.cell]
            && usize::from(r.bin) >= nb
        {
            return Err(format!(
                "bin {} outside the {nb} pose bins of cell {}'s pack",
                r.bin, r.cell
            ));
        }
        if r.zero_image > 1 || r.accepted > 1 {
            return Err(format!(
                "zero_image {} / accepted {}: expected 0 or 1",
                r.zero_image, r.accepted
            ));
        }
        if cell.thresholds.is_none() && r.accepted != 1 {
            return Err(format!(
                "accepted 0, but cell {} has no thresholds (every decision is accepted)",
                r.cell
            ));
        }
        if r.scores.0.len() != n || r.shifts.0.len() != n {
            return Err(format!(
                "{} scores and {} shifts, expected one per class ({n})",
                r.scores.0.len(),
                r.shifts.0.len()
            ));
        }
        let m = i16::from(cell.max_shift);
        if let Some(sh) = r
            .shifts
            .0
            .iter()
            .find(|sh| i16::from(sh.dr).abs() > m || i16::from(sh.dc).abs() > m)
        {
            return Err(format!(
                "shift {}:{} beyond cell {}'s search radius {m}",
                sh.dr, sh.dc, r.cell
            ));
        }
        Ok(())
    }
}

impl UnitCheck for EvalCheck {
    fn check_unit(&self, u: usize, rows: &[CsvRow]) -> std::result::Result<(), (usize, String)> {
        let s = &self.spec;
        let mut first: Option<(usize, EvalRecord)> = None;
        let mut seen: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for (line, fields) in rows {
            let line = *line;
            let rest: Vec<&str> = fields.iter().skip(1).map(String::as_str).collect();
            let r = EvalRecord::parse_fields(&rest).map_err(|e| (line, e.to_string()))?;
            self.check_record(&r).map_err(|e| (line, e))?;
            if let Some((l0, r0)) = &first {
                let test = |c: usize| s.cells[c].test;
                if (r.true_class, r.az_deg, test(r.cell)) != (r0.true_class, r0.az_deg, test(r0.cell)) {
                    return Err((
                        line,
                        format!(
                            "true_class {}, az_deg {}, test {}; line {l0} of the same unit has {}, {}, {}",
                            r.true_class,
                            r.az_deg.0,
                            test(r.cell),
                            r0.true_class,
                            r0.az_deg.0,
                            test(r0.cell)
                        ),
                    ));
                }
            }
            if let Some(prev) = seen.insert((r.cell, r.run), line) {
                return Err((
                    line,
                    format!(
                        "a second record of cell {} run {} (the first is line {prev})",
                        r.cell, r.run
                    ),
                ));
            }
            if first.is_none() {
                first = Some((line, r));
            }
        }
        let Some((l0, r0)) = first else {
            return Err((0, "no records".into()));
        };
        let t = s.cells[r0.cell].test;
        let cells: Vec<usize> = (0..s.cells.len()).filter(|&c| s.cells[c].test == t).collect();
        for &c in &cells {
            if let Some(run) = (0..s.runs).find(|&run| !seen.contains_key(&(c, run))) {
                return Err((
                    0,
                    format!(
                        "no record of cell {c} run {run}: a unit of test {t} holds {} cells x {} runs = {} records, this one {}",
                        cells.len(),
                        s.runs,
                        cells.len() * s.runs,
                        seen.len()
                    ),
                ));
            }
        }
        // With one test set the units are (class, look) in order: the unit's class
        // is known.
        let classes = s.classes.len() + s.confusers.len();
        if s.tests.len() == 1 && self.units.is_multiple_of(classes) && self.units >= classes {
            let want = u / (self.units / classes);
            if r0.true_class != want {
                return Err((
                    l0,
                    format!(
                        "true_class {}, but unit {u} is a look of class {want} ({} looks per class)",
                        r0.true_class,
                        self.units / classes
                    ),
                ));
            }
        }
        Ok(())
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
    confusers: &'a [TargetModel],
    /// Per cell, where its accept decision comes from.
    accept: Vec<Accept>,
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
    /// `confusers` (not in the packs) add test images of their own, after the
    /// library's.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: Kind,
        targets: &'a [TargetModel],
        confusers: &'a [TargetModel],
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
        let mut cells = cells;
        let mut accept = Vec::new();
        for c in &mut cells {
            let (Some(p), Some(v)) = (packs.get(c.pack), views.get(c.pack)) else {
                return Err(bad("cell refers to a missing pack".into()));
            };
            let (nb, nc) = (v.n_bins(), v.n_classes());
            let (mode, values) = match (&p.thresholds, p.no_reject) {
                (_, true) => (Accept::All, None),
                (Some(cal), false) => match cal.table(c.algorithm) {
                    Some(t) if t.n_bins != nb || t.n_classes != nc => {
                        return Err(bad(format!(
                            "pack {}: {} thresholds for {} bins x {} classes, the pack has {nb} x {nc}",
                            p.label, c.algorithm, t.n_bins, t.n_classes
                        )));
                    }
                    Some(t) => (Accept::Host(t.clone()), Some(t.values.clone())),
                    None => (Accept::All, None),
                },
                (None, false) => {
                    let vals: Vec<Option<i64>> =
                        (0..nb * nc).map(|i| v.threshold(c.algorithm, i / nc, i % nc)).collect();
                    if vals.iter().all(Option::is_none) {
                        (Accept::All, None)
                    } else {
                        (Accept::Core, Some(vals.iter().map(|t| t.unwrap_or(i64::MAX)).collect()))
                    }
                }
            };
            c.thresholds = values;
            accept.push(mode);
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
            for c in 0..targets.len() + confusers.len() {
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
            confusers: confusers.iter().map(|t| t.name.clone()).collect(),
        };
        Ok(Self {
            kind,
            targets,
            confusers,
            accept,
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
        let target = match c.checked_sub(self.targets.len()) {
            Some(j) => &self.confusers[j],
            None => &self.targets[c],
        };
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
                let declared = usize::from(d.class);
                let accepted = match &self.accept[ci] {
                    Accept::All => true,
                    Accept::Core => d.accepted(),
                    Accept::Host(t) => {
                        let score = d.scores().get(declared).map_or(i64::MAX, |s| s.score);
                        t.accepts(usize::from(d.bin), declared, score, 1.0)
                    }
                };
                out.push(EvalRecord {
                    cell: ci,
                    run,
                    true_class: c,
                    true_name: target.name.clone(),
                    az_deg: Fixed(az),
                    est_pose_deg: Fixed(est),
                    declared_class: declared,
                    declared_name: self.spec.classes.get(declared).cloned().unwrap_or_default(),
                    bin: d.bin,
                    zero_image: u8::from(d.zero_image()),
                    saturated: frame.saturated,
                    scores: Spaced(d.scores().iter().map(|s| s.score).collect()),
                    shifts: Spaced(d.scores().iter().map(|s| Shift::from(s.shift)).collect()),
                    accepted: u8::from(accepted),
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
            thresholds: None,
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
            confusers: Vec::new(),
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
            "unit,cell,run,true_class,true_name,az_deg,est_pose_deg,declared_class,declared_name,bin,zero_image,saturated,scores,shifts,accepted"
        );
    }
}
