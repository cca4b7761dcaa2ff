//! Phase-gradient autofocus (`host_gen::sim::pga`, issue 10): a point target and a
//! cluster of points blurred by QPE pi/2, pi and 2 pi refocus to within 5% of the
//! unblurred -3 dB cross-range width, and the estimated phase error matches the
//! injected one to 0.1 rad RMS once constant and linear terms (which shift, not blur)
//! are removed from both.

mod sim_common;

use std::f64::consts::PI;

use glam::DVec3;
use host_gen::geometry::Look;
use host_gen::sim::pfa::Pfa;
use host_gen::sim::pga::{PgaOptions, detrend, detrended_rms, pga};
use host_gen::sim::phase_history::{PhaseHistory, Waveform, synth_exact};
use rustfft::num_complex::Complex64;
use sim_common::{argmax, ipr, slant_point};

const PAD: usize = 8 * 51;

/// Cross-range -3 dB width (metres) of the brightest point of a history, on an 8x
/// zero-padded image.
fn cross_width(ph: &PhaseHistory) -> f64 {
    let img = Pfa::padded(51, 51, PAD, PAD).form(ph);
    let amp: Vec<f64> = img.iter().map(|z| z.norm()).collect();
    let (pi, _) = argmax(&amp, PAD);
    let cross: Vec<f64> = (0..PAD).map(|q| amp[pi * PAD + q]).collect();
    ipr(&cross, 0.2 * 51.0 / PAD as f64).0
}

fn history(points: &[(f64, f64, f64)], qpe: f64) -> (PhaseHistory, Waveform) {
    let look = Look::new(23.0, 15.0);
    let wf = Waveform::new(look, 1.5e-6, 0.2, 51, 51, qpe);
    let pts: Vec<(DVec3, Complex64)> = points
        .iter()
        .map(|&(r, c, a)| (slant_point(look, r, c), Complex64::new(a, 0.0)))
        .collect();
    (synth_exact(&pts, &wf), wf)
}

fn check(points: &[(f64, f64, f64)], label: &str) {
    let (ph0, _) = history(points, 0.0);
    let w0 = cross_width(&ph0);
    for qpe in [PI / 2.0, PI, 2.0 * PI] {
        let (mut ph, wf) = history(points, qpe);
        let blurred = cross_width(&ph);
        let rep = pga(&mut ph, &PgaOptions::default()).unwrap();
        let w = cross_width(&ph);
        let mut injected: Vec<f64> = (0..51).map(|m| wf.qpe_phase(m)).collect();
        detrend(&mut injected);
        let diff: Vec<f64> = rep.phase_error.iter().zip(&injected).map(|(a, b)| a - b).collect();
        let err = detrended_rms(&diff);
        eprintln!(
            "{label}, QPE {qpe:.3}: width {:.4} m blurred -> {:.4} m (unblurred {w0:.4}), phase RMS error {err:.4} rad, {} iterations, last correction {:.2e}",
            blurred, w, rep.iterations, rep.rms
        );
        assert!(
            (w / w0 - 1.0).abs() < 0.05,
            "{label}, QPE {qpe}: refocused width {w} vs unblurred {w0}"
        );
        assert!(err < 0.1, "{label}, QPE {qpe}: phase error RMS {err} rad");
        assert!(rep.converged, "{label}, QPE {qpe}: not converged: {rep:?}");
    }
}

#[test]
fn a_point_target_refocuses() {
    check(&[(0.0, 0.0, 1.0)], "centre point");
    check(&[(1.4, -2.2, 1.0)], "offset point");
}

#[test]
fn a_cluster_of_points_refocuses() {
    // Five points in distinct range bins, some sharing cross-range, amplitudes 1..0.3.
    check(
        &[
            (0.0, 0.3, 1.0),
            (1.0, -1.5, 0.8),
            (-1.2, 2.0, 0.6),
            (2.4, 0.3, 0.5),
            (-2.0, -0.9, 0.3),
        ],
        "five points",
    );
}

#[test]
fn an_unblurred_history_is_left_nearly_alone() {
    let (mut ph, _) = history(&[(0.0, 0.0, 1.0), (1.0, 1.0, 0.5)], 0.0);
    let before = ph.clone();
    let rep = pga(&mut ph, &PgaOptions::default()).unwrap();
    let rms = detrended_rms(&rep.phase_error);
    assert!(rms < 0.01, "phase error estimated on a focused history: {rms} rad");
    let d = ph
        .data
        .iter()
        .zip(&before.data)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let scale = before.data.iter().map(|z| z.norm()).fold(0.0, f64::max);
    assert!(d < 0.05 * scale, "history changed by {d} of {scale}");
}

#[test]
fn bad_input_is_an_error() {
    let mut ph = PhaseHistory::zeros(51, 2);
    assert!(pga(&mut ph, &PgaOptions::default()).is_err());
    let mut ph = PhaseHistory::zeros(51, 51);
    ph.data[3] = Complex64::new(f64::NAN, 0.0);
    assert!(pga(&mut ph, &PgaOptions::default()).is_err());
    let mut ph = PhaseHistory::zeros(51, 51);
    let bad = PgaOptions {
        shrink: 0.0,
        ..PgaOptions::default()
    };
    let e = pga(&mut ph, &bad).unwrap_err();
    assert!(e.to_string().starts_with("pga:"), "{e}");
    // An all-zero history is not an error: nothing to estimate.
    let rep = pga(&mut PhaseHistory::zeros(51, 51), &PgaOptions::default()).unwrap();
    assert!(rep.phase_error.iter().all(|&x| x == 0.0));
}
