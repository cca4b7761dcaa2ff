//! IG collection against SAL image collection for a 180-look sweep (the study's
//! Table 4.4): wall-clock seconds per target, one thread and all threads, units run
//! one at a time so they do not share the machine. Timing is the one result that is
//! not reproducible bit for bit; the report says so.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use host_gen::ig::{IgParams, ig_sweep};
use host_gen::io::atomic::write_atomic;
use host_gen::sim::SalParams;
use host_gen::source::{TargetModel, azimuths};
use serde::{Deserialize, Serialize};

use super::study::{Planned, Study};
use crate::error::{Error, Result};
use crate::job::{Finished, Job, JobMeta, Kind, UnitCheck};
use crate::plan::StudyOptions;
use crate::record::Fixed;

/// The timing study.
pub struct Timing;

impl Study for Timing {
    fn kind(&self) -> Kind {
        Kind::Timing
    }

    fn title(&self) -> &'static str {
        "IG against SAL collection time, 180-look sweep (study Table 4.4)"
    }

    fn notes(&self) -> &'static str {
        "Wall-clock medians on this machine; not reproducible bit for bit."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        Ok(Planned::Job(Box::new(TimingJob::new(
            t,
            17.0,
            2.0,
            if o.full { 5 } else { 3 },
        ))))
    }

    fn unit_check(&self, _: &JobMeta, _: &Path) -> Result<Box<dyn UnitCheck>> {
        // One target's sweep per unit.
        Ok(Box::new(crate::job::fixed_count::<TimingRecord>(1)))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        timing_report(out, fin, self.title(), self.notes(), json)
    }
}

/// The study's Table 4.4 IG and SAL (nSA = 1) sweep times, seconds.
pub const STUDY_TABLE_4_4: [(&str, f64, f64); 5] = [
    ("avalon", 968.4599, 2727.6173),
    ("sentra", 666.8359, 1816.9010),
    ("tacoma", 708.5000, 1818.1374),
    ("camry", 565.6544, 1772.8175),
    ("mpv", 1989.5977, 3091.0246),
];

/// The timing job: one unit per target.
pub struct TimingJob<'a> {
    targets: &'a [TargetModel],
    az: Vec<f64>,
    el: f64,
    repeats: usize,
}

impl<'a> TimingJob<'a> {
    /// Sweeps of `az_step` at elevation `el`, each timed `repeats` times (median).
    pub fn new(targets: &'a [TargetModel], el: f64, az_step: f64, repeats: usize) -> Self {
        Self {
            targets,
            az: azimuths(az_step),
            el,
            repeats: repeats.max(1),
        }
    }

    fn median(mut v: Vec<f64>) -> f64 {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    }

    fn time(&self, threads: Option<usize>, f: &(dyn Fn() -> Result<()> + Sync)) -> Result<f64> {
        let mut ts = Vec::new();
        for _ in 0..self.repeats {
            let t0 = Instant::now();
            match threads {
                Some(n) => {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .map_err(|e| Error::Study(format!("timing: cannot build a thread pool: {e}")))?;
                    pool.install(f)?;
                }
                None => f()?,
            }
            ts.push(t0.elapsed().as_secs_f64());
        }
        Ok(Self::median(ts))
    }
}

crate::csv_record! {
    /// One target's sweep times.
    pub struct TimingRecord {
        /// Target name.
        pub target: String,
        /// Looks in the sweep.
        pub looks: usize,
        /// IG sweep, one thread, seconds (median).
        pub ig_1thread_s: Fixed<4>,
        /// IG sweep, all threads.
        pub ig_all_s: Fixed<4>,
        /// SAL (SA 1) sweep, one thread.
        pub sal_1thread_s: Fixed<4>,
        /// SAL sweep, all threads.
        pub sal_all_s: Fixed<4>,
        /// Threads of "all threads".
        pub threads: usize,
    }
}

/// What the timing report needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingSpec {
    /// Elevation, degrees.
    pub el_deg: f64,
    /// Looks per sweep.
    pub looks: usize,
    /// Timings per figure (the median is reported).
    pub repeats: usize,
    /// Class names.
    pub classes: Vec<String>,
}

impl Job for TimingJob<'_> {
    type Record = TimingRecord;
    type Spec = TimingSpec;

    fn meta(&self) -> JobMeta<TimingSpec> {
        let spec = TimingSpec {
            el_deg: self.el,
            looks: self.az.len(),
            repeats: self.repeats,
            classes: self.targets.iter().map(|t| t.name.clone()).collect(),
        };
        JobMeta::new::<TimingRecord>(Kind::Timing, self.targets.len(), spec)
    }

    fn parallel(&self) -> bool {
        false
    }

    fn run_unit(&self, u: usize) -> Result<Vec<TimingRecord>> {
        let t = self
            .targets
            .get(u)
            .ok_or_else(|| Error::Study(format!("timing: unit {u} out of range")))?;
        let ig = || {
            ig_sweep(t.scene(), t.mesh(), self.el, &self.az, &IgParams::default(), false)
                .map(|_| ())
                .map_err(|source| {
                    Error::from(host_gen::Error::Ig {
                        target: t.name.clone(),
                        source,
                    })
                })
        };
        let sal = || {
            t.simulator()
                .sweep(self.el, &self.az, &SalParams::sal())
                .map(|_| ())
                .map_err(|source| {
                    Error::from(host_gen::Error::Sim {
                        target: t.name.clone(),
                        source,
                    })
                })
        };
        Ok(vec![TimingRecord {
            target: t.name.clone(),
            looks: self.az.len(),
            ig_1thread_s: Fixed(self.time(Some(1), &ig)?),
            ig_all_s: Fixed(self.time(None, &ig)?),
            sal_1thread_s: Fixed(self.time(Some(1), &sal)?),
            sal_all_s: Fixed(self.time(None, &sal)?),
            threads: rayon::current_num_threads(),
        }])
    }
}

/// The timing study's report, beside the study's Table 4.4.
pub fn timing_report(out: &Path, fin: &Finished, title: &str, notes: &str, json: bool) -> Result<()> {
    let mut md = format!("# {title}\n\n{notes}\n\n");
    md.push_str(
        "| target | IG 1 thread (s) | IG all (s) | SAL SA=1 1 thread (s) | SAL all (s) | SAL/IG (1 thread) | study IG (s) | study SAL (s) | study SAL/IG |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut rows = Vec::new();
    for (_, r) in fin.records::<TimingRecord>()? {
        let name = r.target;
        let (ig1, ign, sal1, saln) = (r.ig_1thread_s.0, r.ig_all_s.0, r.sal_1thread_s.0, r.sal_all_s.0);
        let study = STUDY_TABLE_4_4.iter().find(|s| s.0 == name);
        let (sig, ssal) = study.map_or((f64::NAN, f64::NAN), |s| (s.1, s.2));
        let _ = writeln!(
            md,
            "| {name} | {ig1:.3} | {ign:.3} | {sal1:.3} | {saln:.3} | {:.2} | {sig:.0} | {ssal:.0} | {:.2} |",
            sal1 / ig1,
            ssal / sig
        );
        eprintln!(
            "{name:<8} IG {ig1:.3} s / {ign:.3} s, SAL {sal1:.3} s / {saln:.3} s (1 thread / all); SAL/IG {:.2} (study {:.2})",
            sal1 / ig1,
            ssal / sig
        );
        rows.push(serde_json::json!({"target": name, "ig_1thread_s": ig1, "ig_all_s": ign, "sal_1thread_s": sal1, "sal_all_s": saln}));
    }
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    if json {
        crate::error::print_stdout(serde_json::json!({"kind": "timing", "targets": rows}))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::{csv_text, header};

    #[test]
    fn report_reads_the_records_back_beside_table_4_4() {
        let dir = std::env::temp_dir().join(format!("fs-timing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rec = TimingRecord {
            target: "avalon".into(),
            looks: 180,
            ig_1thread_s: Fixed(1.0),
            ig_all_s: Fixed(0.5),
            sal_1thread_s: Fixed(2.0),
            sal_all_s: Fixed(1.0),
            threads: 2,
        };
        let row: Vec<String> = std::iter::once("0".to_string())
            .chain(crate::record::Record::fields(&rec))
            .collect();
        assert_eq!(row.join(","), "0,avalon,180,1.0000,0.5000,2.0000,1.0000,2");
        let spec = TimingSpec {
            el_deg: 17.0,
            looks: 180,
            repeats: 1,
            classes: vec!["avalon".into()],
        };
        let fin = Finished {
            meta: JobMeta::new::<TimingRecord>(Kind::Timing, 1, serde_json::to_value(&spec).unwrap()),
            csv: csv_text(&header::<TimingRecord>(), &[row], &dir.join("results.csv")).unwrap(),
            dir: dir.clone(),
        };
        Timing.report(&dir, &fin, false).unwrap();
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        // This machine's SAL/IG ratio 2.00 beside the study's 2727.6 / 968.5 = 2.82.
        assert!(
            md.contains("| avalon | 1.000 | 0.500 | 2.000 | 1.000 | 2.00 | 968 | 2728 | 2.82 |"),
            "{md}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
