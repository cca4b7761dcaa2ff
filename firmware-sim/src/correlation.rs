//! The IG / SAL similarity study (the study's Sections 4.2.3-4.2.5, Figs 4.22-4.27):
//! per look, the Pearson correlation between each IG variant and the SAL image of
//! the same look, and the Spearman correlation between the rank vectors of
//! similarities (one look against every look of every target) in the SAL domain and
//! in the IG domain.
//!
//! IG variants: `amplitude` (DESIGN default: PSF-weighted amplitude at hit points in
//! the slant plane), and the study's sum of fc with {slant, ground} plane x {hit,
//! centre} point (`sum-ground-center` is the study's first IG, `sum-slant-hit` its
//! slant-plane improvement). Every image is formed once when the job is built (each
//! shard forms them all: a rank vector needs every image); units are looks.

use host_gen::geometry::{Look, Plane};
use host_gen::ig::{IgParams, Point, Value};
use host_gen::image::Image;
use host_gen::sim::{Mode, speckle::derive_seed};
use host_gen::source::{ImageSource, TargetModel, azimuths};
use rayon::prelude::*;

use crate::job::{Job, JobMeta};
use crate::stats::{pearson, spearman};

/// The IG variants compared, in report order.
pub const VARIANTS: [(&str, Value, Plane, Point); 5] = [
    ("amplitude", Value::Amplitude, Plane::Slant, Point::Hit),
    ("sum-slant-hit", Value::Sum, Plane::Slant, Point::Hit),
    ("sum-slant-center", Value::Sum, Plane::Slant, Point::Center),
    ("sum-ground-hit", Value::Sum, Plane::Ground, Point::Hit),
    ("sum-ground-center", Value::Sum, Plane::Ground, Point::Center),
];

/// The correlation job.
pub struct CorrelationJob {
    classes: Vec<String>,
    az: Vec<f64>,
    el: f64,
    sa: usize,
    seed: u64,
    size: String,
    /// `[class][look]` SAL images.
    sal: Vec<Vec<Image>>,
    /// `[variant][class][look]` IG images.
    ig: Vec<Vec<Vec<Image>>>,
}

impl CorrelationJob {
    /// Forms every image: `targets` at elevation `el`, azimuths `0:az_step:360`,
    /// SAL with `sa` looks.
    pub fn new(
        targets: &[TargetModel],
        el: f64,
        az_step: f64,
        sa: usize,
        seed: u64,
        size: &str,
        progress: bool,
    ) -> Result<Self, String> {
        let az = azimuths(az_step);
        let sal_src = crate::studies::sal_source(Mode::Sal, sa, 0.0);
        let jobs: Vec<(usize, usize)> = (0..targets.len())
            .flat_map(|c| (0..az.len()).map(move |k| (c, k)))
            .collect();
        let bar = host_gen::io::progress::bar(progress, jobs.len() as u64, "IG + SAL images");
        let imgs: Vec<Result<(Image, Vec<Image>), String>> = jobs
            .par_iter()
            .map(|&(c, k)| {
                let look = Look::new(az[k], el);
                let s = targets[c]
                    .image(&sal_src, look, derive_seed(derive_seed(seed, c as u64), k as u64))
                    .map_err(|e| e.to_string())?;
                let ig = VARIANTS
                    .iter()
                    .map(|&(_, value, plane, point)| {
                        let p = IgParams {
                            value,
                            plane,
                            point,
                            ..IgParams::default()
                        };
                        targets[c].image(&ImageSource::Ig(p), look, 0)
                    })
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| e.to_string())?;
                bar.inc(1);
                Ok((s, ig))
            })
            .collect();
        bar.finish_and_clear();
        let n = targets.len();
        let mut sal = vec![Vec::new(); n];
        let mut ig = vec![vec![Vec::new(); n]; VARIANTS.len()];
        for (r, &(c, _)) in imgs.into_iter().zip(&jobs) {
            let (s, v) = r?;
            sal[c].push(s);
            for (vi, im) in v.into_iter().enumerate() {
                ig[vi][c].push(im);
            }
        }
        Ok(Self {
            classes: targets.iter().map(|t| t.name.clone()).collect(),
            az,
            el,
            sa,
            seed,
            size: size.to_string(),
            sal,
            ig,
        })
    }

    fn rank_vector(images: &[Vec<Image>], a: &Image) -> Vec<f64> {
        images
            .iter()
            .flatten()
            .map(|b| pearson(&a.data, &b.data).unwrap_or(0.0))
            .collect()
    }
}

/// The CSV header: a `look` record per unit, then `simrow` records.
pub const HEADER: [&str; 5] = ["unit", "record", "class", "az_deg", "values"];

impl Job for CorrelationJob {
    fn meta(&self) -> JobMeta {
        JobMeta {
            kind: "correlation".into(),
            units: self.classes.len() * self.az.len(),
            header: HEADER.iter().map(|s| s.to_string()).collect(),
            spec: serde_json::json!({
                "classes": self.classes, "el_deg": self.el, "az_deg": self.az, "sa": self.sa, "seed": self.seed,
                "size": self.size, "variants": VARIANTS.iter().map(|v| v.0).collect::<Vec<_>>(),
            }),
        }
    }

    fn run_unit(&self, u: usize) -> Result<Vec<Vec<String>>, String> {
        let n_az = self.az.len();
        let (c, k) = (u / n_az, u % n_az);
        let s = self.sal.get(c).and_then(|v| v.get(k)).ok_or("unit out of range")?;
        let sal_rank = Self::rank_vector(&self.sal, s);
        let mut vals = Vec::new();
        for vi in 0..VARIANTS.len() {
            vals.push(pearson(&self.ig[vi][c][k].data, &s.data).unwrap_or(0.0));
        }
        for vi in 0..VARIANTS.len() {
            let ig_rank = Self::rank_vector(&self.ig[vi], &self.ig[vi][c][k]);
            vals.push(spearman(&sal_rank, &ig_rank).unwrap_or(0.0));
        }
        let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:.5}")).collect::<Vec<_>>().join(" ");
        let az = format!("{:.3}", self.az[k]);
        let ig_rank = Self::rank_vector(&self.ig[0], &self.ig[0][c][k]);
        Ok(vec![
            vec!["look".into(), c.to_string(), az.clone(), fmt(&vals)],
            vec!["simrow-sal".into(), c.to_string(), az.clone(), fmt(&sal_rank)],
            vec!["simrow-ig".into(), c.to_string(), az, fmt(&ig_rank)],
        ])
    }
}
