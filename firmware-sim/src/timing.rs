//! IG collection against SAL image collection for a 180-look sweep (the study's
//! Table 4.4): wall-clock seconds per target, one thread and all threads, units run
//! one at a time so they do not share the machine. Timing is the one result that is
//! not reproducible bit for bit; the report says so.

use std::time::Instant;

use host_gen::ig::{IgParams, ig_sweep};
use host_gen::sim::SalParams;
use host_gen::source::{TargetModel, azimuths};

use crate::job::{Job, JobMeta};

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
        v[v.len() / 2]
    }

    fn time(&self, threads: Option<usize>, f: &(dyn Fn() -> Result<(), String> + Sync)) -> Result<f64, String> {
        let mut ts = Vec::new();
        for _ in 0..self.repeats {
            let t0 = Instant::now();
            match threads {
                Some(n) => {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .map_err(|e| e.to_string())?;
                    pool.install(f)?;
                }
                None => f()?,
            }
            ts.push(t0.elapsed().as_secs_f64());
        }
        Ok(Self::median(ts))
    }
}

/// The CSV header.
pub const HEADER: [&str; 8] = [
    "unit",
    "target",
    "looks",
    "ig_1thread_s",
    "ig_all_s",
    "sal_1thread_s",
    "sal_all_s",
    "threads",
];

impl Job for TimingJob<'_> {
    fn meta(&self) -> JobMeta {
        JobMeta {
            kind: "timing".into(),
            units: self.targets.len(),
            header: HEADER.iter().map(|s| s.to_string()).collect(),
            spec: serde_json::json!({ "el_deg": self.el, "looks": self.az.len(), "repeats": self.repeats,
                "classes": self.targets.iter().map(|t| t.name.clone()).collect::<Vec<_>>() }),
        }
    }

    fn parallel(&self) -> bool {
        false
    }

    fn run_unit(&self, u: usize) -> Result<Vec<Vec<String>>, String> {
        let t = self.targets.get(u).ok_or("unit out of range")?;
        let ig = || {
            ig_sweep(t.scene(), t.mesh(), self.el, &self.az, &IgParams::default(), false)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let sal = || {
            t.simulator()
                .sweep(self.el, &self.az, &SalParams::sal())
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let threads = rayon::current_num_threads();
        Ok(vec![vec![
            t.name.clone(),
            self.az.len().to_string(),
            format!("{:.4}", self.time(Some(1), &ig)?),
            format!("{:.4}", self.time(None, &ig)?),
            format!("{:.4}", self.time(Some(1), &sal)?),
            format!("{:.4}", self.time(None, &sal)?),
            threads.to_string(),
        ]])
    }
}
