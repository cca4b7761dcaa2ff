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
use host_gen::sim::pga::{PgaOptions, PhaseModel, detrend, detrended_rms, pga, pga_joint};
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
    check_with(points, label, &PgaOptions::default());
}

fn check_with(points: &[(f64, f64, f64)], label: &str, opts: &PgaOptions) {
    let (ph0, _) = history(points, 0.0);
    let w0 = cross_width(&ph0);
    for qpe in [PI / 2.0, PI, 2.0 * PI] {
        let (mut ph, wf) = history(points, qpe);
        let blurred = cross_width(&ph);
        let rep = pga(&mut ph, opts).unwrap();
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
        assert!(
            rep.converged || rep.reverted,
            "{label}, QPE {qpe}: not converged: {rep:?}"
        );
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
fn the_quadratic_model_with_the_guard_refocuses_points_too() {
    let q = PgaOptions::quadratic();
    check_with(&[(0.0, 0.0, 1.0)], "centre point, quadratic", &q);
    check_with(&[(1.4, -2.2, 1.0)], "offset point, quadratic", &q);
    check_with(
        &[(0.0, 0.3, 1.0), (1.0, -1.5, 0.8), (-1.2, 2.0, 0.6), (2.4, 0.3, 0.5)],
        "four points, quadratic",
        &q,
    );
}

#[test]
fn histories_that_share_a_qpe_are_focused_together() {
    // Three histories of different point sets with one QPE: one estimate, every
    // history refocused, the estimate close to the injected QPE.
    let sets: [&[(f64, f64, f64)]; 3] = [
        &[(0.0, 0.0, 1.0)],
        &[(1.0, -1.5, 0.8), (-2.0, 1.0, 0.5)],
        &[(2.4, 0.3, 0.4)],
    ];
    for opts in [PgaOptions::quadratic(), PgaOptions::default()] {
        let qpe = 2.0 * PI;
        let mut hs: Vec<PhaseHistory> = sets.iter().map(|s| history(s, qpe).0).collect();
        let wf = history(sets[0], qpe).1;
        let rep = pga_joint(&mut hs, &opts).unwrap();
        // Each history alone, for comparison.
        let alone = sets
            .iter()
            .map(|s| {
                let mut h = history(s, qpe).0;
                let r = pga(&mut h, &opts).unwrap();
                let mut inj: Vec<f64> = (0..51).map(|m| wf.qpe_phase(m)).collect();
                detrend(&mut inj);
                detrended_rms(&r.phase_error.iter().zip(&inj).map(|(a, b)| a - b).collect::<Vec<_>>())
            })
            .fold(0.0, f64::max);
        let mut injected: Vec<f64> = (0..51).map(|m| wf.qpe_phase(m)).collect();
        detrend(&mut injected);
        let err = detrended_rms(
            &rep.phase_error
                .iter()
                .zip(&injected)
                .map(|(a, b)| a - b)
                .collect::<Vec<_>>(),
        );
        eprintln!(
            "{:?}: joint estimate off by {err:.4} rad RMS ({} iterations); the worst history alone {alone:.4}",
            opts.model, rep.iterations
        );
        // Measured: quadratic 0.0000 jointly and alone; free-form 0.111 jointly, where
        // alone it misestimates the lone half-pixel-offset point (2.4, 0.3) by 1.50
        // rad (its 5-pixel window cuts the half-pixel sinc's slow 1/q sidelobes).
        let tol = if opts.model == PhaseModel::Quadratic {
            0.01
        } else {
            0.15
        };
        assert!(
            err < tol && err <= alone,
            "{opts:?}: joint estimate off by {err} rad RMS (alone {alone})"
        );
        for (s, h) in sets.iter().zip(&hs) {
            let w0 = cross_width(&history(s, 0.0).0);
            let w = cross_width(h);
            assert!((w / w0 - 1.0).abs() < 0.05, "{opts:?}: width {w} vs {w0}");
        }
    }
    // Histories of different shapes are an error naming the one that differs.
    let mut bad = vec![PhaseHistory::zeros(51, 51), PhaseHistory::zeros(51, 49)];
    let e = pga_joint(&mut bad, &PgaOptions::default()).unwrap_err();
    assert!(e.to_string().contains("history 1"), "{e}");
    assert!(pga_joint(&mut [], &PgaOptions::default()).is_err());
}

#[test]
fn the_guard_leaves_a_focused_history_alone() {
    let (mut ph, _) = history(&[(0.0, 0.0, 1.0), (1.0, 1.0, 0.5)], 0.0);
    let rep = pga(&mut ph, &PgaOptions::quadratic()).unwrap();
    let rms = detrended_rms(&rep.phase_error);
    assert!(rms < 0.01, "quadratic PGA on a focused history: {rms} rad");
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
