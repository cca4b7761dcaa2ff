//! Point-target acceptance of the SAL and SAR image formers (`DESIGN.md` section 5,
//! imaging-notes sections 1-2): impulse-response width and sidelobes, pixel placement,
//! PFA against backprojection, and the SAR edge-of-scene loss of a plain FFT.

mod sim_common;

use glam::DVec3;
use host_gen::geometry::{ImageGrid, Look};
use host_gen::sim::backprojection::{backproject_grid, backproject_points, backproject_points_direct};
use host_gen::sim::pfa::Pfa;
use host_gen::sim::phase_history::{Separable, Waveform, synth_exact};
use host_gen::sim::{Mode, SalParams, Scatterer, image_from_scatterers};
use rustfft::num_complex::{Complex, Complex64};
use sim_common::{argmax, ipr, pearson, slant_point};

const RES: f64 = 0.2;
const WIDTH: f64 = 0.886 * RES;

fn unit(p: DVec3) -> Vec<(DVec3, Complex64)> {
    vec![(p, Complex::new(1.0, 0.0))]
}

fn check_ipr(label: &str, profile: &[f64], dx: f64) {
    let (w, sl) = ipr(profile, dx);
    assert!(
        (w / WIDTH - 1.0).abs() < 0.05,
        "{label}: -3 dB width {w:.4} m, expected {WIDTH:.4} m within 5%"
    );
    assert!(
        (sl + 13.26).abs() < 1.0,
        "{label}: first sidelobe {sl:.2} dB, expected -13.26 dB within 1 dB"
    );
}

#[test]
fn sal_centre_point_ipr_on_zero_padded_dft() {
    let look = Look::new(30.0, 17.0);
    let wf = Waveform::new(look, 1.5e-6, RES, 51, 51, 0.0);
    // Through the production (separable) synthesis.
    let ph = Separable::new(&[DVec3::ZERO], &[1.0], &wf).synth_unit();
    let pad = 16 * 51;
    let img = Pfa::padded(51, 51, pad, pad).form(&ph);
    let c = (pad - 1) / 2;
    let dx = RES * 51.0 / pad as f64;
    let amp: Vec<f64> = img.iter().map(|z| z.norm()).collect();
    assert!(
        (amp[c * pad + c] - 1.0).abs() < 1e-4,
        "peak {} (expected 1: unit scatterer, /N_f N_m)",
        amp[c * pad + c]
    );
    let range: Vec<f64> = (0..pad).map(|p| amp[p * pad + c]).collect();
    let cross: Vec<f64> = (0..pad).map(|q| amp[c * pad + q]).collect();
    check_ipr("SAL range", &range, dx);
    check_ipr("SAL cross-range", &cross, dx);
}

#[test]
fn sar_centre_point_ipr_by_backprojection_on_fine_cuts() {
    let look = Look::new(30.0, 17.0);
    let wf = Waveform::new(look, 0.03, RES, 51, 51, 0.0);
    let ph = synth_exact(&unit(DVec3::ZERO), &wf);
    let dx = 0.004;
    let xs: Vec<f64> = (-250..=250).map(|k| k as f64 * dx).collect();
    let range_pts: Vec<(f64, f64)> = xs.iter().map(|&x| (x, 0.0)).collect();
    let cross_pts: Vec<(f64, f64)> = xs.iter().map(|&x| (0.0, x)).collect();
    let range: Vec<f64> = backproject_points(&ph, &wf, &range_pts)
        .iter()
        .map(|z| z.norm())
        .collect();
    let cross: Vec<f64> = backproject_points(&ph, &wf, &cross_pts)
        .iter()
        .map(|z| z.norm())
        .collect();
    assert!((range[250] - 1.0).abs() < 1e-9);
    check_ipr("SAR range", &range, dx);
    check_ipr("SAR cross-range", &cross, dx);
}

#[test]
fn points_land_on_the_pixels_design_predicts_sal_and_sar() {
    let g = ImageGrid::default();
    for mode in [Mode::Sal, Mode::Sar] {
        let p = SalParams {
            seed: 3,
            ..SalParams::for_mode(mode)
        };
        for (az, r, c) in [
            (0.0, 2.0, 1.0),
            (63.0, 2.0, 1.0),
            (200.0, -3.0, 1.6),
            (300.0, 0.8, -4.2),
        ] {
            let look = Look::new(az, 17.0);
            let pos = slant_point(look, r, c);
            let img = image_from_scatterers(&[Scatterer { pos, amp: 1.0 }], look, &p).unwrap();
            let want = g.pixel_of(r, c).unwrap();
            assert_eq!(
                argmax(&img.data, img.cols),
                want,
                "{mode:?} az {az}: point at (r, c) = ({r}, {c})"
            );
        }
        // DESIGN section 2: (+2, +1) m is pixel (35, 30).
        assert_eq!(g.pixel_of(2.0, 1.0), Some((35, 30)));
        // A height moves the point z sin(th) nearer (layover), as IG does.
        let look = Look::new(0.0, 17.0);
        let pos = slant_point(look, 2.0, 1.0) + DVec3::new(0.0, 0.0, 1.0);
        let img = image_from_scatterers(&[Scatterer { pos, amp: 1.0 }], look, &p).unwrap();
        let (r, c) = look.slant(pos);
        assert_eq!(
            argmax(&img.data, img.cols),
            g.pixel_of(r, c).unwrap(),
            "{mode:?} layover"
        );
    }
}

#[test]
fn unit_scatterer_on_a_pixel_centre_has_unit_amplitude_without_speckle() {
    // SAR has no speckle: the amplitude is exactly a_i (the IG amplitude convention).
    let look = Look::new(10.0, 17.0);
    let p = SalParams::sar();
    let img = image_from_scatterers(
        &[Scatterer {
            pos: slant_point(look, 2.0, 1.0),
            amp: 0.7,
        }],
        look,
        &p,
    )
    .unwrap();
    assert!(
        (img.data[35 * 51 + 30] - 0.7).abs() < 1e-9,
        "{}",
        img.data[35 * 51 + 30]
    );
}

#[test]
fn half_pixel_offset_loses_3_9_db_per_axis() {
    let look = Look::new(0.0, 17.0);
    let wf = Waveform::new(look, 1.5e-6, RES, 51, 51, 0.0);
    let ph = synth_exact(&unit(slant_point(look, 0.1, 0.0)), &wf);
    let img = Pfa::new(51, 51).form(&ph);
    let db = 20.0 * img[25 * 51 + 25].norm().log10();
    assert!((db + 3.92).abs() < 0.05, "{db} dB");
}

/// A reproducible pseudo-random SAL scene: `n` scatterers over the whole scene with
/// heights and complex amplitudes.
fn scene(look: Look, n: usize) -> Vec<(DVec3, Complex64)> {
    let mut x = 0x1234_5678_9abc_def0u64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let (r, c, z) = (9.4 * next() - 4.7, 9.4 * next() - 4.7, 1.5 * next());
            let p = slant_point(look, r, c) + DVec3::new(0.0, 0.0, z);
            // Keep the layover inside the scene.
            let p = if look.slant(p).0.abs() < 4.9 {
                p
            } else {
                slant_point(look, r, c)
            };
            (p, Complex::from_polar(0.2 + next(), std::f64::consts::TAU * next()))
        })
        .collect()
}

#[test]
fn sal_pfa_and_backprojection_agree() {
    let look = Look::new(47.0, 17.0);
    let wf = Waveform::new(look, 1.5e-6, RES, 51, 51, 0.0);
    let pts = scene(look, 300);
    let ph = synth_exact(&pts, &wf);
    let pfa: Vec<f64> = Pfa::new(51, 51).form(&ph).iter().map(|z| z.norm()).collect();
    let bp: Vec<f64> = backproject_grid(&ph, &wf, &ImageGrid::default())
        .iter()
        .map(|z| z.norm())
        .collect();
    let r = pearson(&pfa, &bp);
    assert!(r >= 0.99, "PFA/BP correlation {r}");
    // And the separable fast path against the exact history.
    let pos: Vec<DVec3> = pts.iter().map(|p| p.0).collect();
    let amps: Vec<f64> = pts.iter().map(|p| p.1.norm()).collect();
    let sep = Separable::new(&pos, &amps, &wf).synth_unit();
    let exact_mag = synth_exact(
        &pos.iter()
            .zip(&amps)
            .map(|(&p, &a)| (p, Complex::new(a, 0.0)))
            .collect::<Vec<_>>(),
        &wf,
    );
    let a: Vec<f64> = Pfa::new(51, 51).form(&sep).iter().map(|z| z.norm()).collect();
    let b: Vec<f64> = Pfa::new(51, 51).form(&exact_mag).iter().map(|z| z.norm()).collect();
    assert!(pearson(&a, &b) > 0.9999);
    // Corner points: SAL PFA peak equals BP within 0.1 dB (no polar-format loss).
    for (r, c) in [(4.4, 4.4), (-4.4, 4.4), (4.4, -4.4), (-4.4, -4.4)] {
        let ph = synth_exact(&unit(slant_point(look, r, c)), &wf);
        let g = ImageGrid::default();
        let (i, j) = g.pixel_of(r, c).unwrap();
        let pfa = Pfa::new(51, 51).form(&ph)[i * 51 + j].norm();
        let bp = backproject_points(&ph, &wf, &[(r, c)])[0].norm();
        let d = 20.0 * (pfa / bp).log10();
        assert!(d.abs() < 0.1, "SAL corner ({r}, {c}): PFA {d:.3} dB from BP");
    }
}

/// The peak amplitude within 0.3 m of `(r, c)` on a 0.02 m grid.
fn local_peak(f: impl Fn(&[(f64, f64)]) -> Vec<Complex64>, r: f64, c: f64) -> f64 {
    let pts: Vec<(f64, f64)> = (-15..=15)
        .flat_map(|a| (-15..=15).map(move |b| (r + a as f64 * 0.02, c + b as f64 * 0.02)))
        .collect();
    f(&pts).iter().map(|z| z.norm()).fold(0.0, f64::max)
}

#[test]
fn sar_backprojection_keeps_the_scene_edge_and_plain_fft_does_not() {
    let look = Look::new(20.0, 17.0);
    let wf = Waveform::new(look, 0.03, RES, 51, 51, 0.0);
    let pad = 8 * 51;
    let fft = Pfa::padded(51, 51, pad, pad);
    let pc = (pad - 1) / 2;
    let dx = RES * 51.0 / pad as f64;
    for (r, c) in [(4.5, 4.5), (-4.5, 4.5), (4.5, -4.5), (-4.5, -4.5)] {
        let ph = synth_exact(&unit(slant_point(look, r, c)), &wf);
        let bp = local_peak(|p| backproject_points(&ph, &wf, p), r, c);
        let exact = local_peak(|p| backproject_points_direct(&ph, &wf, p), r, c);
        let d = 20.0 * (bp / exact).log10();
        assert!(d.abs() < 0.5, "({r}, {c}): SAR former {d:.3} dB from exact BP");
        assert!((exact - 1.0).abs() < 0.02, "exact BP peak {exact}");
        // The plain (zero-padded) FFT of the same polar history, peak near the point.
        let img = fft.form(&ph);
        let (pi, qi) = ((r / dx).round() as i64 + pc as i64, (c / dx).round() as i64 + pc as i64);
        let mut peak: f64 = 0.0;
        for a in -12..=12 {
            for b in -12..=12 {
                let (p, q) = ((pi + a) as usize, (qi + b) as usize);
                peak = peak.max(img[p * pad + q].norm());
            }
        }
        let loss = 20.0 * (peak / exact).log10();
        eprintln!("SAR ({r}, {c}): BP {d:+.3} dB vs exact BP, plain FFT {loss:+.2} dB");
        assert!(
            loss < -2.0,
            "plain FFT lost only {loss:.2} dB at ({r}, {c}): expected several dB"
        );
    }
}
