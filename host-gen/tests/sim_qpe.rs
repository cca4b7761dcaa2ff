//! Quadratic phase error (`DESIGN.md` section 5, imaging-notes section 4): it widens
//! the cross-range response as the notes' table says and leaves range alone.

mod sim_common;

use std::f64::consts::PI;

use glam::DVec3;
use host_gen::geometry::Look;
use host_gen::sim::pfa::Pfa;
use host_gen::sim::phase_history::{Columns, Waveform};
use host_gen::sim::{SalParams, Scatterer, image_from_scatterers};
use sim_common::{ipr, slant_point};

const PAD: usize = 16 * 51;

/// (range, cross-range) -3 dB widths in metres of a centre point with `qpe`, through
/// the production synthesis, on a 16x zero-padded image.
fn widths(qpe: f64) -> (f64, f64) {
    let look = Look::new(15.0, 17.0);
    let wf = Waveform::new(look, 1.5e-6, 0.2, 51, 51, qpe);
    // Several scatterers on one cross-range column so the grouped path is used, all
    // but one with zero amplitude.
    let pos = [DVec3::ZERO, slant_point(look, 1.0, 0.0), slant_point(look, -1.0, 0.0)];
    let ph = Columns::new(&pos, &[1.0, 0.0, 0.0], &wf).synth_unit();
    let img = Pfa::padded(51, 51, PAD, PAD).form(&ph);
    let amp: Vec<f64> = img.iter().map(|z| z.norm()).collect();
    let (pi, pq) = sim_common::argmax(&amp, PAD);
    let dx = 0.2 * 51.0 / PAD as f64;
    let range: Vec<f64> = (0..PAD).map(|p| amp[p * PAD + pq]).collect();
    let cross: Vec<f64> = (0..PAD).map(|q| amp[pi * PAD + q]).collect();
    (ipr(&range, dx).0, ipr(&cross, dx).0)
}

#[test]
fn qpe_widens_cross_range_as_tabulated_and_not_range() {
    let (r0, c0) = widths(0.0);
    let mut last = c0;
    // imaging-notes section 4, uniform weighting: width x 1.068 at pi/2, 3.13 at pi
    // (main lobe merged with the first sidelobe), 6.5-6.9 at 2 pi (split lobe).
    for (qpe, lo, hi) in [(PI / 2.0, 1.04, 1.10), (PI, 2.8, 3.4), (2.0 * PI, 6.2, 7.2)] {
        let (r, c) = widths(qpe);
        eprintln!("QPE {qpe:.3}: range x{:.4}, cross-range x{:.3}", r / r0, c / c0);
        assert!(
            (r / r0 - 1.0).abs() < 1e-3,
            "QPE {qpe}: range width changed {r} vs {r0}"
        );
        assert!(
            c / c0 > lo && c / c0 < hi,
            "QPE {qpe}: cross-range x{} outside [{lo}, {hi}]",
            c / c0
        );
        assert!(c > last, "not monotonic");
        last = c;
    }
}

#[test]
fn multi_look_images_widen_in_cross_range_only() {
    // Through the public API: SA = 20 speckled images of a point; the mean intensity
    // is |h_QPE|^2, so its cross-range second moment grows with QPE and its range
    // profile stays put.
    let look = Look::new(100.0, 17.0);
    let pos = slant_point(look, 0.0, 0.0);
    let stats = |qpe: f64| {
        let p = SalParams {
            sa: 20,
            qpe,
            seed: 9,
            ..SalParams::sal()
        };
        let img = image_from_scatterers(&[Scatterer { pos, amp: 1.0 }], look, &p).unwrap();
        let int: Vec<f64> = img.data.iter().map(|a| a * a).collect();
        let total: f64 = int.iter().sum();
        let range: Vec<f64> = (0..51)
            .map(|i| int[i * 51..(i + 1) * 51].iter().sum::<f64>() / total)
            .collect();
        let cross_m2 = (0..51)
            .map(|j| (0..51).map(|i| int[i * 51 + j]).sum::<f64>() * ((j as f64) - 25.0).powi(2))
            .sum::<f64>()
            / total;
        (range, cross_m2)
    };
    let (r0, m0) = stats(0.0);
    let mut last = m0;
    for q in [PI / 2.0, PI, 2.0 * PI] {
        let (r, m) = stats(q);
        let d = r.iter().zip(&r0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(d < 1e-4, "QPE {q}: range profile moved by {d}");
        assert!(m > last, "QPE {q}: cross-range second moment {m} not above {last}");
        last = m;
    }
}
