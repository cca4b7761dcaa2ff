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

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use host_gen::geometry::{Look, Plane};
use host_gen::ig::{IgParams, Point, Value};
use host_gen::image::Image;
use host_gen::io::atomic::write_atomic;
use host_gen::sim::{Mode, speckle::derive_seed};
use host_gen::source::{ImageSource, TargetModel, azimuths};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::study::{Planned, Study};
use crate::error::{Error, Result};
use crate::job::{Finished, Job, JobMeta, Kind, UnitCheck};
use crate::plan::{StudyOptions, sal_source};
use crate::record::{Field, Fixed, Spaced};
use crate::stats::{mean_std, pearson, spearman};

/// The correlation study.
pub struct Correlation;

impl Study for Correlation {
    fn kind(&self) -> Kind {
        Kind::Correlation
    }

    fn title(&self) -> &'static str {
        "IG / SAL similarity (study Sections 4.2.3-4.2.5)"
    }

    fn notes(&self) -> &'static str {
        "Pearson between IG and SAL images of the same look, and Spearman between their rank vectors."
    }

    fn plan<'a>(&self, targets: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        let (sa, step, size) = if o.full {
            (80, 4.0, "full (SA 80, az 0:4:356, 5 targets)")
        } else {
            (20, 8.0, "default (SA 20, az 0:8:352, 5 targets)")
        };
        let job = CorrelationJob::new(targets, 17.0, step, sa, o.seed, size, o.progress)?;
        Ok(Planned::Job(Box::new(job)))
    }

    fn unit_check(&self, meta: &JobMeta, job_json: &Path) -> Result<Box<dyn UnitCheck>> {
        let spec: CorrelationSpec = meta.spec(job_json)?;
        Ok(Box::new(CorrelationCheck(spec)))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        correlation_report(out, fin, self.title(), json)
    }
}

/// The IG variants compared, in report order.
pub const VARIANTS: [(&str, Value, Plane, Point); 5] = [
    ("amplitude", Value::Amplitude, Plane::Slant, Point::Hit),
    ("sum-slant-hit", Value::Sum, Plane::Slant, Point::Hit),
    ("sum-slant-center", Value::Sum, Plane::Slant, Point::Center),
    ("sum-ground-hit", Value::Sum, Plane::Ground, Point::Hit),
    ("sum-ground-center", Value::Sum, Plane::Ground, Point::Center),
];

/// The IG source of variant `v` of [`VARIANTS`].
pub fn variant_source(v: &(&str, Value, Plane, Point)) -> ImageSource {
    let &(_, value, plane, point) = v;
    ImageSource::Ig(IgParams {
        value,
        plane,
        point,
        ..IgParams::default()
    })
}

/// One look whose images are formed: class, azimuth, seed of the SAL speckle.
#[derive(Clone, Copy, Debug)]
pub struct LookSeed {
    /// Class index.
    pub class: usize,
    /// Azimuth, degrees.
    pub az_deg: f64,
    /// Seed of the SAL image.
    pub seed: u64,
}

/// Forms, in parallel, the SAL image (`sal`) and the image of each of `igs` for every
/// look at elevation `el`.
pub fn form_images(
    targets: &[TargetModel],
    looks: &[LookSeed],
    el: f64,
    sal: &ImageSource,
    igs: &[ImageSource],
    progress: bool,
    what: &str,
) -> Result<Vec<(Image, Vec<Image>)>> {
    let bar = host_gen::io::progress::bar(progress, looks.len() as u64, what);
    let imgs: Vec<Result<(Image, Vec<Image>)>> = looks
        .par_iter()
        .map(|l| {
            let t = targets
                .get(l.class)
                .ok_or_else(|| Error::Study(format!("correlation: class {} out of range", l.class)))?;
            let look = Look::new(l.az_deg, el);
            let s = t.image(sal, look, l.seed)?;
            let ig = igs
                .iter()
                .map(|src| t.image(src, look, 0))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            bar.inc(1);
            Ok((s, ig))
        })
        .collect();
    bar.finish_and_clear();
    imgs.into_iter().collect()
}

/// Pearson between each of `igs` and `sal` (0 where undefined).
pub fn pearsons(sal: &Image, igs: &[Image]) -> Vec<f64> {
    igs.iter()
        .map(|ig| pearson(&ig.data, &sal.data).unwrap_or(0.0))
        .collect()
}

/// The correlation job.
pub struct CorrelationJob {
    spec: CorrelationSpec,
    /// `[class][look]` SAL images.
    sal: Vec<Vec<Image>>,
    /// `[variant][class][look]` IG images.
    ig: Vec<Vec<Vec<Image>>>,
}

/// What the correlation report needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrelationSpec {
    /// Class names.
    pub classes: Vec<String>,
    /// Elevation, degrees.
    pub el_deg: f64,
    /// Azimuths, degrees.
    pub az_deg: Vec<f64>,
    /// Speckle looks of the SAL images.
    pub sa: usize,
    /// Base seed.
    pub seed: u64,
    /// The size that ran.
    pub size: String,
    /// IG variant names.
    pub variants: Vec<String>,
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
    ) -> Result<Self> {
        let az = azimuths(az_step);
        let looks: Vec<LookSeed> = (0..targets.len())
            .flat_map(|c| {
                az.iter().enumerate().map(move |(k, &a)| LookSeed {
                    class: c,
                    az_deg: a,
                    seed: derive_seed(derive_seed(seed, c as u64), k as u64),
                })
            })
            .collect();
        let igs: Vec<ImageSource> = VARIANTS.iter().map(variant_source).collect();
        let imgs = form_images(
            targets,
            &looks,
            el,
            &sal_source(Mode::Sal, sa, 0.0),
            &igs,
            progress,
            "IG + SAL images",
        )?;
        let n = targets.len();
        let mut sal = vec![Vec::new(); n];
        let mut ig = vec![vec![Vec::new(); n]; VARIANTS.len()];
        for ((s, v), l) in imgs.into_iter().zip(&looks) {
            sal[l.class].push(s);
            for (vi, im) in v.into_iter().enumerate() {
                ig[vi][l.class].push(im);
            }
        }
        let spec = CorrelationSpec {
            classes: targets.iter().map(|t| t.name.clone()).collect(),
            el_deg: el,
            az_deg: az,
            sa,
            seed,
            size: size.to_string(),
            variants: VARIANTS.iter().map(|v| v.0.to_string()).collect(),
        };
        Ok(Self { spec, sal, ig })
    }

    fn rank_vector(images: &[Vec<Image>], a: &Image) -> Vec<f64> {
        images
            .iter()
            .flatten()
            .map(|b| pearson(&a.data, &b.data).unwrap_or(0.0))
            .collect()
    }
}

/// What a correlation record holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Row {
    /// Per variant the IG / SAL Pearson, then per variant the rank-vector Spearman.
    #[serde(rename = "look")]
    Look,
    /// The look's SAL similarity row (Pearson against every look of every target).
    #[serde(rename = "simrow-sal")]
    SimrowSal,
    /// The look's IG (amplitude) similarity row.
    #[serde(rename = "simrow-ig")]
    SimrowIg,
}

impl Field for Row {
    fn write(&self, out: &mut String) {
        out.push_str(match self {
            Row::Look => "look",
            Row::SimrowSal => "simrow-sal",
            Row::SimrowIg => "simrow-ig",
        });
    }
    fn parse(s: &str) -> Option<Self> {
        [Row::Look, Row::SimrowSal, Row::SimrowIg].into_iter().find(|r| {
            let mut t = String::new();
            r.write(&mut t);
            t == s
        })
    }
}

crate::csv_record! {
    /// One record of the correlation job: a `look` record per unit, then its two
    /// similarity rows.
    pub struct CorrelationRecord {
        /// What the values are.
        pub record: Row,
        /// Class index.
        pub class: usize,
        /// Azimuth, degrees.
        pub az_deg: Fixed<3>,
        /// The values.
        pub values: Spaced<Fixed<5>>,
    }
}

impl Job for CorrelationJob {
    type Record = CorrelationRecord;
    type Spec = CorrelationSpec;

    fn meta(&self) -> JobMeta<CorrelationSpec> {
        let units = self.spec.classes.len() * self.spec.az_deg.len();
        JobMeta::new::<CorrelationRecord>(Kind::Correlation, units, self.spec.clone())
    }

    fn run_unit(&self, u: usize) -> Result<Vec<CorrelationRecord>> {
        let n_az = self.spec.az_deg.len();
        let (c, k) = (u / n_az.max(1), u % n_az.max(1));
        let s = self
            .sal
            .get(c)
            .and_then(|v| v.get(k))
            .ok_or_else(|| Error::Study(format!("correlation: unit {u} out of range")))?;
        let sal_rank = Self::rank_vector(&self.sal, s);
        let igs: Vec<Image> = self.ig.iter().map(|v| v[c][k].clone()).collect();
        let mut vals = pearsons(s, &igs);
        for vi in 0..VARIANTS.len() {
            let ig_rank = Self::rank_vector(&self.ig[vi], &self.ig[vi][c][k]);
            vals.push(spearman(&sal_rank, &ig_rank).unwrap_or(0.0));
        }
        let fixed = |v: Vec<f64>| Spaced(v.into_iter().map(Fixed).collect());
        let az = Fixed(self.spec.az_deg[k]);
        let ig_rank = Self::rank_vector(&self.ig[0], &self.ig[0][c][k]);
        let rec = |record, values| CorrelationRecord {
            record,
            class: c,
            az_deg: az,
            values,
        };
        Ok(vec![
            rec(Row::Look, fixed(vals)),
            rec(Row::SimrowSal, fixed(sal_rank)),
            rec(Row::SimrowIg, fixed(ig_rank)),
        ])
    }
}

/// The check of a correlation job's units: unit `u` is look `u % looks` of class
/// `u / looks`, and holds its `look` record (a Pearson and a Spearman per variant),
/// then its SAL and IG similarity rows (one value per look of every class), in
/// that order.
struct CorrelationCheck(CorrelationSpec);

impl UnitCheck for CorrelationCheck {
    fn check_unit(&self, u: usize, rows: &[crate::record::CsvRow]) -> std::result::Result<(), (usize, String)> {
        use crate::record::Record as _;
        let s = &self.0;
        let n_az = s.az_deg.len().max(1);
        let (c, az) = (u / n_az, s.az_deg.get(u % n_az).copied().unwrap_or(f64::NAN));
        let kinds = [Row::Look, Row::SimrowSal, Row::SimrowIg];
        let lens = [
            2 * s.variants.len(),
            s.classes.len() * s.az_deg.len(),
            s.classes.len() * s.az_deg.len(),
        ];
        for (i, (line, fields)) in rows.iter().enumerate() {
            let rest: Vec<&str> = fields.iter().skip(1).map(String::as_str).collect();
            let r = CorrelationRecord::parse_fields(&rest).map_err(|e| (*line, e.to_string()))?;
            let mut want = String::new();
            match kinds.get(i) {
                None => {
                    return Err((
                        *line,
                        "a fourth record (a unit holds look, simrow-sal, simrow-ig)".into(),
                    ));
                }
                Some(k) if *k != r.record => {
                    k.write(&mut want);
                    return Err((*line, format!("record {i} of the unit is not {want:?}")));
                }
                Some(_) => {}
            }
            if r.class != c || (r.az_deg.0 - az).abs() > 5e-4 {
                return Err((
                    *line,
                    format!(
                        "class {} az_deg {}, but the unit is class {c} az {az:.3}",
                        r.class, r.az_deg.0
                    ),
                ));
            }
            if r.values.0.len() != lens[i] {
                return Err((*line, format!("{} values, expected {}", r.values.0.len(), lens[i])));
            }
        }
        if rows.len() < kinds.len() {
            return Err((
                0,
                format!("{} records, a unit holds 3 (look, simrow-sal, simrow-ig)", rows.len()),
            ));
        }
        Ok(())
    }
}

/// The correlation study's report.
pub fn correlation_report(out: &Path, fin: &Finished, title: &str, json: bool) -> Result<()> {
    let spec: CorrelationSpec = fin.spec()?;
    let (classes, variants, az) = (&spec.classes, &spec.variants, &spec.az_deg);
    let nv = variants.len();
    // per class, per variant: pearson and spearman per look
    let mut pear = vec![vec![Vec::new(); nv]; classes.len()];
    let mut spear = vec![vec![Vec::new(); nv]; classes.len()];
    let mut sim_sal: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    let mut sim_ig: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for (u, r) in fin.records::<CorrelationRecord>()? {
        let c = r.class;
        if c >= classes.len() {
            return Err(Error::Study(format!(
                "{}: class {c} outside the job's {} classes",
                fin.dir.join("results.csv").display(),
                classes.len()
            )));
        }
        let vals: Vec<f64> = r.values.0.iter().map(|x| x.0).collect();
        let k = u % az.len().max(1);
        match r.record {
            Row::Look if vals.len() == 2 * nv => {
                for v in 0..nv {
                    pear[c][v].push((az[k], vals[v]));
                    spear[c][v].push((az[k], vals[nv + v]));
                }
            }
            Row::Look => {}
            Row::SimrowSal => {
                sim_sal.insert((c, k), vals);
            }
            Row::SimrowIg => {
                sim_ig.insert((c, k), vals);
            }
        }
    }
    let mut md = format!(
        "# {title}\n\nSize that ran: {}. SAL images at SA {}, elevation {} degrees, {} looks per target.\n\n",
        spec.size,
        spec.sa,
        spec.el_deg,
        az.len()
    );
    md.push_str("## Pearson between IG and SAL images of the same look (Figs 4.24, 4.27)\n\n| target |");
    for v in variants {
        let _ = write!(md, " {v} mean (min) |");
    }
    md.push_str(&format!("\n|---|{}\n", "---|".repeat(nv)));
    let mut csv = String::from("target,variant,pearson_mean,pearson_min,spearman_mean,spearman_min\n");
    let mut overall = vec![Vec::new(); nv];
    let mut overall_s = vec![Vec::new(); nv];
    for (c, name) in classes.iter().enumerate() {
        let _ = write!(md, "| {name} |");
        for v in 0..nv {
            let p: Vec<f64> = pear[c][v].iter().map(|x| x.1).collect();
            let s: Vec<f64> = spear[c][v].iter().map(|x| x.1).collect();
            overall[v].extend(&p);
            overall_s[v].extend(&s);
            let (pm, _) = mean_std(&p);
            let (sm, _) = mean_std(&s);
            let pmin = p.iter().copied().fold(f64::INFINITY, f64::min);
            let smin = s.iter().copied().fold(f64::INFINITY, f64::min);
            let _ = write!(md, " {pm:.4} ({pmin:.4}) |");
            let _ = writeln!(csv, "{name},{},{pm:.6},{pmin:.6},{sm:.6},{smin:.6}", variants[v]);
        }
        md.push('\n');
    }
    md.push_str("\n## Spearman between SAL and IG rank vectors (Figs 4.23, 4.26)\n\n| variant | Pearson mean | Spearman mean | Spearman min |\n|---|---|---|---|\n");
    let mut headline = serde_json::Map::new();
    for v in 0..nv {
        let (pm, _) = mean_std(&overall[v]);
        let (sm, _) = mean_std(&overall_s[v]);
        let smin = overall_s[v].iter().copied().fold(f64::INFINITY, f64::min);
        let _ = writeln!(md, "| {} | {pm:.4} | {sm:.4} | {smin:.4} |", variants[v]);
        headline.insert(
            variants[v].clone(),
            serde_json::json!({"pearson_mean": pm, "spearman_mean": sm, "spearman_min": smin}),
        );
        eprintln!(
            "{:<18} IG/SAL Pearson mean {pm:.4}, rank-vector Spearman mean {sm:.4}",
            variants[v]
        );
    }
    write_atomic(&out.join("correlation.csv"), csv.as_bytes())?;
    md.push_str("\n## Figures\n\n");
    for (v, name) in variants.iter().enumerate().take(2) {
        let series: Vec<(String, Vec<(f64, f64)>)> = classes
            .iter()
            .enumerate()
            .map(|(c, n)| (n.clone(), pear[c][v].clone()))
            .collect();
        let file = format!("pearson_per_look_{name}.png");
        crate::plot::line_chart(
            &out.join(&file),
            &format!("Pearson(IG {name}, SAL) per look"),
            "azimuth (deg)",
            "Pearson",
            &series,
            crate::plot::YRange::Unit,
        )?;
        let _ = writeln!(md, "![{name}]({file})\n");
    }
    // Similarity matrices of the first target against three targets (Fig 4.22).
    let n_az = az.len();
    for (domain, rows) in [("sal", &sim_sal), ("ig", &sim_ig)] {
        for other in [0usize, 2, 3].into_iter().filter(|&o| o < classes.len()) {
            let mut vals = Vec::with_capacity(n_az * n_az);
            for i in 0..n_az {
                let row = rows.get(&(0, i)).cloned().unwrap_or_default();
                for j in 0..n_az {
                    vals.push(row.get(other * n_az + j).copied().unwrap_or(0.0));
                }
            }
            let labels: Vec<String> = az.iter().map(|a| format!("{a:.0}")).collect();
            let file = format!("similarity_{domain}_{}_{}.png", classes[0], classes[other]);
            crate::plot::heatmap(
                &out.join(&file),
                &format!(
                    "{} similarity {} vs {}",
                    domain.to_uppercase(),
                    classes[0],
                    classes[other]
                ),
                (
                    &format!("{} look azimuth (deg)", classes[0]),
                    &format!("{} look azimuth (deg)", classes[other]),
                ),
                &labels,
                &labels,
                &vals,
                2,
            )?;
            let _ = writeln!(md, "![{file}]({file})");
        }
    }
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    eprintln!("report: {}", out.join("report.md").display());
    if json {
        crate::error::print_stdout(
            serde_json::json!({"kind": "correlation", "variants": headline, "out": out.display().to_string()}),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::{Shard, run};

    #[test]
    fn the_unit_check_takes_what_the_job_writes_and_refuses_a_record_short() {
        let t = vec![TargetModel::new(
            "avalon",
            &host_gen::targets::builtin("avalon").unwrap(),
        )];
        let job = CorrelationJob::new(&t, 17.0, 120.0, 1, 1, "tiny", false).unwrap();
        let d = std::env::temp_dir().join(format!("fs-corr-check-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let fin = run(&job, Shard::ALL, &d, false).unwrap().unwrap();
        let check = Correlation.unit_check(&fin.meta, &d.join("job.json")).unwrap();
        fin.check(&*check).unwrap();
        let lines: Vec<&str> = fin.csv.lines().collect();
        let with = |lines: &[&str]| Finished {
            meta: fin.meta.clone(),
            csv: lines.iter().map(|l| format!("{l}\n")).collect(),
            dir: d.clone(),
        };
        let e = with(&lines[..lines.len() - 1]).check(&*check).unwrap_err().to_string();
        assert!(e.contains("unit 2: 2 records, a unit holds 3"), "{e}");
        let mut swapped = lines.clone();
        swapped.swap(2, 3);
        let e = with(&swapped).check(&*check).unwrap_err().to_string();
        assert!(
            e.contains("line 3: unit 0: record 1 of the unit is not \"simrow-sal\""),
            "{e}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
