//! Speckle averaging (the study's Figs 4.8-4.10): the SA sweep on SAL, templates
//! from SAL at the same SA. Its report is the eval report and the pixel variation
//! of quantized levels against SA (Fig 4.10).

use std::fmt::Write as _;
use std::path::Path;

use atr_model::units::PoseDegrees;
use host_gen::io::atomic::write_atomic;
use host_gen::sensor::{Gain, to_u16};
use host_gen::sim::Mode;
use host_gen::source::TargetModel;

use super::study::{Planned, Study};
use crate::error::{Error, Result};
use crate::eval::{EvalSpec, test_seed};
use crate::factors::Factors;
use crate::job::{Finished, Kind};
use crate::plan::{Plan, StudyOptions, build_packs, ig_source, report_targets, sal_source, test_set};
use crate::report::{CellSummary, append_report, print_eval, write_eval_report};
use crate::stats::mean_std;

/// The speckle study.
pub struct Speckle;

impl Study for Speckle {
    fn kind(&self) -> Kind {
        Kind::Speckle
    }

    fn title(&self) -> &'static str {
        "Speckle averaging (study Figs 4.8-4.10)"
    }

    fn notes(&self) -> &'static str {
        "Templates and test images at the same SA; F1 against pose error per SA."
    }

    fn plan<'a>(&self, t: &'a [TargetModel], o: &StudyOptions) -> Result<Planned<'a>> {
        let (nqs, bins, errs, sas): (&[u8], &[f64], &[f64], &[usize]) = if o.full {
            (
                &[2, 4, 8, 16],
                &[10.0, 20.0, 40.0],
                &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0],
                &[1, 2, 5, 20, 40, 80],
            )
        } else {
            (&[2, 4], &[10.0], &[0.0, 4.0], &[1, 5, 20])
        };
        let mut plan = Plan::empty(o.runs(2), o.seed);
        for &sa in sas {
            let src = sal_source(Mode::Sal, sa, 0.0);
            let range = plan.add_packs(build_packs(
                t,
                &src,
                &format!("sal-sa{sa}"),
                nqs,
                bins,
                1,
                o.seed,
                o.progress,
                o.pack_cache.as_deref(),
            )?);
            let factors = Factors {
                sa: Some(sa),
                ..Factors::default()
            };
            plan.add_test(test_set(&format!("sal-sa{sa}"), src, factors), range, errs);
        }
        let size = if o.full {
            "full (SA 1,2,5,20,40,80 x nQ 2,4,8,16 x bin 10,20,40 x pose error 0:2:10)"
        } else {
            "default (SA 1,5,20 x nQ 2,4 x bin 10 x pose error 0,4)"
        };
        plan.size = size.into();
        Ok(Planned::Eval(plan))
    }

    fn report(&self, out: &Path, fin: &Finished, json: bool) -> Result<()> {
        let r = write_eval_report(out, fin, self.title(), self.notes())?;
        let targets = report_targets(fin, &r.spec.classes)?;
        append_report(out, &pixel_cv_section(out, &r.spec, &r.sums, &targets)?)?;
        print_eval(out, fin.meta.kind, &r, None, json)?;
        Ok(())
    }
}

/// The speckle study's pixel statistics (the study's Fig 4.10): for each SA level and
/// nQ, the mean over on-target pixels of the coefficient of variation (sd / mean) of
/// a pixel's quantized level across 10 speckle realisations (aligned by the true
/// pose, quantized by atr-core). On-target pixels are those the IG image of the same
/// look puts above the quantization floor. The images are regenerated from the job's
/// seed, so a merged run writes the same section. (The study writes c_v as mean / sd;
/// this is its reciprocal, the usual definition, where lower means steadier.)
/// `targets` are the job's classes ([`crate::plan::report_targets`]).
pub fn pixel_cv_section(out: &Path, spec: &EvalSpec, sums: &[CellSummary], targets: &[TargetModel]) -> Result<String> {
    let mut sas: Vec<usize> = sums.iter().filter_map(|s| s.factors.sa).collect();
    sas.sort_unstable();
    sas.dedup();
    let nqs = [2u8, 4, 8, 16];
    let looks = [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0];
    let trials = 10;
    let floor = atr_model::units::floor_ratio_q32(20.0);
    let mut csv = String::from("sa,nq,pixel_cv\n");
    let mut series: Vec<(String, Vec<(f64, f64)>)> = nqs.iter().map(|q| (format!("nQ={q}"), Vec::new())).collect();
    for &sa in &sas {
        let src = sal_source(Mode::Sal, sa, 0.0);
        let mut cv_sum = vec![0.0; nqs.len()];
        let mut n_px = 0usize;
        for (c, t) in targets.iter().enumerate() {
            for (k, &az) in looks.iter().enumerate() {
                let look = host_gen::geometry::Look::new(az, 15.0);
                let pose = atr_core::Pose::from_degrees(az)
                    .ok_or_else(|| Error::Study(format!("speckle: look azimuth {az} is not finite")))?;
                let align = |img: &host_gen::image::Image| {
                    let f = to_u16(img, Gain::Peak);
                    let mut a = vec![0u16; f.pixels.len()];
                    atr_core::align::align(&f.pixels, img.rows, img.cols, pose, &mut a);
                    a
                };
                let ig = align(&t.image(&ig_source(), look, 0)?);
                let mut mask = vec![0u8; ig.len()];
                atr_core::quantize::quantize(&ig, 2, floor, &mut mask);
                let frames: Vec<Vec<u16>> = (0..trials)
                    .map(|r| {
                        t.image(&src, look, test_seed(spec.seed ^ 0xc0, c, k, r))
                            .map(|im| align(&im))
                    })
                    .collect::<std::result::Result<_, _>>()?;
                for (qi, &nq) in nqs.iter().enumerate() {
                    let levels: Vec<Vec<u8>> = frames
                        .iter()
                        .map(|f| {
                            let mut l = vec![0u8; f.len()];
                            atr_core::quantize::quantize(f, nq, floor, &mut l);
                            l
                        })
                        .collect();
                    for p in (0..mask.len()).filter(|&p| mask[p] == 2) {
                        let v: Vec<f64> = levels.iter().map(|l| f64::from(l[p])).collect();
                        let (m, sd) = mean_std(&v);
                        cv_sum[qi] += if m > 0.0 { sd / m } else { 0.0 };
                        if qi == 0 {
                            n_px += 1;
                        }
                    }
                }
            }
        }
        for (qi, &nq) in nqs.iter().enumerate() {
            let cv = cv_sum[qi] / n_px.max(1) as f64;
            let _ = writeln!(csv, "{sa},{nq},{cv:.6}");
            series[qi].1.push((sa as f64, cv));
        }
    }
    write_atomic(&out.join("pixel_cv.csv"), csv.as_bytes())?;
    crate::plot::line_chart(
        &out.join("pixel_cv.png"),
        "Pixel coefficient of variation of quantized levels (Fig 4.10)",
        "SA (looks averaged)",
        "mean sd/mean over on-target pixels",
        &series,
        crate::plot::YRange::Fit,
    )?;
    let mut md = String::from(
        "\n## Pixel variation against SA (Fig 4.10)\n\nMean coefficient of variation (sd / mean) of an on-target pixel's quantized level over 10 speckle realisations, 5 targets x 8 looks at el 15.\n\n| SA |",
    );
    for q in nqs {
        let _ = write!(md, " nQ {q} |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(nqs.len()));
    for (si, sa) in sas.iter().enumerate() {
        let _ = write!(md, "| {sa} |");
        for s in &series {
            let _ = write!(md, " {:.4} |", s.1[si].1);
        }
        md.push('\n');
    }
    md.push_str("\n![pixel cv](pixel_cv.png)\n");
    Ok(md)
}
